#!/usr/bin/env python3
"""Speed of vge.show in a real browser: JupyterLab on localhost, Debian's Chromium headless,
a scripted drag orbiting the engine at 60 mouse events a second; prints the frames a second
drawn while dragging, the frame sizes, and the latency from a mouse move to the first frame
that shows it (measured in the page: see crates/python/python/vge/_widget.js).

    target/ci-venv/bin/python scripts/widget-speed.py [--size 512] [--drags 3] [--seconds 3]

Run it with a release build of the package (maturin develop --release) for numbers worth
quoting; docs/python.md gives the method and the results."""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "crates" / "python" / "tests"))

from browser import Lab, Page, missing, notebook  # noqa: E402

ENGINE = HERE.parent / "data" / "engine" / "engine.nhdr"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=512, help="display size (pixels a side)")
    ap.add_argument("--drags", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=3.0, help="length of each drag")
    ap.add_argument("--volume", default=str(ENGINE))
    ap.add_argument("--screenshot", help="write a picture of the notebook here")
    ap.add_argument("--setup", default="", help="Python run in the kernel before vge.show (e.g. os.environ settings)")
    args = ap.parse_args()
    why = missing()
    if why:
        print(why, file=sys.stderr)
        return 2
    root = pathlib.Path(tempfile.mkdtemp(prefix="vge-speed-"))
    notebook(root / "speed.ipynb", [args.setup + "\nimport vge\n" f"w = vge.show(vge.read({args.volume!r}), size={args.size})\n" "w"])
    results = []
    with Lab(root) as lab:
        page = Page(lab, "speed.ipynb")
        try:
            page.run_all()
            page.widget()
            page.settle()
            for i in range(args.drags):
                s0 = page.state()
                dx = -400 if i % 2 else 400
                dt = page.hand(dx, args.seconds)
                s1 = page.state()
                frames = s1["frames"] - s0["frames"]
                n_new = min(frames, len(s1["widths"]))
                widths = s1["widths"][-n_new:] if n_new else []
                moving = [w for w in widths if w < args.size]
                renders = s1["renders"][-n_new:] if n_new else []
                lat = s1["latencies"][-max(1, frames):]
                results.append(
                    {
                        "drag_s": round(dt, 2),
                        "frames": frames,
                        "fps": round(frames / dt, 1),
                        "moving_width_median": statistics.median(moving) if moving else args.size,
                        "render_ms_median": statistics.median(r[0] for r in renders) if renders else None,
                        "kernel_ms_median": statistics.median(r[1] for r in renders) if renders else None,
                        "waited_ms_median": statistics.median(r[2] for r in renders) if renders else None,
                        "roundtrip_ms_median": statistics.median(r[4] for r in renders) if renders else None,
                        "draw_ms_median": statistics.median(r[5] for r in renders) if renders else None,
                        "latency_median_ms": statistics.median(lat),
                        "latency_p90_ms": sorted(lat)[int(0.9 * (len(lat) - 1))],
                    }
                )
                page.settle()
            if args.screenshot:
                page.page.locator(".jp-OutputArea-output").first.screenshot(path=args.screenshot)
        finally:
            page.close()
    for r in results:
        print(json.dumps(r))
    print(
        json.dumps(
            {
                "size": args.size,
                "fps_median": statistics.median(r["fps"] for r in results),
                "latency_median_ms": statistics.median(r["latency_median_ms"] for r in results),
                "moving_width_median": statistics.median(r["moving_width_median"] for r in results),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
