"""Rendering: Python's images are the command line's bytes, the GIL is released while a frame
renders, Ctrl-C stops one, and frames show themselves in Jupyter."""

from __future__ import annotations

import _thread
import pathlib
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Dict, List

import numpy as np
import pytest

import vge
from conftest import ENGINE, cli_json, run_cli

# Python's options and the command line's flags for the same picture.
CASES: List[Dict[str, Any]] = [
    {"py": {}, "cli": []},
    {"py": {"size": (200, 120), "azimuth": 40, "elevation": -20, "zoom": 2.0},
     "cli": ["--size", "200x120", "--azimuth", "40", "--elevation", "-20", "--zoom", "2"]},
    {"py": {"size": 128, "mode": "mip"}, "cli": ["--size", "128", "--mode", "mip"]},
    {"py": {"size": 128, "mode": "average", "projection": "parallel", "window": (20, 200)},
     "cli": ["--size", "128", "--mode", "average", "--projection", "parallel", "--range", "20,200"]},
    {"py": {"size": 128, "mode": "iso", "iso": 120, "view": "+x", "up": "+y"},
     "cli": ["--size", "128", "--mode", "iso", "--iso", "120", "--view", "+x", "--up", "+y"]},
    {"py": {"size": 128, "tf": "ct-bone", "accel": "leap+ert", "background": (255, 255, 255),
            "shading": False, "crop": ((0, 0, 0), (200, 160, 100))},
     "cli": ["--size", "128", "--preset", "ct-bone", "--accel", "leap+ert", "--integrator",
             "refined", "--background",
             "255,255,255", "--shading", "off", "--crop", "0,0,0,200,160,100"]},
    {"py": {"size": 96, "ambient": 0.3, "diffuse": 0.5, "specular": 0.1, "shininess": 20,
            "light": (1, 0, 1)},
     "cli": ["--size", "96", "--ambient", "0.3", "--diffuse", "0.5", "--specular", "0.1",
             "--shininess", "20", "--light", "1,0,1"]},
    {"py": {"size": 96, "shadows": True, "azimuth": 30},
     "cli": ["--size", "96", "--shadows", "on", "--azimuth", "30"]},
    {"py": {"size": 96, "shadows": True, "ao": True, "ao_radius": 4, "light": (-1, 0.5, 1)},
     "cli": ["--size", "96", "--shadows", "on", "--ao", "on", "--ao-radius", "4", "--light",
             "-1,0.5,1"]},
    {"py": {"size": 128, "step": 0.5, "integrator": "rectangle", "reference": True, "simd": "scalar"},
     "cli": ["--size", "128", "--step", "0.5", "--integrator", "rectangle", "--reference", "--simd",
             "scalar"]},
]


@pytest.mark.parametrize("case", CASES, ids=[str(i) for i in range(len(CASES))])
def test_a_python_image_is_the_cli_png_byte_for_byte(cli: pathlib.Path, tmp_path: pathlib.Path,
                                                    case: Dict[str, Any]) -> None:
    want = tmp_path / "cli.png"
    stats = cli_json(cli, "render", str(ENGINE), "--out", str(want), *case["cli"])
    r = vge.Renderer(vge.read(ENGINE))
    frame = r.render(**case["py"])
    got = tmp_path / "py.png"
    r.save(got)
    assert got.read_bytes() == want.read_bytes()
    # The array is the PNG's pixels, and the statistics are the command line's.
    assert np.array_equal(frame, vge.read_image(want))
    for k in ("rays", "rays_hit", "samples", "visits", "leaps", "terminated", "tf", "step",
              "accel", "integrator", "window", "width", "height", "dims"):
        assert frame.stats[k] == stats[k], k


def test_a_turntable_is_the_cli_animated_png(cli: pathlib.Path, tmp_path: pathlib.Path) -> None:
    want = tmp_path / "cli.png"
    run_cli(cli, "render", str(ENGINE), "--out", str(want), "--size", "64", "--turntable", "3")
    r = vge.Renderer(vge.read(ENGINE))
    frames = r.turntable(3, size=64)
    assert len(frames) == 3 and not np.array_equal(frames[0], frames[1])
    got = tmp_path / "py.png"
    r.save(got)
    assert got.read_bytes() == want.read_bytes()
    # The turntable itself shows as the same animated PNG, and saves as it.
    assert frames._repr_png_() == want.read_bytes()
    again = tmp_path / "again.png"
    frames.save(again)
    assert again.read_bytes() == want.read_bytes()


def test_a_float_frame_is_the_cli_pfm(cli: pathlib.Path, tmp_path: pathlib.Path) -> None:
    pfm = tmp_path / "cli.pfm"
    run_cli(cli, "render", str(ENGINE), "--out", str(tmp_path / "x.png"), "--out-float", str(pfm),
            "--size", "64")
    f = vge.Renderer(vge.read(ENGINE)).render(size=64, dtype="float32")
    assert f.dtype == np.float32 and f.shape == (64, 64, 4)
    assert np.array_equal(f, vge.read_image(pfm))


