#!/usr/bin/env python3
"""Level of detail, measured: `vge render --max-error E` of an OME-Zarr pyramid against the
full-resolution render of the same turntable.

For each E, every frame's estimated bound (what the render promised), its actual E_rel
against the in-core level-0 frame, the bricks at each level, and the frame's cost: the
probe's rendering plus the frame's (median over the turntable), against the in-core frame
(`vge bench frame`, median) and against the same bricks all at level 0 (`--max-error 0`).

    scripts/bench-lod.py VOLUME.ome.zarr [--size 256] [--frames 8] [--errors 0.5,1,2,4]

Prints one Markdown table; `--vge` names the binary (default target/release/vge).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return r.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("volume")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--errors", default="0.5,1,2,4")
    ap.add_argument("--elevation", default="20")
    ap.add_argument("--vge", default="target/release/vge")
    a = ap.parse_args()
    vge = a.vge
    common = [a.volume, "--size", str(a.size), "--elevation", a.elevation]
    with tempfile.TemporaryDirectory() as d:
        def frames(name):
            if a.frames == 1:
                return [os.path.join(d, f"{name}.png")]
            return [os.path.join(d, f"{name}_{i:03}.png") for i in range(a.frames)]

        def render(name, extra):
            out = os.path.join(d, f"{name}.png")
            cmd = [vge, "render", *common, "--turntable", str(a.frames), "--out", out, "--json", *extra]
            return json.loads(run(cmd))

        render("full", [])
        bench = json.loads(run([vge, "bench", "frame", *common, "--frames", str(a.frames), "--json"]))
        in_core = bench["median_ms"]

        def lod(e):
            j = render(f"lod{e}", ["--max-error", str(e)])
            fs = j["lod"]["frames"]
            cost = [f["render_ms"] + f["probe_render_ms"] for f in fs]
            errs = []
            for mine, full in zip(frames(f"lod{e}"), frames("full")):
                c = json.loads(run([vge, "compare", mine, full, "--json"]))
                errs.append(c["e_rel"])
            return j, fs, cost, errs

        j0, _, cost0, _ = lod(0)
        print(f"{a.volume}: {j0['dims']} voxels, {j0['bricks']} bricks, {j0['lod']['levels']} levels, "
              f"{a.size}x{a.size}, {a.frames}-frame turntable at elevation {a.elevation}; "
              f"in core {in_core:.1f} ms a frame (vge bench frame, median), "
              f"the bricks at level 0 {statistics.median(cost0):.1f} ms")
        print()
        print("| --max-error | bound (max over frames) | actual E_rel (max) | frames over their bound | bricks per level (first frame) | frame ms (median: probe + frame) | vs in core | vs bricks at level 0 |")
        print("|---|---|---|---|---|---|---|---|")
        for e in [float(x) for x in a.errors.split(",")]:
            _, fs, cost, errs = lod(e)
            bounds = [f["bound"] for f in fs]
            over = sum(1 for b, x in zip(bounds, errs) if x > b)
            med = statistics.median(cost)
            print(f"| {e:g} | {max(bounds):.2f} | {max(errs):.2f} | {over} of {len(errs)} | "
                  f"{fs[0]['bricks_at_level']} | {med:.1f} | {in_core / med:.2f}x | "
                  f"{statistics.median(cost0) / med:.2f}x |")


if __name__ == "__main__":
    main()
