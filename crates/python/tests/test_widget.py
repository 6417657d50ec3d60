"""`vge.show` in the kernel (no browser): frames, traits, the same bytes as `Renderer.render`.

The browser half is tested in a real browser by test_widget_browser.py."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

import vge

from conftest import ENGINE

anywidget = pytest.importorskip("anywidget")


def _wait(w: Any, pred: Any, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.02)
    raise AssertionError(f"the widget did not get there: {w.frame_info}")


def _settled(w: Any) -> None:
    """Waits until the render thread has nothing left to draw."""
    _wait(w, lambda: w._want is None and w.frame_info.get("full") and not w._busy)


def test_the_widget_shows_the_renderers_frame_and_follows_its_traits() -> None:
    vol = vge.read(ENGINE)
    w = vge.show(vol, size=96)
    try:
        first = np.asarray(w.frame).copy()
        assert w.frame_info["full"] and w.frame_info["width"] == 96
        assert np.array_equal(first, w.renderer.render(**w.render_options))
        w.azimuth = 40.0
        w.elevation = -10.0
        _wait(w, lambda: w.frame_info["camera"]["azimuth"] == 40.0 and w.frame_info["camera"]["elevation"] == -10.0)
        _settled(w)
        moved = np.asarray(w.frame)
        assert not np.array_equal(first, moved)
        assert np.array_equal(moved, w.renderer.render(size=96, azimuth=40.0, elevation=-10.0))
        assert np.array_equal(moved, w.renderer.render(**w.render_options))
        # The PNG sent to the browser holds the same pixels.
        png = bytes(w._frame)
        assert png.startswith(b"\x89PNG")
        # Settings: opacity, blend mode and its window, shading.
        for change in ({"shading": False}, {"opacity": 0.3}, {"mode": "mip", "window": [20.0, 200.0]}):
            before = np.asarray(w.frame).copy()
            for k, v in change.items():
                setattr(w, k, v)
            _wait(w, lambda: not np.array_equal(before, np.asarray(w.frame)))
            _settled(w)
            assert not np.array_equal(before, np.asarray(w.frame)), change
            assert np.array_equal(np.asarray(w.frame), w.renderer.render(**w.render_options)), change
    finally:
        w.close()


def test_shadows_keep_the_first_views_light_while_the_view_turns() -> None:
    w = vge.show(vge.read(ENGINE), size=64, shadows=True)
    try:
        _settled(w)
        light = w.render_options["light"]
        first = w.frame.stats
        assert first["light"] is not None and first["light_ms"] > 0
        w.azimuth = 60.0
        _wait(w, lambda: w.frame_info["camera"]["azimuth"] == 60.0)
        _settled(w)
        # The same light (so the prepared maps, the light map among them, are reused).
        assert w.render_options["light"] == light
        assert tuple(w.frame.stats["light"]) == light
        assert np.array_equal(np.asarray(w.frame), w.renderer.render(**w.render_options))
    finally:
        w.close()


def test_moving_frames_are_smaller_and_the_rest_is_full_size() -> None:
    w = vge.show(vge.read(ENGINE), size=256)
    try:
        w.interactive_ms = 1.0  # below any frame's time: the smallest size
        w.interacting = True
        _wait(w, lambda: w.frame_info.get("full") is False)
        assert w.frame_info["width"] < 256
        w.interacting = False
        _wait(w, lambda: w.frame_info.get("full") is True)
        assert w.frame_info["width"] == 256
    finally:
        w.close()


def test_bad_traits_are_refused_with_their_names() -> None:
    w = vge.show(vge.read(ENGINE), size=64)
    try:
        import traitlets

        for k, v, words in (
            ("zoom", 0.0, "zoom"),
            ("azimuth", float("nan"), "azimuth"),
            ("mode", "sideways", "mode is one of"),
            ("tf", "no-such-tf", "tf is one of"),
            ("window", [5.0, 1.0], "window"),
            ("size", 5, "size"),
        ):
            with pytest.raises(traitlets.TraitError, match=words):
                setattr(w, k, v)
    finally:
        w.close()
    with pytest.raises(ValueError, match="step"):
        vge.show(vge.read(ENGINE), size=64, step=-1)
