// The browser half of vge.show (an anywidget ES module; the kernel half is _widget.py).
//
// The kernel renders; this draws its PNG frames on a canvas and turns the mouse into camera
// traits: drag orbits, the wheel zooms, shift-drag (or the middle button) pans, a double-click
// goes back to the first camera. Camera changes are sent at most once an animation frame, each
// with a new `request` number; a frame says which request it shows, so the time from the mouse
// to its picture is measured here (the readout, and data-latencies for tests). While the mouse
// moves `interacting` is true (the kernel renders smaller); 250 ms after it stops, false.

const REST_MS = 250;
const SEND_MS = 15;

function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k);
  return e;
}

function labelled(text, input) {
  const row = input.type === "checkbox" ? " vge-check" : "";
  return el("label", { class: `vge-field${row}` }, el("span", {}, text), input);
}

function render({ model, el: root }) {
  root.classList.add("vge-show");
  const canvas = el("canvas", { class: "vge-canvas", tabindex: "0" });
  const ctx = canvas.getContext("2d");
  const readout = el("div", { class: "vge-readout" }, "waiting for the first frame");
  const view = el("div", { class: "vge-view" }, canvas, readout);

  const tf = el("select", { class: "vge-tf" });
  const opacity = el("input", { type: "range", min: "0", max: "3", step: "0.05", class: "vge-opacity" });
  const mode = el("select", { class: "vge-mode" });
  const wlo = el("input", { type: "number", class: "vge-wlo" });
  const whi = el("input", { type: "number", class: "vge-whi" });
  const wauto = el("input", { type: "checkbox", class: "vge-wauto" });
  const windowRow = el("div", { class: "vge-window" }, labelled("window", wlo), whi, labelled("auto", wauto));
  const shading = el("input", { type: "checkbox", class: "vge-shading" });
  const size = el("select", { class: "vge-size" });
  const reset = el("button", { type: "button", class: "vge-reset" }, "reset view");
  const controls = el(
    "div",
    { class: "vge-controls" },
    labelled("transfer function", tf),
    labelled("opacity", opacity),
    labelled("blend", mode),
    windowRow,
    labelled("shading", shading),
    labelled("size", size),
    reset,
  );
  root.append(view, controls);

  function options(select, values, current) {
    select.replaceChildren(...values.map((v) => el("option", { value: String(v) }, String(v))));
    select.value = String(current);
  }

  // Controls from the model.
  function sync() {
    options(tf, model.get("tf_names"), model.get("tf"));
    options(mode, model.get("modes"), model.get("mode"));
    const sizes = [256, 384, 512, 768, 1024];
    if (!sizes.includes(model.get("size"))) sizes.push(model.get("size"));
    options(size, sizes.sort((a, b) => a - b), model.get("size"));
    opacity.value = String(model.get("opacity"));
    shading.checked = model.get("shading");
    const w = model.get("window");
    const [lo, hi] = model.get("value_range");
    wauto.checked = w === null;
    wlo.value = String(w === null ? lo : w[0]);
    whi.value = String(w === null ? hi : w[1]);
    wlo.disabled = whi.disabled = w === null;
    windowRow.style.display = model.get("mode") === "composite" ? "none" : "";
    const px = model.get("size");
    canvas.style.width = canvas.style.height = `${px}px`;
  }
  sync();
  const synced = ["tf", "tf_names", "mode", "size", "opacity", "shading", "window", "value_range"];
  for (const k of synced) model.on(`change:${k}`, sync);

  function set(k, v) {
    model.set(k, v);
    model.save_changes();
  }
  tf.addEventListener("change", () => set("tf", tf.value));
  opacity.addEventListener("input", () => set("opacity", Number(opacity.value)));
  mode.addEventListener("change", () => set("mode", mode.value));
  shading.addEventListener("change", () => set("shading", shading.checked));
  size.addEventListener("change", () => set("size", Number(size.value)));
  const setWindow = () => {
    if (wauto.checked) return set("window", null);
    const lo = Number(wlo.value), hi = Number(whi.value);
    if (Number.isFinite(lo) && Number.isFinite(hi) && lo < hi) set("window", [lo, hi]);
  };
  wauto.addEventListener("change", () => {
    if (!wauto.checked) {
      wlo.disabled = whi.disabled = false;
    }
    setWindow();
  });
  wlo.addEventListener("change", setWindow);
  whi.addEventListener("change", setWindow);

  // The camera: changes are kept here and sent once an animation frame.
  let request = model.get("request");
  const sentAt = new Map(); // request -> time of the first mouse event it carries
  const sentTime = new Map(); // request -> time it was sent
  let pendingSince = null;
  let scheduled = false;
  let restTimer = null;
  // ipywidgets sends a model's changes one message at a time, the next when the kernel has
  // answered the last: cameras that come meanwhile are merged into one (the newest wins).
  // (Custom messages, which are not held back, were slower on two cores: the browser, busy
  // with twice the messages and their kernel-status replies, fell behind the mouse.)
  function send() {
    scheduled = false;
    if (pendingSince === null) return;
    lastSend = performance.now();
    request += 1;
    sentAt.set(request, pendingSince);
    sentTime.set(request, performance.now());
    pendingSince = null;
    model.set("request", request);
    model.save_changes();
  }
  let lastSend = -Infinity;
  function moved() {
    if (pendingSince === null) pendingSince = performance.now();
    if (!model.get("interacting")) model.set("interacting", true);
    // At most one camera a SEND_MS: now, or when that has passed since the last.
    if (!scheduled) {
      scheduled = true;
      setTimeout(send, Math.max(0, SEND_MS - (performance.now() - lastSend)));
    }
    clearTimeout(restTimer);
    restTimer = setTimeout(rest, REST_MS);
  }
  function rest() {
    // The mouse stopped (or was let go): the same camera at full resolution.
    clearTimeout(restTimer);
    if (model.get("interacting")) {
      if (pendingSince === null) pendingSince = performance.now();
      model.set("interacting", false);
      send();
    }
  }

  let dragging = null;
  canvas.addEventListener("pointerdown", (e) => {
    try {
      canvas.setPointerCapture(e.pointerId); // moves outside the canvas still turn it
    } catch (_) {} // (a synthetic pointer has nothing to capture)
    dragging = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 1 };
    e.preventDefault();
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!dragging) return;
    const dx = e.clientX - dragging.x, dy = e.clientY - dragging.y;
    if (dx === 0 && dy === 0) return;
    dragging.x = e.clientX;
    dragging.y = e.clientY;
    if (dragging.pan) {
      const h = Math.max(1, canvas.clientHeight);
      const [px, py] = model.get("pan");
      model.set("pan", [px - dx / h, py + dy / h]);
    } else {
      model.set("azimuth", model.get("azimuth") - dx * 0.4);
      model.set("elevation", Math.max(-89.9, Math.min(89.9, model.get("elevation") + dy * 0.4)));
    }
    moved();
  });
  const up = (e) => {
    if (!dragging) return;
    dragging = null;
    try {
      canvas.releasePointerCapture(e.pointerId);
    } catch (_) {}
    rest();
  };
  canvas.addEventListener("pointerup", up);
  canvas.addEventListener("pointercancel", up);
  canvas.addEventListener(
    "wheel",
    (e) => {
      e.preventDefault();
      const f = Math.max(0.5, Math.min(2, 1 - e.deltaY * 0.002));
      model.set("zoom", Math.max(0.05, Math.min(100, model.get("zoom") * f)));
      moved();
    },
    { passive: false },
  );
  const home = () => {
    const h = model.get("home");
    for (const k of ["azimuth", "elevation", "zoom", "pan"]) if (k in h) model.set(k, h[k]);
    if (pendingSince === null) pendingSince = performance.now();
    model.set("interacting", false);
    send();
  };
  canvas.addEventListener("dblclick", home);
  reset.addEventListener("click", home);

  // Frames from the kernel: drawn when newer than the one shown.
  let shown = -1;
  let frames = 0;
  const latencies = [];
  const widths = []; // of the frames drawn, the last 200
  // Per frame: render, kernel (render and PNG), waited in the kernel, mouse-to-screen,
  // camera-sent-to-frame-arrived and arrived-to-drawn milliseconds (scripts/widget-speed.py).
  const renders = [];
  function frame() {
    const info = model.get("frame_info");
    if (info.error) {
      readout.textContent = info.error;
      readout.classList.add("vge-error");
      return;
    }
    const data = model.get("_frame");
    if (!data || data.byteLength === 0 || info.request < shown) return;
    const blob = new Blob([data], { type: "image/png" });
    const arrived = performance.now();
    newest = { blob, info, arrived };
    if (decoding) return; // drawn when the frame being decoded is
    decoding = true;
    drawNewest();
  }
  let newest = null;
  let decoding = false;
  async function drawNewest() {
    while (newest !== null) {
      const { blob, info, arrived } = newest;
      newest = null;
      let bmp;
      try {
        bmp = await createImageBitmap(blob);
      } catch (e) {
        readout.textContent = `a frame could not be decoded: ${e}`;
        continue;
      }
      if (info.request < shown) {
        bmp.close();
        continue;
      }
      if (canvas.width !== bmp.width || canvas.height !== bmp.height) {
        canvas.width = bmp.width;
        canvas.height = bmp.height;
      }
      ctx.drawImage(bmp, 0, 0);
      bmp.close();
      shown = info.request;
      frames += 1;
      // From the oldest mouse event this frame is the first to show.
      let latency = null;
      for (const [k, t0] of sentAt) {
        if (k <= info.request) {
          latency = Math.max(latency ?? 0, performance.now() - t0);
          sentAt.delete(k);
        }
      }
      if (latency !== null) {
        latencies.push(latency);
        if (latencies.length > 200) latencies.shift();
      }
      widths.push(info.width);
      if (widths.length > 200) widths.shift();
      const st = sentTime.get(info.request);
      for (const k of sentTime.keys()) if (k <= info.request) sentTime.delete(k);
      renders.push([
        Math.round(info.render_ms),
        Math.round(info.ms),
        Math.round(info.waited_ms),
        Math.round(latency ?? -1),
        st === undefined ? -1 : Math.round(arrived - st),
        Math.round(performance.now() - arrived),
      ]);
      if (renders.length > 200) renders.shift();
      // For tests and scripts/widget-speed.py: a property, not attributes (changing an
      // element's attributes every frame restyles the page, which cost frames on two cores).
      root.vgeState = { frames, shown, full: info.full, camera: info.camera, latencies, widths, renders };
      root.classList.add("vge-drawn");
      const text =
        `${info.width}x${info.height}${info.full ? "" : " (moving)"} · ` +
        `${info.render_ms.toFixed(0)} ms render · ${(info.samples / 1e6).toFixed(1)} M samples` +
        (latency === null ? "" : ` · ${Math.round(latency)} ms to the screen`);
      showText(text, info.full);
    }
    decoding = false;
  }
  // The readout, at most four times a second while moving (each change lays the page out).
  let textAt = 0;
  function showText(text, now) {
    if (!now && performance.now() - textAt < 250) return;
    textAt = performance.now();
    readout.classList.remove("vge-error");
    readout.textContent = text;
  }
  model.on("change:_frame", frame);
  model.on("change:frame_info", () => {
    if (model.get("frame_info").error) frame();
  });
  frame();

  return () => {
    clearTimeout(restTimer);
    for (const k of synced) model.off(`change:${k}`, sync);
    model.off("change:_frame", frame);
  };
}

export default { render };
