"""Renders a volume with vge from Python: a frame, a turntable, a colormap TF and a MIP.

The script form of docs/python-example.ipynb. From the checkout, with the shared datasets beside it:

    python crates/python/examples/render_engine.py ../shared/datasets/volvis-engine/engine.nhdr --out engine.png

writes engine.png (the frame), engine-turntable.png (an animated PNG), engine-magma.png (a
colormap transfer function) and engine-mip.png (a maximum intensity projection), and prints what
each frame cost. Any file vge reads will do (a DICOM folder, NIfTI, MetaImage, TIFF, ...).
"""

import argparse
import os

import vge


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("volume", help="a volume file or DICOM folder, e.g. ../shared/datasets/volvis-engine/engine.nhdr")
    ap.add_argument("--out", default="engine.png", help="the frame's PNG; the others are named after it (default engine.png)")
    ap.add_argument("--size", type=int, default=512, help="image width and height in pixels (default 512)")
    ap.add_argument("--tf", default=None, help=f"a preset ({', '.join(vge.PRESETS)}) or a TF file; default automatic")
    ap.add_argument("--colormap", default="magma", help=f"the colormap TF's colours ({', '.join(vge.COLORMAPS)})")
    ap.add_argument("--turntable", type=int, default=24, metavar="N", help="frames in the turntable (default 24, 0 for none)")
    ap.add_argument("--azimuth", type=float, default=30.0)
    ap.add_argument("--elevation", type=float, default=20.0)
    args = ap.parse_args()

    try:
        vol = vge.read(args.volume)
        tf = vge.TransferFunction.load(args.tf) if args.tf and os.path.isfile(args.tf) else args.tf
        r = vge.Renderer(vol, tf=tf)
    except (OSError, ValueError, MemoryError) as e:
        ap.exit(1, f"render_engine.py: {e}\n")  # the message names the file and the place
    print(vol)
    stem, _ = os.path.splitext(args.out)
    view = dict(size=args.size, azimuth=args.azimuth, elevation=args.elevation)

    def report(path: str, frame: vge.Frame) -> None:
        s = frame.stats
        print(f"wrote {path}: {s['width']}x{s['height']}, {s['ms']:.0f} ms, {s['samples'] / 1e6:.1f} M samples, TF {s['tf']}")

    frame = r.render(**view)
    frame.save(args.out)
    report(args.out, frame)

    if args.turntable > 0:
        frames = r.turntable(args.turntable, size=max(args.size // 2, 1), elevation=args.elevation)
        path = f"{stem}-turntable.png"
        r.save(path, delay_ms=80)
        print(f"wrote {path}: {len(frames)} frames, {frames[-1].stats['frames_ms']:.0f} ms in all")

    # Colour from a colormap over the upper three quarters of the values, opacity a soft step.
    lo, hi = vol.range
    cmap = vge.TransferFunction.from_colormap(args.colormap, clim=(lo + 0.25 * (hi - lo), hi), opacity="sigmoid")
    frame = r.render(tf=cmap, **view)
    path = f"{stem}-{args.colormap}.png"
    frame.save(path)
    report(path, frame)

    frame = r.render(mode="mip", **view)
    path = f"{stem}-mip.png"
    frame.save(path)
    report(path, frame)
    lo, hi = frame.stats["window"]
    print(f"  the MIP's window: {lo:g} .. {hi:g}")


if __name__ == "__main__":
    main()
