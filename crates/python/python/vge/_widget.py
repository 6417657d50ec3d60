"""`vge.show`: a live view of a volume in Jupyter (JupyterLab, Notebook 7, VS Code), rendered by
vge in the kernel, next to the data, and sent to the browser as PNG frames.

The browser half is ``_widget.js`` (an anywidget ES module shipped in the package: no CDN, works
offline). Dragging orbits, the wheel zooms, shift-drag (or the middle button) pans, a
double-click goes back to the first camera. One thread renders: each frame is of the newest
camera and settings at the moment it starts, so frames never queue behind each other. While the
mouse moves, frames are rendered at a lower resolution chosen to take about
`Viewer.interactive_ms`; when it stops, the same camera at full size.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import threading
import time
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

try:
    import anywidget
    import traitlets as t
except ImportError as e:  # pragma: no cover - exercised only without the extra installed
    raise ImportError(
        "vge.show needs anywidget (and Jupyter): pip install anywidget, or pip install 'vge[notebook]'"
    ) from e

from . import _vge
from ._api import PRESETS, Frame, Renderer, TransferFunction, Volume

_HERE = pathlib.Path(__file__).parent

#: The blend modes the widget offers (iso needs a value, so it is set from code: mode="iso").
MODES = ("composite", "mip", "minip", "average")

#: The camera and settings that start a new frame when they change.
_RENDERED = ("azimuth", "elevation", "zoom", "pan", "size", "tf", "opacity", "mode", "window", "shading", "interacting", "request")

#: Options that `show` sets as the widget's traits; every other option is passed to each frame.
_TRAITS = ("azimuth", "elevation", "zoom", "pan", "size", "mode", "window", "shading")


class Viewer(anywidget.AnyWidget):
    """The widget `show` returns. Its camera and settings are traits: set them from code
    (``w.azimuth = 40``) and the view follows; read them back after the user has turned it.

    ``w.renderer`` is the `Renderer`; ``w.renderer.render(**w.render_options)`` gives the same
    bytes as the full-resolution frame the widget shows (``w.frame``).
    """

    _esm = _HERE / "_widget.js"
    _css = _HERE / "_widget.css"

    azimuth = t.Float(0.0).tag(sync=True, echo_update=False)
    elevation = t.Float(15.0).tag(sync=True, echo_update=False)
    zoom = t.Float(1.5).tag(sync=True, echo_update=False)
    pan = t.List(t.Float(), default_value=[0.0, 0.0], minlen=2, maxlen=2).tag(sync=True, echo_update=False)
    size = t.Int(512).tag(sync=True)
    tf = t.Unicode("").tag(sync=True)
    opacity = t.Float(1.0).tag(sync=True)
    mode = t.Unicode("composite").tag(sync=True)
    window = t.List(t.Float(), default_value=None, allow_none=True, minlen=2, maxlen=2).tag(sync=True)
    shading = t.Bool(True).tag(sync=True)
    #: Set by the browser while the mouse moves the camera (frames are then smaller).
    interacting = t.Bool(False).tag(sync=True, echo_update=False)
    #: The browser's count of camera changes; each frame says which one it shows (for latency).
    request = t.Int(0).tag(sync=True, echo_update=False)

    # Read-only for the browser: the choices, the value range, the first camera, the frame.
    tf_names = t.List(t.Unicode()).tag(sync=True)
    modes = t.List(t.Unicode(), default_value=list(MODES)).tag(sync=True)
    value_range = t.List(t.Float(), default_value=[0.0, 1.0]).tag(sync=True)
    home = t.Dict().tag(sync=True)
    #: The last frame's PNG bytes and what it is: width, height, ms, samples, request, full.
    _frame = t.Bytes(b"").tag(sync=True)
    frame_info = t.Dict().tag(sync=True)

    #: The time an interactive frame aims for, in milliseconds.
    interactive_ms: float = 45.0
    #: Worker threads of the frames while the mouse moves: all cores but one, which is left to
    #: the browser and the Jupyter server (on a small machine they share the kernel's cores;
    #: measured on two cores: 17.5 frames a second and 206 ms mouse to screen, against 15.4 and
    #: 224 ms with both cores rendering).
    interactive_threads: int = max(1, (os.cpu_count() or 2) - 1)

    def __init__(self, renderer: Renderer, tf: Union[TransferFunction, str, None], options: Dict[str, Any]) -> None:
        traits = {k: options.pop(k) for k in _TRAITS if k in options}
        if "pan" in traits:
            traits["pan"] = [float(x) for x in traits["pan"]]
        if "window" in traits and traits["window"] is not None:
            traits["window"] = [float(x) for x in traits["window"]]
        self.renderer = renderer
        self._extra = options
        self._tfs: Dict[str, TransferFunction] = {}
        base = renderer.tf if tf is None else renderer._tf(tf)
        names = list(PRESETS)
        if isinstance(tf, str) and tf in PRESETS:
            first = tf
        elif tf is None and renderer.tf.name.split(" ")[0] in PRESETS:
            first = renderer.tf.name.split(" ")[0]
            self._tfs[first] = base
        else:
            first = base.name
            self._tfs[first] = base
            names.insert(0, first)
        self._scaled: Dict[Tuple[str, float], TransferFunction] = {}
        self._cv = threading.Condition()
        self._want: Optional[Dict[str, Any]] = None
        self._closed = False
        self._busy = False  # the thread is drawing
        self._px_ms: Optional[float] = None  # milliseconds a pixel, from the frames so far
        self.frame: Optional[Frame] = None
        lo, hi = renderer.volume.range
        super().__init__(tf=first, tf_names=names, value_range=[lo, hi], **traits)
        self.home = self._camera()
        # The first frame here, so that a bad option raises from `show` itself.
        self._draw(self._state())
        self.observe(self._changed, names=list(_RENDERED))
        self._thread = threading.Thread(target=self._work, name="vge.show", daemon=True)
        self._thread.start()

    # Checks of what code (or the browser) sets.
    @t.validate("azimuth", "elevation")
    def _angle(self, p: Dict[str, Any]) -> float:
        v = float(p["value"])
        if not math.isfinite(v):
            raise t.TraitError(f"{p['trait'].name} is a finite number of degrees, not {v}")
        return v

    @t.validate("zoom")
    def _zoom(self, p: Dict[str, Any]) -> float:
        v = float(p["value"])
        if not (v > 0 and v <= 1000):
            raise t.TraitError(f"zoom is in (0, 1000], not {v}")
        return v

    @t.validate("size")
    def _size(self, p: Dict[str, Any]) -> int:
        v = int(p["value"])
        if not 16 <= v <= 4096:
            raise t.TraitError(f"size is 16..4096 pixels, not {v}")
        return v

    @t.validate("opacity")
    def _opacity(self, p: Dict[str, Any]) -> float:
        v = float(p["value"])
        if not (math.isfinite(v) and v >= 0):
            raise t.TraitError(f"opacity is a scale of the TF's opacity, 0 or more, not {v}")
        return v

    @t.validate("mode")
    def _mode(self, p: Dict[str, Any]) -> str:
        v = str(p["value"]).lower()
        if v not in MODES and v != "iso":
            raise t.TraitError(f"mode is one of {', '.join(MODES)} or iso, not {v!r}")
        return v

    @t.validate("tf")
    def _tf_name(self, p: Dict[str, Any]) -> str:
        v = str(p["value"])
        if v not in self.tf_names and v not in PRESETS:
            raise t.TraitError(f"tf is one of {', '.join(self.tf_names)}, not {v!r}")
        return v

    @t.validate("window")
    def _window(self, p: Dict[str, Any]) -> Optional[List[float]]:
        v = p["value"]
        if v is None:
            return None
        lo, hi = float(v[0]), float(v[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise t.TraitError(f"window is [low, high] with low below high, or None (automatic), not {v}")
        return [lo, hi]

    @property
    def transfer_function(self) -> TransferFunction:
        """The TF of the frames: the chosen one, its opacity scaled by ``opacity``."""
        name, scale = self.tf, self.opacity
        base = self._tfs.get(name)
        if base is None:
            base = self._tfs[name] = TransferFunction.preset(name, self.renderer.volume)
        if scale == 1.0:
            return base
        key = (name, scale)
        if key not in self._scaled:
            doc = json.loads(base.to_json())
            doc["opacity"] = [[v, min(1.0, a * scale)] for v, a in doc["opacity"]]
            self._scaled = {key: TransferFunction._of(_vge.TransferFunction.from_json(json.dumps(doc), f"{base.name} x{scale:g}"))}
        return self._scaled[key]

    def _camera(self) -> Dict[str, Any]:
        return {"azimuth": self.azimuth, "elevation": self.elevation, "zoom": self.zoom, "pan": list(self.pan)}

    @property
    def render_options(self) -> Dict[str, Any]:
        """The options of the full-resolution frame: ``w.renderer.render(**w.render_options)``
        is the picture the widget shows when the mouse rests."""
        return self._options(self._state(), self.size)

    def _state(self) -> Dict[str, Any]:
        s = self._camera()
        s.update(size=self.size, mode=self.mode, window=self.window, shading=self.shading, tf=self.transfer_function)
        s.update(interacting=self.interacting, request=self.request)
        return s

    def _options(self, s: Dict[str, Any], size: int) -> Dict[str, Any]:
        o = dict(self._extra)
        o.update(size=size, azimuth=s["azimuth"], elevation=s["elevation"], zoom=s["zoom"], pan=tuple(s["pan"]))
        o.update(mode=s["mode"], shading=s["shading"], tf=s["tf"])
        if s["window"] is not None and s["mode"] != "composite":
            o["window"] = tuple(s["window"])
        return o

    def _changed(self, _change: Dict[str, Any]) -> None:
        try:
            state = self._state()
        except (ValueError, OSError) as e:
            self.frame_info = {"error": str(e)}
            return
        state["since"] = time.perf_counter()
        with self._cv:
            self._want = state
            self._cv.notify()

    def _work(self) -> None:
        while True:
            with self._cv:
                while self._want is None and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                state, self._want = self._want, None
                assert state is not None
                self._busy = True
            try:
                self._draw(state)
            except Exception as e:  # shown in the widget's readout: the thread goes on
                self.frame_info = {"error": f"{type(e).__name__}: {e}", "request": state["request"]}
            finally:
                with self._cv:
                    self._busy = False

    def _draw(self, s: Dict[str, Any]) -> None:
        full = s["size"]
        size = full
        if s["interacting"] and self._px_ms:
            fit = math.sqrt(self.interactive_ms / (self._px_ms * full * full))
            size = max(32, min(full, int(full * min(1.0, fit)) // 8 * 8))
        t0 = time.perf_counter()
        waited = (t0 - s["since"]) * 1e3 if "since" in s else 0.0
        opts = self._options(s, size)
        if size < full:
            opts["threads"] = self.interactive_threads
        frame = self.renderer.render(**opts)
        if self._extra.get("shadows") and self._extra.get("light") is None and frame.stats.get("light"):
            # Shadows without a light: the first view's light stays (as a turntable's does), so
            # that turning the view does not rebuild the light map every frame.
            self._extra["light"] = tuple(frame.stats["light"])
        png = _vge.encode_png(np.asarray(frame))
        ms = (time.perf_counter() - t0) * 1e3
        px_ms = frame.stats["ms"] / (size * size)
        self._px_ms = px_ms if self._px_ms is None else 0.5 * (self._px_ms + px_ms)
        if size == full:
            self.frame = frame
        info = {
            "width": size,
            "height": size,
            "full": size == full,
            "scale": size / full,
            "render_ms": frame.stats["ms"],
            "ms": ms,
            "waited_ms": waited,
            "samples": frame.stats["samples"],
            "request": s["request"],
            "camera": {k: s[k] for k in ("azimuth", "elevation", "zoom", "pan")},
        }
        with self.hold_sync():
            self._frame = png
            self.frame_info = info

    def close(self) -> None:
        """Stops the render thread and closes the widget."""
        with self._cv:
            self._closed = True
            self._cv.notify()
        super().close()


def show(volume_or_renderer: Union[Volume, Renderer, np.ndarray], **options: Any) -> Viewer:
    """A live view in Jupyter: drag to orbit, wheel to zoom, shift-drag to pan, double-click to
    reset, with controls for the TF, opacity, blend mode and window, shading and size.

    ``volume_or_renderer`` is a `Volume`, a 3-D array or a `Renderer` (whose grid and maps are
    reused). ``options`` are `Renderer.render`'s: ``tf``, ``azimuth``, ``elevation``, ``zoom``,
    ``pan``, ``size``, ``mode``, ``window`` and ``shading`` start the widget's traits; the others
    (``step``, ``accel``, ``background``, ``light``, ...) hold for every frame. Returns the
    `Viewer`; ``w.renderer.render(**w.render_options)`` is its full-resolution frame."""
    tf = options.pop("tf", None)
    if isinstance(volume_or_renderer, Renderer):
        r = volume_or_renderer
    else:
        r = Renderer(volume_or_renderer, tf)
    return Viewer(r, tf, options)
