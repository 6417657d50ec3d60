"""The reference readers read the OME-Zarr pyramids `vge convert` writes: zarr-python opens
every level (level 0 the source's voxels, each next level the 2x2x2 mean of the one before),
ome-zarr-py finds the image with its axes, scales and translations, and ome-zarr-models
validates the metadata (scripts/check-zarr-readers.py). And vge reads back what the
reference readers see."""

from __future__ import annotations

import importlib.util
import pathlib
import subprocess
from types import ModuleType

import numpy as np
import pytest

import vge
from conftest import REPO, _skip_or_fail


def _checker() -> ModuleType:
    for module in ("zarr", "ome_zarr", "ome_zarr_models"):
        if importlib.util.find_spec(module) is None:
            _skip_or_fail(f"{module} is not installed (pip install zarr ome-zarr ome-zarr-models)")
    spec = importlib.util.spec_from_file_location("check_zarr_readers", REPO / "scripts" / "check-zarr-readers.py")
    assert spec is not None and spec.loader is not None
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def test_reference_readers_read_what_vge_convert_writes(cli: pathlib.Path, tmp_path: pathlib.Path) -> None:
    checker = _checker()
    cases = [
        ("sharded", "u16", ["--zarr-version", "0.5", "--chunk", "16", "--shard", "32"]),
        ("plain", "i16", ["--zarr-version", "0.5", "--chunk", "24"]),
        ("v04", "f32", ["--zarr-version", "0.4", "--chunk", "16"]),
    ]
    for name, dtype, flags in cases:
        nrrd = tmp_path / f"{name}.nrrd"
        subprocess.run([str(cli), "synth", "turbulence", str(nrrd), "--size", "45,38,29", "--type", dtype,
                        "--spacing", "0.5,0.75,1.25"], check=True, capture_output=True)
        out = tmp_path / f"{name}.ome.zarr"
        r = subprocess.run([str(cli), "convert", str(nrrd), str(out), *flags], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert "3 levels" in r.stderr or "4 levels" in r.stderr, r.stderr
        # vge reads back the voxels it wrote, at every level the reference readers checked.
        assert np.array_equal(vge.read(out).to_numpy(), vge.read(nrrd).to_numpy())
    checker.check(tmp_path)
