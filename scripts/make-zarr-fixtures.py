#!/usr/bin/env python3
"""Writes the OME-Zarr fixtures of crates/io/tests/zarr.rs with the reference writers.

Held-out data: vge's reader is checked against files that zarr-python and ome-zarr-py wrote,
not against its own writer. Each fixture comes with a raw NRRD of the voxels the test reads
(written here with numpy: header text + bytes), so the test compares dims, spacing, origin
and every voxel.

    python3 -m venv target/zarr-venv
    target/zarr-venv/bin/pip install zarr ome-zarr numpy numcodecs
    target/zarr-venv/bin/python scripts/make-zarr-fixtures.py

Writes crates/io/tests/data/zarr/ (replacing what is there). The volumes are 20x16x12
(x, y, z) so that the whole folder stays a few tens of KB.
"""

import shutil
import sys
import warnings
from pathlib import Path

import numcodecs
import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from ome_zarr.format import FormatV04
from ome_zarr.writer import write_multiscale

OUT = Path(__file__).resolve().parent.parent / "crates" / "io" / "tests" / "data" / "zarr"

# z, y, x: the numpy (C-order) shape of level 0.
SHAPE = (12, 16, 20)
# Micrometres per voxel (z, y, x) and the translation of voxel 0, in micrometres.
SCALE_UM = [2.0, 0.8, 0.5]
TRANSLATION_UM = [10.0, -5.0, 3.0]


def base(dtype=np.uint16, offset=0):
    """A pattern where every voxel differs from its neighbours along each axis."""
    z, y, x = np.indices(SHAPE)
    v = (x * 7 + y * 13 + z * 29 + (x * y) % 17 + offset) % 4000
    return v.astype(dtype)


def halve(a):
    """Level 1: every second voxel (the reader checks shapes, not how a level was made)."""
    return a[..., ::2, ::2, ::2].copy()


def axes(lead, unit="micrometer"):
    kinds = {"t": "time", "c": "channel"}
    out = []
    for name in lead:
        ax = {"name": name, "type": kinds[name]}
        if name == "t":
            ax["unit"] = "second"
        out.append(ax)
    out += [{"name": n, "type": "space", "unit": unit} for n in "zyx"]
    return out


def transforms(lead_scale, levels, scale, translation):
    """Per level: scale doubled per level, translation to the centre of the coarse voxel."""
    out = []
    for k in range(levels):
        f = 2**k
        s = [sc * f for sc in scale]
        t = [tr + (f - 1) / 2 * sc for tr, sc in zip(translation, scale)]
        out.append(
            [
                {"type": "scale", "scale": lead_scale + s},
                {"type": "translation", "translation": [0.0] * len(lead_scale) + t},
            ]
        )
    return out


def nrrd(path, a, spacing_mm, origin_mm):
    """A raw little-endian NRRD of `a` (z, y, x C-order: x fastest on disk)."""
    types = {
        np.dtype("uint8"): "uint8",
        np.dtype("int8"): "int8",
        np.dtype("uint16"): "uint16",
        np.dtype("int16"): "int16",
        np.dtype("uint32"): "uint32",
        np.dtype("int32"): "int32",
        np.dtype("float32"): "float",
        np.dtype("float64"): "double",
    }
    a = np.ascontiguousarray(a)
    nz, ny, nx = a.shape
    sx, sy, sz = spacing_mm
    header = (
        "NRRD0004\n"
        "# the voxels of an OME-Zarr fixture (scripts/make-zarr-fixtures.py)\n"
        f"type: {types[a.dtype.newbyteorder('=')]}\n"
        "dimension: 3\n"
        "space: left-posterior-superior\n"
        f"sizes: {nx} {ny} {nz}\n"
        f"space directions: ({sx!r},0,0) (0,{sy!r},0) (0,0,{sz!r})\n"
        "kinds: domain domain domain\n"
        "endian: little\n"
        "encoding: raw\n"
        f"space origin: ({origin_mm[0]!r},{origin_mm[1]!r},{origin_mm[2]!r})\n"
        "\n"
    )
    path.write_bytes(header.encode() + a.astype(a.dtype.newbyteorder("<")).tobytes())


def mm(zyx_um):
    """z, y, x micrometres to x, y, z millimetres."""
    return [v / 1000.0 for v in reversed(zyx_um)]