def test_the_renderer_reuses_its_maps_between_frames() -> None:
    r = vge.Renderer(vge.read(ENGINE))
    a = r.render(size=64)
    b = r.render(size=64, azimuth=90)
    c = r.render(size=64)
    assert np.array_equal(a, c) and not np.array_equal(a, b)
    d = r.render(size=64, tf="ct-bone")
    assert not np.array_equal(a, d)


TWO_THREADS = """
import sys, threading
import numpy as np
import vge
engine = sys.argv[1]
for _ in range(3):
    r = vge.Renderer(vge.read(engine))
    out = {}
    def work(tf):
        out[tf] = r.render(size=48, tf=tf)
    threads = [threading.Thread(target=work, args=(tf,)) for tf in ("opaque", "semi")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert set(out) == {"opaque", "semi"}
    assert not np.array_equal(out["opaque"], out["semi"])
    # Each is the picture one thread alone gets.
    assert np.array_equal(out["semi"], vge.Renderer(vge.read(engine)).render(size=48, tf="semi"))
print("ok")
"""


def test_two_threads_sharing_a_renderer_do_not_deadlock_while_maps_are_built() -> None:
    # The first frame, with two transfer functions at once: each thread builds maps while the
    # other waits for them. A deadlock holds the GIL, so no thread of this process could time
    # it out: the threads run in a child process, which must finish in time.
    try:
        r = subprocess.run([sys.executable, "-c", TWO_THREADS, str(ENGINE)],
                           capture_output=True, text=True, timeout=180)
    except subprocess.TimeoutExpired:
        pytest.fail("two threads sharing a renderer deadlocked (no frame within 180 s)")
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


def test_each_turntable_frame_has_its_own_statistics() -> None:
    r = vge.Renderer(vge.read(ENGINE))
    frames = list(r.turntable(4, size=48))
    stats = [f.stats for f in frames]
    assert len({id(s) for s in stats}) == 4, "one dict per frame"
    # Four views of the engine take different numbers of samples.
    assert len({s["samples"] for s in stats}) > 1, stats
    assert r.stats == stats[-1]
    # A frame's statistics are the ones that frame alone gets from the same camera.
    one = vge.Renderer(vge.read(ENGINE)).render(size=48, azimuth=90, elevation=15)
    assert one.stats["samples"] in {s["samples"] for s in stats}


def test_rendering_releases_the_gil() -> None:
    r = vge.Renderer(vge.read(ENGINE))
    r.render(size=64)  # the maps are made before the timed frame
    done = threading.Event()
    out: List[Any] = []

    def work() -> None:
        out.append(r.render(size=512, step=0.4, accel="none"))
        done.set()

    t = threading.Thread(target=work)
    ticks = 0
    t.start()
    while not done.is_set():
        ticks += 1  # Python running while the frame renders
        time.sleep(0.001)
    t.join()
    assert out[0].stats["ms"] > 200, "the frame was too short to tell"
    # With the GIL held, the loop would stall for the whole frame.
    assert ticks > out[0].stats["ms"] / 20


def test_ctrl_c_stops_a_long_frame_promptly() -> None:
    r = vge.Renderer(vge.read(ENGINE))
    r.render(size=32)
    # Tens of seconds in a test build: long enough to be stopped, short enough that a Ctrl-C
    # that does not stop it fails the timing below instead of hanging the suite.
    slow: Dict[str, Any] = dict(size=512, step=0.4, reference=True, accel="none")
    # A process started in the background (as CI starts this suite) inherits SIGINT ignored,
    # and then Python raises nothing for it: take Python's own handler for the test.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    try:
        t0 = time.monotonic()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            r.render(**slow)
        elapsed = time.monotonic() - t0
    finally:
        timer.join()
        signal.signal(signal.SIGINT, previous)
    assert elapsed < 3.0, f"KeyboardInterrupt after {elapsed:.1f} s"
    # The renderer still works afterwards.
    assert r.render(size=32).shape == (32, 32, 4)


def test_frames_and_renderers_show_themselves_in_jupyter() -> None:
    r = vge.Renderer(vge.read(ENGINE))
    png = r._repr_png_()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    f = r.render(size=48)
    assert isinstance(f, vge.Frame) and isinstance(f, np.ndarray)
    assert (f._repr_png_() or b"").startswith(b"\x89PNG")
    assert f.stats["width"] == 48
    # Slicing keeps it an array; the statistics travel along; what is not an image shows as
    # text, not as a failed picture.
    assert f[..., :3].shape == (48, 48, 3)
    assert f.mean()._repr_png_() is None and f[0]._repr_png_() is None


def test_a_preset_and_a_colormap_render(datasets: pathlib.Path) -> None:
    ct = vge.read(datasets / "cthead-dicom")
    bone = vge.render(ct, tf="ct-bone", size=96)
    assert bone.stats["tf"] == "ct-bone" and bone[..., :3].max() > 100
    tf = vge.TransferFunction.from_colormap("viridis", clim=(-200, 1500), opacity="sigmoid")
    v = vge.render(ct, tf=tf, size=96)
    assert not np.array_equal(v, bone)
