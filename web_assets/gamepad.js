// Gamepad and keyboard bridge, run once per page by the station (viser RunJavascriptMessage).
//
// Polls the browser Gamepad API (standard mapping) at 60 Hz, and again as each 3D frame starts
// (render.js calls __hopperGamepadTick: a software-rendered frame holds the main thread), and
// streams input frames to the station over viser's websocket (a custom "HopperInputMessage":
// see groundstation/_bridge.py). The station maps them to commands (groundstation/_gamepad.py)
// and listens only to the browser holding the pilot lease. Frames go out every tick while a pad is connected or a drive
// key is held, else at 10 Hz as a heartbeat; a hidden tab or a lost pad is sent at once, so
// the station commands zero without waiting for its 0.25 s staleness check.
//
// Keyboard fallback: W/S forward/back, A/D left/right (3D robots), while held; space asks for
// hop in place (no deadman needed); Esc is the E-stop (safety.js).
// The overlay at the bottom left, right of viser's axes gizmo (about 80 px square in the
// corner), shows the pad, its axes live and the deadman state.
if (!window.__hopperGamepad) {
  const state = {
    ticks: 0, frameTicks: 0, sent: 0, lastFrame: null, keys: new Set(), hop: false, lastSend: 0,
  };
  window.__hopperGamepad = state;
  const POLL_MS = 1000 / 60;
  const HEARTBEAT_MS = 100;
  const MIN_FRAME_POLL_GAP_MS = 4;
  const DRIVE_KEYS = new Set(["w", "a", "s", "d"]);

  const firstPad = () => {
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    for (const p of pads || []) if (p && p.connected !== false) return p;
    return null;
  };

  const overlay = document.createElement("div");
  overlay.id = "hopper-pad-overlay";
  overlay.style.cssText =
    "position:fixed;left:96px;bottom:8px;z-index:1000;padding:6px 8px;border-radius:6px;" +
    "background:rgba(20,20,20,0.72);color:#eee;font:12px/1.35 monospace;pointer-events:none;" +
    "white-space:pre;min-width:220px";
  const attachOverlay = () => {
    if (!overlay.isConnected && document.body) document.body.appendChild(overlay);
  };

  const bar = (v) => {
    // -1..1 as a 21-character bar with the centre marked.
    if (typeof v !== "number" || !isFinite(v)) return "[    not a number     ]";
    const n = 10;
    const k = Math.round(Math.max(-1, Math.min(1, v)) * n);
    let s = "";
    for (let i = -n; i <= n; i++) {
      if (i === 0) s += "|";
      else if ((k > 0 && i > 0 && i <= k) || (k < 0 && i < 0 && i >= k)) s += "#";
      else s += ".";
    }
    return "[" + s + "]";
  };

  const secureNote = () =>
    window.isSecureContext
      ? ""
      : "\n(not a secure context: browsers may hide gamepads;\n use https (--cert/--key) or localhost)";

  const renderNote = () => {
    const r = window.__hopperRender; // render.js
    return r && r.software ? "\n3D: software rendering, drawn at reduced resolution" : "";
  };

  // Only a changed text is written: every write (even of the same text) makes a new frame,
  // lays the page out again and hit-tests it under the mouse pointer. Measured with the 3D
  // view hidden, 8 s of driving: 424 frames and 0.77 s of hit tests when written on every
  // poll, 123 frames and 0.05 s when only changes are; the main thread, where the pad is
  // polled, went from 3.0 s busy to 1.6 s.
  const show = (text) => {
    if (overlay.textContent !== text) overlay.textContent = text;
  };

  const draw = (frame) => {
    attachOverlay();
    const keys = frame.keys.length ? frame.keys.join("").toUpperCase() : "-";
    if (!frame.pad) {
      show("Gamepad: none (press a button on it)\nKeys: " + keys + secureNote() + renderNote());
      return;
    }
    const a = frame.pad.axes;
    const b = frame.pad.buttons;
    const held = (i) => typeof b[i] === "number" && b[i] > 0.5;
    show(
      "Gamepad: " + frame.pad.id.slice(0, 32) +
      "\nDEADMAN (LB): " + (held(4) ? "HELD" : "released") +
      "\nvx  (axis 1) " + bar(-(a[1] ?? 0)) +
      "\nvy  (axis 0) " + bar(-(a[0] ?? 0)) +
      "\nyaw (axis 2) " + bar(-(a[2] ?? 0)) +
      "\nvz  (RT-LT)  " + bar((b[7] ?? 0) - (b[6] ?? 0)) +
      "\nB (E-stop, hold 0.5 s): " + (held(1) ? "held" : "-") +
      "   Start (clear, 1 s): " + (held(9) ? "held" : "-") +
      "\nKeys: " + keys +
      renderNote(),
    );
  };

  const num = (v) => (typeof v === "number" && isFinite(v) ? v : null); // NaN -> null
  // Wall-clock time with performance.now()'s resolution, ms (Date.now() is whole ms).
  const wallMs = () => performance.timeOrigin + performance.now();
  // Whether any uPlot panel is on screen, kept by an IntersectionObserver: the browser
  // works it out during its own layout, so a poll never forces one (getClientRects did, in
  // the middle of the poll: up to ~25 ms on a busy page, between reading the pad and
  // sending the frame). New panels are picked up every PLOTS_SCAN_MS (querySelectorAll
  // does not lay out); a collapsed Plots folder unmounts or hides them (not intersecting).
  const PLOTS_SCAN_MS = 250;
  const plotsOnScreen = new Map(); // .uplot element -> intersecting
  const plotsObserver =
    typeof IntersectionObserver === "function"
      ? new IntersectionObserver((entries) => {
          for (const e of entries) plotsOnScreen.set(e.target, e.isIntersecting);
        })
      : null;
  const scanPlots = () => {
    if (!plotsObserver) return;
    for (const el of plotsOnScreen.keys()) {
      if (!el.isConnected) {
        plotsObserver.unobserve(el);
        plotsOnScreen.delete(el);
      }
    }
    for (const el of document.querySelectorAll(".uplot")) {
      if (!plotsOnScreen.has(el)) {
        plotsOnScreen.set(el, false);
        plotsObserver.observe(el);
      }
    }
  };
  setInterval(scanPlots, PLOTS_SCAN_MS);
  const plotsShown = () => {
    for (const [el, on] of plotsOnScreen) if (on && el.isConnected) return true;
    return false;
  };

  const readFrame = () => {
    const p = firstPad();
    const frame = {
      t_ms: Date.now(),
      visible: document.visibilityState === "visible",
      keys: [...state.keys].sort(),
      hop: state.hop,
      // Whether this page shows its plots (the Plots folder open): the station sends plot
      // data only to pages that show it (viser re-sends whole series on every update).
      plots: plotsShown(),
      pad: null,
    };
    if (p) {
      frame.pad = {
        id: String(p.id || "gamepad"),
        // When the pad's state last changed (wall clock, ms): the origin of the latency.
        ts: typeof p.timestamp === "number" && p.timestamp > 0 ? performance.timeOrigin + p.timestamp : null,
        axes: Array.from(p.axes || [], num).slice(0, 16),
        buttons: Array.from(p.buttons || [], (b) =>
          num(typeof b === "object" && b !== null ? (b.value ?? (b.pressed ? 1 : 0)) : b),
        ).slice(0, 32),
      };
    }
    return frame;
  };

  const send = (frame, pollMs) => {
    const m = window.__viserMutable;
    if (!m || typeof m.sendMessage !== "function") return; // page still starting
    m.sendMessage({ type: "HopperInputMessage", data: JSON.stringify(frame) });
    // `hopper bench station` puts an array here: per-hop timestamps of each pad change.
    const trace = window.__hopperTrace;
    if (Array.isArray(trace) && frame.pad && frame.pad.ts !== state.tracedTs) {
      state.tracedTs = frame.pad.ts;
      trace.push({ ts: frame.pad.ts, poll: pollMs, sent: wallMs() });
      if (trace.length > 1000) trace.splice(0, trace.length - 1000);
    }
    state.sent += 1;
    state.lastSend = performance.now();
    state.hop = false;
  };

  let lastKey = "";
  let lastPoll = -Infinity;
  // force: send whatever the frame holds. atFrame: called by render.js as a 3D frame starts
  // (the page's main thread may then be busy for a while); skipped right after a poll.
  const tick = (force, atFrame) => {
    const now = performance.now();
    if (atFrame && !force && now - lastPoll < MIN_FRAME_POLL_GAP_MS) return;
    lastPoll = now;
    state.ticks += 1;
    if (atFrame) state.frameTicks += 1;
    const pollMs = wallMs();
    const frame = readFrame();
    state.lastFrame = frame;
    draw(frame);
    const key = JSON.stringify([frame.visible, frame.pad === null, frame.keys, frame.plots]);
    const active = frame.pad !== null || frame.keys.length > 0 || frame.hop;
    const due = performance.now() - state.lastSend >= HEARTBEAT_MS;
    if (force || active || due || key !== lastKey) send(frame, pollMs);
    lastKey = key;
  };
  window.__hopperGamepadTick = tick; // tests and benches may force a poll

  const typing = (e) => {
    const t = e.target;
    return t && (t.tagName === "INPUT" || t.tagName === "TEXTAREA" || t.isContentEditable);
  };
  window.addEventListener("keydown", (e) => {
    if (typing(e) || e.ctrlKey || e.metaKey || e.altKey) return;
    const k = e.key.toLowerCase();
    if (DRIVE_KEYS.has(k)) {
      state.keys.add(k);
      tick(true);
    } else if (e.key === " ") {
      e.preventDefault();
      state.hop = true;
      tick(true);
    }
  });
  window.addEventListener("keyup", (e) => {
    const k = e.key.toLowerCase();
    if (state.keys.delete(k)) tick(true);
  });
  // Key-up events never arrive once the window loses focus: forget held keys.
  window.addEventListener("blur", () => {
    state.keys.clear();
    tick(true);
  });
  document.addEventListener("visibilitychange", () => tick(true));
  window.addEventListener("gamepaddisconnected", () => tick(true));
  setInterval(() => tick(false), POLL_MS);
}
