// The state banner over the 3D view (E-STOP LATCHED, FALLEN, LINK LOST, STANDING, LEAPING,
// NOT PILOT, REPLAY), run once per page by the station. The station sends each browser its
// items as window.__hopperBannerItems and calls render() (groundstation/_banner.py). The
// banner lets clicks through to the scene (pointer-events: none), so footholds can still be
// clicked under it.
if (!window.__hopperBanner) {
  const COLORS = { danger: "#c92a2a", warning: "#d9480f", info: "#1864ab" };
  const box = document.createElement("div");
  box.id = "hopper-banner";
  box.style.cssText =
    "position:fixed;top:10px;left:40%;transform:translateX(-50%);z-index:1001;" +
    "display:flex;flex-direction:column;gap:4px;align-items:center;pointer-events:none;" +
    "font-family:system-ui,sans-serif;";
  let shown = null;
  const render = () => {
    if (!box.isConnected && document.body) document.body.appendChild(box);
    const items = window.__hopperBannerItems || [];
    // Rebuild only when the items changed: the station resends them at its update rate, and
    // rows that stay put can be read (and selected) by the operator and by tests.
    const key = JSON.stringify(items);
    if (key === shown && box.childElementCount === items.length) return;
    shown = key;
    box.replaceChildren(
      ...items.map((item) => {
        const row = document.createElement("div");
        row.className = "hopper-banner-item";
        row.dataset.title = item.title;
        row.style.cssText =
          `background:${COLORS[item.level] || COLORS.info};color:#fff;padding:6px 16px;` +
          "border-radius:6px;box-shadow:0 2px 6px rgba(0,0,0,.3);text-align:center;";
        const title = document.createElement("div");
        title.textContent = item.title;
        title.style.cssText = "font-weight:800;letter-spacing:.08em;font-size:20px;";
        const detail = document.createElement("div");
        detail.textContent = item.detail;
        detail.style.cssText = "font-size:13px;";
        row.append(title, detail);
        return row;
      }),
    );
  };
  window.__hopperBanner = { render };
  render();
  // The body may not exist yet when this runs: draw again once it does.
  if (!document.body) document.addEventListener("DOMContentLoaded", render);
}
