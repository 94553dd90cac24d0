// A fake standard-mapping gamepad for tests and `hopper bench station` (never sent to
// operators' pages): installed as a Playwright init script, it overrides
// navigator.getGamepads; window.__setPad(axes, pressedButtons) changes it and returns the
// browser's wall clock of the change, ms (the origin of the gamepad-to-robot latency).
// window.__schedulePad(changes) queues changes at given wall-clock times instead, the way a
// real pad changes: whatever the page's main thread is doing then (a real pad is sampled by
// the browser's own polling thread; the page sees the change at its next getGamepads()).
(() => {
  const pad = {
    id: "Fake pad (STANDARD GAMEPAD Vendor: 0000 Product: 0000)", index: 0, connected: true,
    mapping: "standard", timestamp: 0, axes: [0, 0, 0, 0],
    buttons: Array.from({length: 17}, () => ({pressed: false, touched: false, value: 0})),
  };
  window.__fakePad = pad;
  const apply = (axes, pressed, timestamp) => {
    if (axes) pad.axes = axes.slice();
    if (pressed) pad.buttons = pad.buttons.map((_, i) => {
      const v = pressed.includes(i) ? 1 : 0;
      return {pressed: v > 0, touched: v > 0, value: v};
    });
    pad.timestamp = timestamp;
  };
  // Set axes / buttons; returns the browser's wall clock of the change, ms, with
  // performance.now()'s resolution (Date.now() is whole ms): the latency origin.
  window.__setPad = (axes, pressed) => {
    apply(axes, pressed, performance.now());
    return performance.timeOrigin + pad.timestamp;
  };
  // changes: [{in_ms, axes, pressed}] with in_ms from now, in any order. Returns each
  // change's wall-clock time, ms, in the order given: the pad's timestamp once it applies.
  const queue = [];
  window.__schedulePad = (changes) => {
    const t0 = performance.now();
    const at = changes.map((c) => {
      const t = t0 + c.in_ms;
      queue.push({t, axes: c.axes, pressed: c.pressed});
      return performance.timeOrigin + t;
    });
    queue.sort((a, b) => a.t - b.t);
    return at;
  };
  const current = () => {
    const now = performance.now();
    while (queue.length && queue[0].t <= now) {
      const c = queue.shift();
      apply(c.axes, c.pressed, c.t);
    }
    return [pad, null, null, null];
  };
  Object.defineProperty(navigator, "getGamepads", {value: current, configurable: true});
})();
