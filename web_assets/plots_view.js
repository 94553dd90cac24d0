// The plots view, run once per page by the station (viser RunJavascriptMessage).
//
// viser draws its GUI in one control panel (about 380 px wide): six plots stacked there are
// cramped. viser has no API for another layout, so this script lays the content of the
// station's Plots folder over the 3D view, left of the panel, in columns of at least 380 px
// (two on a 1280 px page, three on a 1920 px one). The panel stays where it was and usable:
// E-STOP, driving and the hop timeline are still there; closing the Plots folder closes the
// view (viser hides a closed folder's content, and the view with it).
//
// The folder is the one holding the element with id "hopper-plots-view" (a marker the
// station adds, groundstation/_plots.py). The content box is that marker's nearest ancestor
// that also holds the plots; it gets a class, kept by checking every 250 ms (React may remount
// it). uPlot sizes itself to its container, so the wider cells give wider plots.
if (!window.__hopperPlotsView) {
  window.__hopperPlotsView = { box: null, panelLeft: null };
  const state = window.__hopperPlotsView;
  const CHECK_MS = 250;
  const style = document.createElement("style");
  style.textContent = `
    .hopper-plots-view {
      position: fixed; left: 0; top: 0; bottom: 0; right: var(--hopper-plots-right, 420px);
      z-index: 5; overflow-y: auto; padding: 10px 16px 90px 16px; box-sizing: border-box;
      background: var(--mantine-color-body, #fff);
      display: grid; grid-template-columns: repeat(auto-fill, minmax(380px, 1fr));
      gap: 4px 16px; align-content: start;
      box-shadow: 0 0 1em rgba(0, 0, 0, 0.15);
    }
    /* The marker and the controls span the row; the plots fill the columns. */
    .hopper-plots-view > :not(:has(.uplot-container)) { grid-column: 1 / -1; max-width: 420px; }
  `;
  // (The bottom padding lets the last plots scroll clear of the pad overlay in the corner.)
  document.head.appendChild(style);

  // The left edge of the control panel: the narrowest ancestor of the folder that is still
  // at least the folder's width (the panel's own box), px from the page's left.
  const panelLeft = (box) => {
    let left = null;
    const width = box.getBoundingClientRect().width;
    for (let e = box.parentElement; e && e !== document.body; e = e.parentElement) {
      const r = e.getBoundingClientRect();
      if (r.width >= width && r.width < window.innerWidth * 0.7) left = r.left;
    }
    return left;
  };

  // Finding the folder reads no layout (cheap, every CHECK_MS); measuring the panel does
  // (getBoundingClientRect forces one on a page that changes 5 times a second): only when the
  // folder's box is new, the window was resized, or every MEASURE_MS for a moved panel.
  const MEASURE_MS = 2000;
  let lastMeasure = -Infinity;
  const measure = () => {
    lastMeasure = performance.now();
    const left = state.box ? panelLeft(state.box.parentElement) : null;
    if (left !== null && left !== state.panelLeft) {
      state.panelLeft = left;
      const right = Math.max(0, window.innerWidth - left + 8);
      document.documentElement.style.setProperty("--hopper-plots-right", `${right}px`);
    }
  };
  window.addEventListener("resize", measure);

  const check = () => {
    const marker = document.getElementById("hopper-plots-view");
    if (!marker) return;
    let box = marker.parentElement;
    while (box && !box.querySelector(".uplot-container")) box = box.parentElement;
    if (!box) return;
    if (state.box !== box) {
      if (state.box) state.box.classList.remove("hopper-plots-view");
      box.classList.add("hopper-plots-view");
      state.box = box;
      measure();
    } else if (performance.now() - lastMeasure > MEASURE_MS) {
      measure();
    }
  };
  setInterval(check, CHECK_MS);
}
