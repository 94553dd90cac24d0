// A fake standard-mapping gamepad for tests and `hopper bench station` (never sent to
// operators' pages): installed as a Playwright init script, it overrides
// navigator.getGamepads; window.__setPad(axes, pressedButtons) changes it and returns the
// browser's wall clock of the change, ms (the origin of the gamepad-to-robot latency).
(() => {
  const pad = {
    id: "Fake pad (STANDARD GAMEPAD Vendor: 0000 Product: 0000)", index: 0, connected: true,
    mapping: "standard", timestamp: 0, axes: [0, 0, 0, 0],
    buttons: Array.from({length: 17}, () => ({pressed: false, touched: false, value: 0})),
  };
  window.__fakePad = pad;
  // Set axes / buttons; returns the browser's wall clock of the change, ms, with
  // performance.now()'s resolution (Date.now() is whole ms): the latency origin.
  window.__setPad = (axes, pressed) => {
    if (axes) pad.axes = axes.slice();
    if (pressed) pad.buttons = pad.buttons.map((_, i) => {
      const v = pressed.includes(i) ? 1 : 0;
      return {pressed: v > 0, touched: v > 0, value: v};
    });
    pad.timestamp = performance.now();
    return performance.timeOrigin + pad.timestamp;
  };
  Object.defineProperty(navigator, "getGamepads", {value: () => [pad, null, null, null],
                                                  configurable: true});
})();
