// Keeps the 3D view from starving the gamepad poll, run once per page by the station (viser
// RunJavascriptMessage).
//
// Without a GPU (headless Chromium, VMs, remote desktops) WebGL is rendered in software
// (SwiftShader, llvmpipe), and the page's main thread, where gamepad.js must poll
// (navigator.getGamepads exists only there), waits for every frame: Chromium reads each frame
// back for its software compositor (measured: ~2 s of every 3 s blocked at 900x640, polls
// ~70 ms late on average). viser redraws continuously while the robot moves, so on a
// software renderer this script draws the 3D view at SOFTWARE_PIXEL_RATIO of the screen's
// resolution (a quarter of the pixels) and starts animation frames at most every
// SOFTWARE_FRAME_MS, so the poll timer runs between frames instead of behind a queue of
// them. A GPU page is left alone. window.__hopperRender tells what was detected (the pad
// overlay shows it).
//
// The renderer is reached through the scene's onBeforeRender hook (three.js passes the
// WebGLRenderer), using viser's window.__viserMutable.scene (an internal of viser 1.1: a
// real-browser test fails if it breaks).
//
// Tried and not kept (hopper bench station, 2 vCPU at load 3.4-5, interleaved runs):
// a third of the resolution at 10 fps cut the pad p99 a little (88/78/110 ms against
// 95/107/125 ms) but left the foothold number labels unreadable; 10 fps at half resolution
// did not help (123/89 ms against 72 ms). The canvas-hidden baseline was 30-110 ms there.
// Later, timing each frame by forcing its read-back: 0.4 or 0.35 of the resolution instead of
// 0.5 saved only ~20 % of a frame (most of the rest is per draw call, not per pixel).
if (!window.__hopperRender) {
  const SOFTWARE_PIXEL_RATIO = 0.5;
  const SOFTWARE_FRAME_MS = 1000 / 15;
  const state = {
    renderer: null, software: null, pixelRatio: null, frameMs: null, backgroundMesh: null,
  };
  window.__hopperRender = state;
  const isSoftware = (name) => /swiftshader|llvmpipe|softpipe|software/i.test(name);

  const detect = (renderer) => {
    const gl = renderer.getContext();
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    state.renderer = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
    state.software = isSoftware(state.renderer);
    if (state.software) paceFrames(SOFTWARE_FRAME_MS);
  };

  // requestAnimationFrame with a minimum spacing between frames: a callback asked for
  // sooner than minMs after the last frame began waits on a timer, then for a frame.
  const paceFrames = (minMs) => {
    state.frameMs = minMs;
    const nativeRequest = window.requestAnimationFrame.bind(window);
    const nativeCancel = window.cancelAnimationFrame.bind(window);
    const pending = new Map(); // our id -> {timer} or {frame}
    let nextId = 1;
    let frameStart = -Infinity;
    let lastFrameTime = null;
    window.requestAnimationFrame = (callback) => {
      const id = nextId++;
      const request = () => {
        const frame = nativeRequest((t) => {
          pending.delete(id);
          if (t !== lastFrameTime) {
            lastFrameTime = t;
            frameStart = performance.now();
          }
          callback(t);
        });
        pending.set(id, { frame });
      };
      const wait = frameStart + minMs - performance.now();
      if (wait > 1) pending.set(id, { timer: setTimeout(request, wait) });
      else request();
      return id;
    };
    window.cancelAnimationFrame = (id) => {
      const p = pending.get(id);
      if (!p) return;
      pending.delete(id);
      if (p.timer !== undefined) clearTimeout(p.timer);
      else nativeCancel(p.frame);
    };
  };

  // viser draws a screen-filling quad for a background image in every frame, even with no
  // image (its shader discards every pixel): on a software renderer that quad costs as much
  // as the terrain. Hide it while viser has no background enabled.
  const syncBackground = (scene) => {
    const material = window.__viserMutable.backgroundMaterial;
    if (!material || !material.uniforms || !material.uniforms.enabled) return;
    let mesh = state.backgroundMesh;
    if (!mesh || mesh.parent !== scene) {
      mesh = scene.children.find((c) => c.material === material) || null;
      state.backgroundMesh = mesh;
    }
    if (mesh) mesh.visible = Boolean(material.uniforms.enabled.value);
  };

  const hook = function (renderer, ...rest) {
    if (state.software === null) detect(renderer);
    if (state.software && renderer.getPixelRatio() > SOFTWARE_PIXEL_RATIO) {
      renderer.setPixelRatio(SOFTWARE_PIXEL_RATIO); // resizes the drawing buffer
    }
    state.pixelRatio = renderer.getPixelRatio();
    syncBackground(this);
    // Read the pad now, before this frame's draw calls: on a software renderer the page's
    // main thread then waits for the frame (tens of ms), and a pad change made before the
    // frame would otherwise wait behind it for gamepad.js's next timer tick.
    if (typeof window.__hopperGamepadTick === "function") window.__hopperGamepadTick(false, true);
    if (typeof hook.previous === "function") hook.previous.call(this, renderer, ...rest);
  };

  // The scene exists once viser's canvas has mounted, and a reconnect may bring a new one:
  // (re)install the hook whenever it is not on the current scene.
  const install = () => {
    const m = window.__viserMutable;
    const scene = m && m.scene;
    if (!scene || scene.onBeforeRender === hook) return;
    hook.previous = scene.onBeforeRender;
    scene.onBeforeRender = hook;
    if (typeof m.requestRender === "function") m.requestRender();
  };
  install();
  setInterval(install, 500);
}
