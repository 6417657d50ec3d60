#!/usr/bin/env python3
"""A demonstration segmentation of the shared chest CT (LIDC2.mha), by thresholds: label 1
"bone" (values >= 200) and label 2 "vessels" (the contrast-filled heart and great vessels,
110..199, away from bone), written as a 3D Slicer segmentation (.seg.nrrd, gzip) at half the
CT's resolution with its own geometry, and an ITK-SNAP label description file.

Not a clinical segmentation: thresholds only, to show labels rendered with their scan
(docs/labels.md). Needs numpy.

    python3 scripts/demo-labels.py ../shared/datasets/lidc-chest-ct/LIDC2.mha out/
"""

import gzip
import sys
import zlib
from pathlib import Path

import numpy as np


def read_mha(path):
    """The voxels (z, y, x) and header fields of an attached, zlib-compressed MetaImage."""
    raw = Path(path).read_bytes()
    fields = {}
    pos = 0
    while True:
        end = raw.index(b"\n", pos)
        line = raw[pos:end].decode()
        pos = end + 1
        k, v = (s.strip() for s in line.split("=", 1))
        fields[k] = v
        if k == "ElementDataFile":
            break
    dims = [int(x) for x in fields["DimSize"].split()]
    data = raw[pos:]
    if fields.get("CompressedData") == "True":
        data = zlib.decompress(data)
    vox = np.frombuffer(data, np.uint8).reshape(dims[::-1])
    return vox, fields


def segment(ct):
    bone = ct >= 200
    # Contrast blood: bright, but not the partial-volume rim of bone (every 6-neighbour too).
    blood = (ct >= 110) & (ct < 200)
    inner = blood.copy()
    for axis in range(3):
        for shift in (-1, 1):
            inner &= np.roll(blood, shift, axis=axis)
    labels = np.zeros(ct.shape, np.uint8)
    labels[inner] = 2
    labels[bone] = 1
    return labels


def main():
    src, out = Path(sys.argv[1]), Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    ct, f = read_mha(src)
    labels = segment(ct)
    # Half resolution: a label per 2x2x2 block of the CT (bone where any voxel of the block
    # is bone, so that thin ribs stay; else vessels where any is), the spacing doubled and the
    # origin unchanged (the coarse voxel centres at the CT's even voxels).
    nz, ny, nx = (d - d % 2 for d in labels.shape)
    blocks = labels[:nz, :ny, :nx].reshape(nz // 2, 2, ny // 2, 2, nx // 2, 2)
    bone_any = (blocks == 1).any(axis=(1, 3, 5))
    vessel_any = (blocks == 2).any(axis=(1, 3, 5))
    half = np.where(bone_any, 1, np.where(vessel_any, 2, 0)).astype(np.uint8)
    m = [float(x) for x in f["TransformMatrix"].split()]
    sp = [float(x) * 2 for x in f["ElementSpacing"].split()]
    origin = [float(x) for x in f["Offset"].split()]
    # MetaImage's TransformMatrix is row-major with the axis directions as its columns.
    cols = [[m[0 + c], m[3 + c], m[6 + c]] for c in range(3)]
    dirs = " ".join(
        "(" + ",".join(repr(cols[a][r] * sp[a]) for r in range(3)) + ")" for a in range(3)
    )
    nz, ny, nx = half.shape
    header = [
        "NRRD0004",
        "type: unsigned char",
        "dimension: 3",
        "space: left-posterior-superior",
        f"sizes: {nx} {ny} {nz}",
        f"space directions: {dirs}",
        "kinds: domain domain domain",
        "encoding: gzip",
        f"space origin: ({origin[0]!r},{origin[1]!r},{origin[2]!r})",
        "Segment0_Color:=0.95 0.9 0.75",
        "Segment0_ID:=bone",
        "Segment0_LabelValue:=1",
        "Segment0_Layer:=0",
        "Segment0_Name:=bone",
        "Segment1_Color:=0.85 0.15 0.15",
        "Segment1_ID:=vessels",
        "Segment1_LabelValue:=2",
        "Segment1_Layer:=0",
        "Segment1_Name:=vessels",
    ]
    seg = out / "lidc-labels.seg.nrrd"
    seg.write_bytes(("\n".join(header) + "\n\n").encode() + gzip.compress(half.tobytes()))
    (out / "lidc-labels.txt").write_text(
        "# ITK-SNAP Label Description File\n"
        '    0     0    0    0        0  0  0    "Clear Label"\n'
        '    1   242  230  191        1  1  1    "bone"\n'
        '    2   217   38   38        1  1  1    "vessels"\n'
    )
    counts = np.bincount(half.ravel(), minlength=3)
    print(f"wrote {seg} ({nx}x{ny}x{nz}; voxels by label {counts.tolist()}) and {out / 'lidc-labels.txt'}")


if __name__ == "__main__":
    main()
