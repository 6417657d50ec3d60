"""Transfer functions: points, presets, files and colormaps."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

import vge
from conftest import ENGINE, REPO


def test_points_round_trip_through_json(tmp_path: pathlib.Path) -> None:
    tf = vge.TransferFunction([(0, 0), (100, 0.5)], [(0, 1, 0, 0), (100, 0, 0, 1)], unit_distance=2.0,
                              gradient_opacity=[(0, 0), (10, 1)])
    doc = json.loads(tf.to_json())
    assert doc["opacity"] == [[0, 0], [100, 0.5]] and doc["unit_distance"] == 2.0
    assert tf.opacity_at(50) == pytest.approx(0.25)
    assert tf.color_at(50) == pytest.approx((0.5, 0, 0.5))
    p = tmp_path / "tf.json"
    tf.save(p)
    back = vge.TransferFunction.load(p)
    assert back.to_json() == tf.to_json()


def test_the_default_tf_is_the_command_lines_automatic_one() -> None:
    v = vge.read(ENGINE)
    r = vge.Renderer(v)
    assert r.tf.name == "soft (auto)"
    assert r.tf.to_json() == vge.TransferFunction.auto(v).to_json()


def test_every_preset_loads_on_the_engine() -> None:
    v = vge.read(ENGINE)
    for name in vge.PRESETS:
        with pytest.warns() if name.startswith("ct-") else _nothing():
            tf = vge.TransferFunction.preset(name, v)
        assert tf.name == name


class _nothing:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *a: object) -> None:
        return None


def test_a_paraview_colormap_file_loads(tmp_path: pathlib.Path) -> None:
    pv = [{"Name": "test", "RGBPoints": [0, 0, 0, 1, 255, 1, 0, 0], "Points": [0, 0, 0.5, 0, 255, 1, 0.5, 0]}]
    p = tmp_path / "pv.json"
    p.write_text(json.dumps(pv))
    tf = vge.TransferFunction.load(p)
    assert tf.color_at(255) == pytest.approx((1, 0, 0))
    assert tf.opacity_at(255) == pytest.approx(1)


def test_builtin_colormaps_have_their_published_ends() -> None:
    ends = {
        "viridis": ((0x44, 0x01, 0x54), (0xFD, 0xE7, 0x25)),
        "magma": ((0x00, 0x00, 0x04), (0xFC, 0xFD, 0xBF)),
        "inferno": ((0x00, 0x00, 0x04), (0xFC, 0xFF, 0xA4)),
        "plasma": ((0x0D, 0x08, 0x87), (0xF0, 0xF9, 0x21)),
        "gray": ((0, 0, 0), (255, 255, 255)),
        "bone": ((0, 0, 0), (255, 255, 255)),
    }
    for name in vge.COLORMAPS:
        tf = vge.TransferFunction.from_colormap(name, clim=(0, 1))
        lo = tuple(round(c * 255) for c in tf.color_at(0))
        hi = tuple(round(c * 255) for c in tf.color_at(1))
        if name in ends:
            assert (lo, hi) == ends[name], name
        r = vge.TransferFunction.from_colormap(name + "_r", clim=(0, 1))
        assert tuple(round(c * 255) for c in r.color_at(0)) == hi
    assert tf.opacity_at(0) == 0 and tf.opacity_at(1) == 1


def test_a_matplotlib_like_colormap_object_is_called() -> None:
    class Red:
        """Behaves like matplotlib.colors.Colormap: values in [0, 1] to RGBA rows."""

        def __call__(self, t: np.ndarray) -> np.ndarray:
            return np.stack([t, np.zeros_like(t), 1 - t, np.ones_like(t)], axis=1)

    tf = vge.TransferFunction.from_colormap(Red(), clim=(100, 200), opacity=[(100, 0), (200, 0.3)])
    assert tf.name == "colormap Red 100..200"
    assert tf.color_at(150) == pytest.approx((0.5, 0, 0.5), abs=1e-3)
    assert tf.opacity_at(200) == pytest.approx(0.3)


def test_a_colormap_clim_defaults_to_the_volume_range() -> None:
    v = vge.read(ENGINE)
    tf = vge.TransferFunction.from_colormap("magma", volume=v)
    assert tf.opacity_at(v.range[1]) == 1


def test_an_array_in_hu_takes_the_ct_presets_without_a_warning(datasets: pathlib.Path) -> None:
    ct = vge.read(datasets / "cthead-dicom")
    assert ct.units == "HU"
    hu = ct.to_numpy()
    plain = vge.Volume(hu, spacing=ct.spacing)
    with pytest.warns(UserWarning, match="Hounsfield"):
        vge.TransferFunction.preset("ct-bone", plain)
    assert "--" not in str(vge._vge.TransferFunction.preset_mismatch("ct-bone", plain._native))
    tagged = vge.Volume(hu, spacing=ct.spacing, units="HU")
    assert tagged.units == "HU"
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = vge.TransferFunction.preset("ct-bone", tagged)
    assert a.to_json() == vge.TransferFunction.preset("ct-bone", ct).to_json()


def test_warnings_name_the_callers_line() -> None:
    a = np.ones((6, 6, 6), np.float32)
    a[0, 0, 0] = np.nan
    with pytest.warns(UserWarning, match="1 voxel is NaN") as w:
        vge.render(a, size=8)
    assert w[0].filename == __file__
    assert vge.TransferFunction.from_colormap("viridis", clim=(0, 1)).name == "colormap viridis 0..1"
