#!/usr/bin/env python3
"""Opens the OME-Zarr pyramids vge writes with the reference readers and checks them.

    cargo run -p vge-io --example zarr_pyramids -- target/zarr-check
    target/zarr-venv/bin/python scripts/check-zarr-readers.py target/zarr-check

For each NAME.ome.zarr beside NAME.nrrd (the source's voxels, raw): zarr-python opens every
level, level 0 equals the NRRD, and each level k+1 equals the 2x2x2 mean of level k computed
here with numpy (the last voxel of an odd side averaged with what exists, integers rounded half
up); ome-zarr-py's reader finds the image, its axes z, y, x in millimetres, and every level's
scale (the spacing times 2^k) and translation (the centre of its first voxel), and its
dask arrays hold the same voxels; ome-zarr-models validates the metadata against the spec.
Exits non-zero on the first disagreement. Written for a pytest wrapper: `check(dir)`.
"""

import sys
from pathlib import Path

import numpy as np
import zarr


def read_nrrd(path):
    """A raw NRRD as written by vge's NrrdStream: (array z,y,x; spacing x,y,z; origin x,y,z)."""
    data = path.read_bytes()
    head, _, body = data.partition(b"\n\n")
    fields = {}
    for line in head.decode().splitlines()[1:]:
        if ":" in line and not line.startswith("#"):
            k, v = line.split(":", 1)
            fields[k.strip()] = v.strip()
    assert fields["encoding"] == "raw" and fields["endian"] == "little", fields
    types = {"ushort": "<u2", "short": "<i2", "float": "<f4", "uint16": "<u2", "int16": "<i2"}
    nx, ny, nz = (int(v) for v in fields["sizes"].split())
    a = np.frombuffer(body, dtype=types[fields["type"]]).reshape(nz, ny, nx)
    dirs = [
        [float(c) for c in d.strip("()").split(",")]
        for d in fields["space directions"].split()
    ]
    spacing = [dirs[i][i] for i in range(3)]
    origin = [float(c) for c in fields["space origin"].strip("()").split(",")]
    return a, spacing, origin


def mean2(a):
    """The 2x2x2 mean of a z,y,x array: an odd side's last voxel averages what exists."""
    nz, ny, nx = a.shape
    pad = [(0, nz % 2), (0, ny % 2), (0, nx % 2)]
    v = np.pad(a.astype(np.float64), pad)
    w = np.pad(np.ones(a.shape), pad)
    sz, sy, sx = v.shape
    s = v.reshape(sz // 2, 2, sy // 2, 2, sx // 2, 2).sum(axis=(1, 3, 5))
    n = w.reshape(sz // 2, 2, sy // 2, 2, sx // 2, 2).sum(axis=(1, 3, 5))
    m = s / n
    if np.issubdtype(a.dtype, np.integer):
        return np.floor(m + 0.5).astype(a.dtype)
    return m.astype(a.dtype)


def close(a, b):
    return np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=1e-12)


def check_zarr_python(path, source):
    g = zarr.open_group(path, mode="r")
    ms = g.attrs["ome"]["multiscales"] if "ome" in g.attrs else g.attrs["multiscales"]
    paths = [d["path"] for d in ms[0]["datasets"]]
    assert len(paths) >= 3, paths
    prev = None
    for k, p in enumerate(paths):
        a = g[p][...]
        if k == 0:
            assert a.shape == source.shape, (a.shape, source.shape)
            assert a.dtype == source.dtype, (a.dtype, source.dtype)
            assert np.array_equal(a, source), "level 0 differs from the source"
        else:
            want = mean2(prev)
            assert a.shape == want.shape, (k, a.shape, want.shape)
            if np.issubdtype(a.dtype, np.floating):
                assert np.allclose(a, want, rtol=1e-6, atol=1e-4), f"level {k} differs"
            else:
                assert np.array_equal(a, want), f"level {k} is not the mean of level {k - 1}"
        prev = a
    return g, paths


def check_ome_zarr_py(path, source, spacing, origin, paths):
    from ome_zarr.format import FormatV04, FormatV05
    from ome_zarr.io import parse_url
    from ome_zarr.reader import Multiscales, Reader

    v3 = (path / "zarr.json").exists()
    nodes = list(Reader(parse_url(str(path), fmt=FormatV05() if v3 else FormatV04()))())
    image = next(n for n in nodes if any(isinstance(s, Multiscales) for s in n.specs))
    axes = image.metadata["axes"]
    assert [a["name"] for a in axes] == ["z", "y", "x"], axes
    assert all(a.get("unit") == "millimeter" and a.get("type") == "space" for a in axes)
    assert len(image.data) == len(paths), (len(image.data), paths)
    assert np.array_equal(np.asarray(image.data[0]), source), "ome-zarr-py's level 0"
    for k, ct in enumerate(image.metadata["coordinateTransformations"]):
        f = 2**k
        scale = next(t["scale"] for t in ct if t["type"] == "scale")
        translation = next(t["translation"] for t in ct if t["type"] == "translation")
        want_scale = [s * f for s in reversed(spacing)]
        want_translation = [o + (f - 1) / 2 * s for o, s in zip(reversed(origin), reversed(spacing))]
        assert close(scale, want_scale), (k, scale, want_scale)
        assert close(translation, want_translation), (k, translation, want_translation)
        shape = np.asarray(image.data[k]).shape
        want = tuple(-(-n // f) for n in source.shape)
        assert shape == want, (k, shape, want)


def check_models(g):
    """ome-zarr-models' validation of the metadata (skipped if the package is missing)."""
    try:
        if "ome" in g.attrs:
            from ome_zarr_models.v05 import Image
        else:
            from ome_zarr_models.v04 import Image
    except ImportError:
        return "skipped (no ome-zarr-models)"
    Image.from_zarr(g)
    return "valid"


def check(folder):
    folder = Path(folder)
    pyramids = sorted(folder.glob("*.ome.zarr"))
    assert pyramids, f"no *.ome.zarr in {folder}"
    for path in pyramids:
        source, spacing, origin = read_nrrd(path.with_name(path.name.replace(".ome.zarr", ".nrrd")))
        g, paths = check_zarr_python(path, source)
        check_ome_zarr_py(path, source, spacing, origin, paths)
        models = check_models(g)
        print(f"{path.name}: {len(paths)} levels, zarr-python and ome-zarr-py agree; "
              f"ome-zarr-models: {models}")


if __name__ == "__main__":
    check(sys.argv[1] if len(sys.argv) > 1 else "target/zarr-check")
