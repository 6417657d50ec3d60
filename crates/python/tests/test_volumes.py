"""Volumes: every shared dataset reads as the command line reads it, arrays are used in place,
and the two axis orders are the same volume."""

from __future__ import annotations

import pathlib
from typing import Any, Dict, List, Tuple

import numpy as np
import pytest

import vge
from conftest import ENGINE, cli_json

# (path under ../shared/datasets, raw options for headerless data)
CTHEAD_RAW: Dict[str, Any] = {"dims": (256, 256, 113), "dtype": "u16", "endian": "big"}
DATASETS: List[Tuple[str, Dict[str, Any]]] = [
    ("volvis-engine/engine.nhdr", {}),
    ("volvis-bonsai/bonsai.nhdr", {}),
    ("volvis-fuel/fuel.nhdr", {}),
    ("volvis-hydrogenatom/hydrogenAtom.nhdr", {}),
    ("volvis-marschnerlobb/marschnerlobb.nhdr", {}),
    ("volvis-neghip/neghip.nhdr", {}),
    ("volvis-tooth/tooth.nrrd", {}),
    ("vtk-ironprot/ironProt.vtk", {}),
    ("vtk-headsq", {}),
    ("itk-kmeans-t1/KmeansTest_T1UCharRaw.nii.gz", {}),
    ("lidc-chest-ct/LIDC2.mha", {}),
    ("cthead-dicom", {}),
    ("dicom-samples/series-ct2-irregular", {}),
    ("cthead", CTHEAD_RAW),
]
KEYS = ["format", "files", "dims", "spacing", "origin", "direction", "dtype", "range", "units",
        "modality", "rescale", "voxels", "bytes", "renderer_bytes", "histogram", "warnings"]


def _cli_args(raw: Dict[str, Any]) -> List[str]:
    if not raw:
        return []
    return ["--raw-dims", ",".join(map(str, raw["dims"])), "--raw-type", raw["dtype"],
            "--raw-endian", raw["endian"]]


@pytest.mark.parametrize("name,raw", DATASETS, ids=[d[0] for d in DATASETS])
def test_every_shared_dataset_reads_as_vge_info_says(datasets: pathlib.Path, cli: pathlib.Path,
                                                     name: str, raw: Dict[str, Any]) -> None:
    path = datasets / name
    if not path.exists():
        pytest.fail(f"{path} is listed but missing")
    want = cli_json(cli, "info", str(path), *_cli_args(raw))
    vol = vge.read(path, **raw)
    got = vol.info()
    for k in KEYS:
        assert got[k] == want[k], f"{name}: {k}: {got[k]!r} != {want[k]!r}"
    assert vol.dims == tuple(want["dims"])
    assert vol.range == tuple(want["range"])
    assert vol.to_numpy().shape == vol.shape == tuple(reversed(want["dims"]))


def test_a_file_volume_as_an_array_renders_the_same_image() -> None:
    v = vge.read(ENGINE)
    a = v.to_numpy()
    assert a.shape == (128, 256, 256) and a.dtype == np.uint8
    va = vge.Volume(a, spacing=v.spacing, origin=v.origin)
    assert not va.copied
    one = vge.render(v, size=96)
    two = vge.render(va, size=96)
    assert np.array_equal(one, two)


def test_a_c_ordered_zyx_array_is_used_in_place() -> None:
    a = np.zeros((40, 30, 20), dtype=np.int16)
    a[10:30, 5:25, 5:15] = 900
    v = vge.Volume(a, spacing=(1, 1, 2))
    assert not v.copied
    back = v.to_numpy()
    # The very buffer: same address, and a write through the array shows in the volume.
    assert back.__array_interface__["data"][0] == a.__array_interface__["data"][0]
    assert v.range == (0.0, 900.0)
    a[0, 0, 0] = -7
    assert v.range == (-7.0, 900.0)
    assert v.dims == (20, 30, 40) and v.spacing == (1.0, 1.0, 2.0)


def test_a_large_array_is_not_copied() -> None:
    # 256 MiB of voxels: a copy would show in the array count of the buffer's owners and in
    # the address; the volume holds the array itself.
    a = np.ones((256, 1024, 1024), dtype=np.uint8)
    v = vge.Volume(a)
    assert not v.copied
    assert v.to_numpy() is a
    assert np.shares_memory(v.to_numpy(), a)


