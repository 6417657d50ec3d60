"""vge.show in a real browser: JupyterLab served on localhost, Debian's Chromium driven
headless by Playwright. A drag on the canvas must change the picture, and the picture it
settles on must be `Renderer.render`'s at the widget's camera, pixel for pixel.

Needs jupyterlab, playwright and anywidget in this Python and /usr/bin/chromium (.ci/run
installs them; elsewhere the test is skipped, under CI it fails)."""

from __future__ import annotations

import pathlib

import numpy as np

import vge

from browser import Lab, Page, missing, notebook
from conftest import ENGINE, _skip_or_fail

SIZE = 384


def test_a_drag_in_jupyterlab_turns_the_volume_and_shows_the_renderers_frame(tmp_path: pathlib.Path) -> None:
    why = missing()
    if why:
        _skip_or_fail(why)
    notebook(tmp_path / "show.ipynb", ["import vge\n" f"w = vge.show(vge.read({str(ENGINE)!r}), size={SIZE})\n" "w"])
    with Lab(tmp_path) as lab:
        page = Page(lab, "show.ipynb")
        try:
            # vge's server extension (installed with the package) is on: no Nagle delay.
            assert "kernel websockets send small messages at once (TCP_NODELAY)" in lab.logs()
            page.run_all()
            page.widget()
            first = page.settle()
            before = page.canvas_pixels()
            assert before.shape == (SIZE, SIZE, 3)
            assert first["camera"]["azimuth"] == 0.0

            page.drag(160, 60, steps=30, step_ms=16)
            after_drag = page.settle()
            assert after_drag["frames"] > first["frames"] + 1, after_drag
            cam = after_drag["camera"]
            # Drag right turns the volume (azimuth down), drag down raises the eye.
            assert cam["azimuth"] < -30 and cam["elevation"] > 30, cam
            shown = page.canvas_pixels()
            assert not np.array_equal(before, shown)
            r = vge.Renderer(vge.read(ENGINE))
            want = np.asarray(r.render(size=SIZE, azimuth=cam["azimuth"], elevation=cam["elevation"], zoom=cam["zoom"], pan=tuple(cam["pan"])))
            assert np.array_equal(shown, want[:, :, :3]), f"{np.count_nonzero((shown != want[:, :, :3]).any(axis=2))} pixels differ"
            assert after_drag["latencies"], "no latency was measured"

            # Shift-drag pans; the wheel zooms; a double-click goes back to the first camera.
            page.drag(50, 0, steps=5, step_ms=16, shift=True)
            panned = page.settle()["camera"]
            assert panned["pan"][0] < -0.05 and panned["azimuth"] == cam["azimuth"], panned
            page.page.mouse.wheel(0, -200)
            zoomed = page.settle()["camera"]
            assert zoomed["zoom"] > cam["zoom"] * 1.1, zoomed
            page.page.locator(".vge-show canvas").dblclick()
            home = page.settle()["camera"]
            assert home == first["camera"], home
            assert np.array_equal(page.canvas_pixels(), before)
        finally:
            page.close()
