#!/usr/bin/env python3
"""Writes the time-series fixtures of crates/io/tests/data/time/ with the reference writers.

A 20x16x12 int16 volume over 3 time points (a ball moving along x over a ramp), spacing
0.8 x 0.9 x 1.5 mm, 2.5 s apart:
- `ball4d.nii.gz`: nibabel, a 4-D NIfTI-1 (dim[4] = 3, pixdim[4] = 2.5, units mm and s);
- `ball4d.nrrd`: pynrrd, a 4-D NRRD whose last axis is `time` (gzip), in RAS as the NIfTI is;
- `ball_t0.nrrd` .. `ball_t2.nrrd`: pynrrd, each time point alone (raw), the voxels the
  4-D files must give for `--time T`.
Needs numpy, nibabel and pynrrd: `pip install numpy nibabel pynrrd`.
"""
import pathlib
import sys

import nibabel
import nrrd
import numpy as np

out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "crates/io/tests/data/time")
out.mkdir(parents=True, exist_ok=True)
nx, ny, nz, nt = 20, 16, 12, 3
spacing = (0.8, 0.9, 1.5)
x, y, z = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
frames = []
for t in range(nt):
    cx = 5 + 5 * t
    ball = (x - cx) ** 2 + (y - 8) ** 2 + ((z - 6) * 1.5) ** 2 <= 16
    v = (x * 3 + y * 2 + z).astype(np.int16) + np.where(ball, 1000, 0).astype(np.int16) + 10 * t
    frames.append(v)  # indexed [x, y, z]
data4 = np.stack(frames, axis=-1)  # [x, y, z, t]

# nibabel: array axes are i, j, k, t (x fastest on disk, as NIfTI stores it).
affine = np.diag([spacing[0], spacing[1], spacing[2], 1.0])
img = nibabel.Nifti1Image(data4, affine)
img.header.set_xyzt_units("mm", "sec")
img.header["pixdim"][4] = 2.5
nibabel.save(img, out / "ball4d.nii.gz")

# pynrrd: array axes in NRRD's order (fastest first) with index_order "F".
header4 = {
    "kinds": ["domain", "domain", "domain", "time"],
    "space": "right-anterior-superior",
    "space directions": np.array(
        [[spacing[0], 0, 0], [0, spacing[1], 0], [0, 0, spacing[2]], [np.nan, np.nan, np.nan]]
    ),
    "encoding": "gzip",
}
nrrd.write(str(out / "ball4d.nrrd"), data4, header4, index_order="F")
for t, v in enumerate(frames):
    header3 = {
        "space": "right-anterior-superior",
        "space directions": np.diag(spacing),
        "encoding": "raw",
        "endian": "little",
    }
    nrrd.write(str(out / f"ball_t{t}.nrrd"), v, header3, index_order="F")
print("wrote", out)