def ome_v04_blosc():
    """ome-zarr-py's own 0.4 writer (Zarr v2, its default blosc compressor)."""
    a = base()
    g = zarr.open_group(OUT / "v04_blosc.ome.zarr", mode="w", zarr_format=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        write_multiscale(
            [a, halve(a)],
            g,
            fmt=FormatV04(),
            axes=axes(""),
            coordinate_transformations=transforms([], 2, SCALE_UM, TRANSLATION_UM),
            storage_options={
                "chunks": (6, 8, 10),
                "compressor": numcodecs.Blosc(cname="zstd", clevel=5, shuffle=1),
            },
            name="v04 blosc",
        )
    nrrd(OUT / "v04_blosc.nrrd", a, mm(SCALE_UM), mm(TRANSLATION_UM))


def multiscales(lead, levels, lead_scale, version, name, unit="micrometer"):
    m = {
        "axes": axes(lead, unit),
        "datasets": [
            {"path": str(k), "coordinateTransformations": ct}
            for k, ct in enumerate(
                transforms(lead_scale, levels, SCALE_UM, TRANSLATION_UM)
            )
        ],
        "name": name,
    }
    if version == "0.4":
        m["version"] = "0.4"
    return [m]


def zarr_v3(path, levels, lead, lead_scale, name, **array_kwargs):
    """A Zarr v3 group written by zarr-python with OME-Zarr 0.5 attributes given by hand
    (ome-zarr-py's 0.5 writer is not complete)."""
    root = zarr.open_group(path, mode="w", zarr_format=3)
    root.attrs["ome"] = {
        "version": "0.5",
        "multiscales": multiscales(lead, len(levels), lead_scale, "0.5", name),
    }
    for k, a in enumerate(levels):
        arr = root.create_array(
            str(k),
            shape=a.shape,
            dtype=a.dtype,
            dimension_names=list(lead) + ["z", "y", "x"],
            **array_kwargs,
        )
        arr[...] = a


def ome_v05_sharded_zstd():
    a = base()
    zarr_v3(
        OUT / "v05_sharded.ome.zarr",
        [a, halve(a)],
        "",
        [],
        "v05 sharded zstd",
        chunks=(4, 4, 8),
        shards=(8, 8, 16),
        compressors=[ZstdCodec(level=3)],
    )
    nrrd(OUT / "v05_sharded.nrrd", a, mm(SCALE_UM), mm(TRANSLATION_UM))


def ome_v04_gzip_f32_big_endian():
    """Zarr v2 written by zarr-python, gzip, big-endian float32, units in millimetres."""
    a = (base(np.float32) * np.float32(0.25) - np.float32(100.0)).astype(">f4")
    path = OUT / "v04_gzip.ome.zarr"
    root = zarr.open_group(path, mode="w", zarr_format=2)
    root.attrs["multiscales"] = multiscales("", 2, [], "0.4", "v04 gzip", "millimeter")
    for k, lv in enumerate([a, halve(a)]):
        arr = root.create_array(
            str(k),
            shape=lv.shape,
            dtype=">f4",
            chunks=(5, 7, 9),
            compressors=[numcodecs.GZip(level=6)],
            chunk_key_encoding={"name": "v2", "separator": "/"},
        )
        arr[...] = lv
    nrrd(
        OUT / "v04_gzip.nrrd",
        a.astype("<f4"),
        [v for v in reversed(SCALE_UM)],
        [v for v in reversed(TRANSLATION_UM)],
    )


def ome_v05_tzyx():
    """Three time points 2.5 s apart, int16 (negative values), plain zstd chunks."""
    a = np.stack([base(np.int16, 300 * t) - 1000 for t in range(3)])
    zarr_v3(
        OUT / "v05_tzyx.ome.zarr",
        [a, halve(a)],
        "t",
        [2.5],
        "v05 tzyx",
        chunks=(1, 6, 8, 10),
        compressors=[ZstdCodec(level=1)],
    )
    nrrd(OUT / "v05_tzyx_t2.nrrd", a[2], mm(SCALE_UM), mm(TRANSLATION_UM))


def ome_v04_czyx():
    """Two channels of uint8 through ome-zarr-py's 0.4 writer."""
    a = np.stack([(base(np.uint16, 50 * c) % 251).astype(np.uint8) for c in range(2)])
    g = zarr.open_group(OUT / "v04_czyx.ome.zarr", mode="w", zarr_format=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        write_multiscale(
            [a, halve(a)],
            g,
            fmt=FormatV04(),
            axes=axes("c"),
            coordinate_transformations=transforms([1.0], 2, SCALE_UM, TRANSLATION_UM),
            storage_options={"chunks": (1, 12, 16, 20)},
            name="v04 czyx",
        )
    nrrd(OUT / "v04_czyx_c1.nrrd", a[1], mm(SCALE_UM), mm(TRANSLATION_UM))


def main():
    if OUT.exists():
        shutil.rmtree(OUT)
    OUT.mkdir(parents=True)
    ome_v04_blosc()
    ome_v05_sharded_zstd()
    ome_v04_gzip_f32_big_endian()
    ome_v05_tzyx()
    ome_v04_czyx()
    total = sum(f.stat().st_size for f in OUT.rglob("*") if f.is_file())
    print(f"wrote {OUT} ({total} bytes)", file=sys.stderr)


if __name__ == "__main__":
    main()
