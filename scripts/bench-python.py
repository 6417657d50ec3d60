#!/usr/bin/env python3
"""A 512x512 turntable timed from Python and by `vge bench frame`, in the same run.

    python scripts/bench-python.py [VOLUME] [--frames 24] [--warmup 2] [--size 512]
        [--vge target/release/vge] [--json]

Run it in a virtual environment where the package was built with `maturin develop --release`
(crates/python), beside a release `vge` (cargo build --release). Both time the same cameras
(a turntable of FRAMES steps at 15 degrees' elevation) with the same defaults. Python's times
are the wall time of each `Renderer.render` call (the frame, its conversion to a numpy array and
the call's overhead) and the renderer's own frame time; the ratio is Python's median over the
command line's.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import subprocess
import time

import vge

REPO = pathlib.Path(__file__).resolve().parents[1]


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("volume", nargs="?", default=str(REPO / "data" / "engine" / "engine.nhdr"))
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--vge", default=str(REPO / "target" / "release" / "vge"))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    cli = json.loads(subprocess.run(
        [a.vge, "bench", "frame", a.volume, "--frames", str(a.frames), "--warmup", str(a.warmup),
         "--size", str(a.size), "--json"], check=True, capture_output=True, text=True).stdout)

    r = vge.Renderer(vge.read(a.volume))
    for _ in range(a.warmup):
        r.render(size=a.size, azimuth=0.0)
    wall, frame = [], []
    for i in range(a.frames):
        t0 = time.perf_counter()
        f = r.render(size=a.size, azimuth=360.0 * i / a.frames)
        wall.append((time.perf_counter() - t0) * 1e3)
        frame.append(f.stats["ms"])
    out = {
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "volume": a.volume,
        "size": a.size,
        "frames": a.frames,
        "cli_median_ms": cli["median_ms"],
        "python_call_median_ms": statistics.median(wall),
        "python_frame_median_ms": statistics.median(frame),
        "ratio_call_over_cli": statistics.median(wall) / cli["median_ms"],
    }
    if a.json:
        print(json.dumps(out))
    else:
        print(f"{out['cpu']}, {out['cores']} cores: {a.frames} frames {a.size}x{a.size}")
        print(f"  vge bench frame      median {out['cli_median_ms']:.1f} ms")
        print(f"  Python render() call median {out['python_call_median_ms']:.1f} ms "
              f"(frame {out['python_frame_median_ms']:.1f} ms), {out['ratio_call_over_cli']:.3f}x the CLI")


if __name__ == "__main__":
    main()