def test_a_fortran_ordered_xyz_array_is_used_in_place_and_others_are_copied() -> None:
    zyx = np.random.default_rng(3).integers(0, 4000, size=(24, 20, 16), dtype=np.uint16)
    xyz = np.asfortranarray(zyx.T)  # indexed [x][y][z], x fastest in memory
    v = vge.Volume(xyz, axes="xyz")
    assert not v.copied
    assert np.shares_memory(v.to_numpy(), xyz)
    assert v.dims == (16, 20, 24)
    c_xyz = np.ascontiguousarray(zyx.T)  # [x][y][z] but z fastest: one copy
    w = vge.Volume(c_xyz, axes="xyz")
    assert w.copied and not np.shares_memory(w.to_numpy(), c_xyz)
    strided = vge.Volume(zyx[:, :, ::2])
    assert strided.copied and strided.dims == (8, 20, 24)
    big_endian = vge.Volume(zyx.astype(">u2"))
    assert big_endian.copied and big_endian.range == (float(zyx.min()), float(zyx.max()))


def test_zyx_and_xyz_give_the_same_image() -> None:
    rng = np.random.default_rng(7)
    zyx = np.zeros((30, 40, 50), dtype=np.float32)
    zyx[5:25, 10:30, 5:45] = rng.random((20, 20, 40), dtype=np.float32)
    zyx[12:18, 2:8, 40:48] = 2.0  # a marker that tells the axes apart
    a = vge.Volume(zyx, spacing=(1.0, 0.8, 1.5))
    b = vge.Volume(zyx.T, spacing=(1.0, 0.8, 1.5), axes="xyz")
    c = vge.Volume(np.ascontiguousarray(zyx.T), spacing=(1.0, 0.8, 1.5), axes="xyz")
    assert a.dims == b.dims == c.dims == (50, 40, 30)
    imgs = [vge.render(v, size=(80, 64), azimuth=30) for v in (a, b, c)]
    assert np.array_equal(imgs[0], imgs[1]) and np.array_equal(imgs[0], imgs[2])
    # The image is not empty: the marker and the block show.
    assert imgs[0][..., :3].max() > 50


def test_histogram_counts_every_finite_voxel() -> None:
    a = np.arange(1000, dtype=np.float64).reshape(10, 10, 10)
    a[0, 0, 0] = np.nan
    v = vge.Volume(a)
    counts, edges = v.histogram(10)
    assert counts.sum() == 999 and len(edges) == 11
    assert v.non_finite == 1 and v.range == (1.0, 999.0)
    ref, _ = np.histogram(a[np.isfinite(a)], bins=10, range=(1.0, 999.0))
    assert np.array_equal(counts, ref)


TIME = pathlib.Path(__file__).resolve().parents[2] / "io" / "tests" / "data" / "time"


def test_a_time_point_of_a_file_and_of_a_4d_array() -> None:
    """nibabel's 4-D NIfTI: each time point is that point saved alone; a 4-D array's point is
    the same volume; points the data lacks are ValueErrors."""
    for t in range(3):
        alone = vge.read(TIME / f"ball_t{t}.nrrd")
        point = vge.read(TIME / "ball4d.nii.gz", time=t)
        assert point.times == 3 and alone.times == 1
        assert np.array_equal(point.to_numpy(), alone.to_numpy())
    series = np.stack([vge.read(TIME / f"ball_t{t}.nrrd").to_numpy() for t in range(3)])
    for t in range(3):
        a = vge.Volume(series, axes="tzyx", time=t)
        b = vge.Volume(np.moveaxis(series, 0, -1).transpose(2, 1, 0, 3), axes="xyzt", time=t)
        assert a.times == 3 and b.times == 3
        assert np.array_equal(a.to_numpy(), series[t])
        assert np.array_equal(b.to_numpy("zyx"), series[t])
    with pytest.raises(ValueError, match="time point 3"):
        vge.read(TIME / "ball4d.nii.gz", time=3)
    with pytest.raises(ValueError, match="time is a time point 0..2"):
        vge.Volume(series, axes="tzyx", time=3)
    with pytest.raises(ValueError, match="one time point"):
        vge.Volume(series[0], time=1)
