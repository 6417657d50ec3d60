"""Bad input: clear Python exceptions, never a crash, never a user's file replaced."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import vge
from conftest import ENGINE


@pytest.mark.parametrize(
    "array,exc,words",
    [
        (np.zeros((4, 4, 4, 2), np.uint8), ValueError, "3-D"),
        (np.zeros((4, 4), np.uint8), ValueError, "3-D"),
        (np.zeros((0, 4, 4), np.uint8), ValueError, "empty"),
        (np.full((4, 4, 4), np.nan, np.float32), ValueError, "no finite value"),
        (np.empty((2, 2, 2), dtype=object), TypeError, "object"),
        (np.full((2, 2, 2), 1 << 40, np.int64), TypeError, "outside int32: cast it"),
        (np.zeros((2, 2, 2), np.complex64), TypeError, "complex"),
    ],
)
def test_bad_arrays_raise(array: np.ndarray, exc: type, words: str) -> None:
    with pytest.raises(exc, match=words):
        vge.Volume(array)


@pytest.mark.parametrize(
    "kw,words",
    [
        ({"spacing": (1, 0, 1)}, "positive"),
        ({"spacing": (1, -2, 1)}, "positive"),
        ({"spacing": (1, 1)}, "three"),
        ({"spacing": (1, float("nan"), 1)}, "finite"),
        ({"spacing": "abc"}, "three numbers"),
        ({"origin": (0, float("inf"), 0)}, "finite"),
        ({"axes": "yxz"}, "axes"),
    ],
)
def test_bad_placement_raises(kw: dict, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        vge.Volume(np.zeros((3, 3, 3), np.uint8), **kw)


def test_unreadable_files_name_the_file(tmp_path: pathlib.Path) -> None:
    missing = tmp_path / "nope.nrrd"
    with pytest.raises(OSError, match="nope.nrrd"):
        vge.read(missing)
    short = tmp_path / "short.nrrd"
    short.write_bytes(b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 10 10 10\nencoding: raw\n\n" + b"\0" * 50)
    with pytest.raises(ValueError, match="short.nrrd"):
        vge.read(short)
    liar = tmp_path / "liar.nrrd"
    liar.write_bytes(b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n\n")
    with pytest.raises(ValueError, match="liar.nrrd"):
        vge.read(liar)
    unknown = tmp_path / "scan.bin"
    unknown.write_bytes(b"\x01\x02" * 64)
    with pytest.raises(ValueError, match="dims=") as e:
        vge.read(unknown)
    assert "--raw" not in str(e.value)
    with pytest.raises(ValueError, match="endian"):
        vge.read(short, dims=(2, 2, 2), dtype="u16")
    with pytest.raises(ValueError, match="not one of"):
        vge.read(short, dims=(2, 2, 2), dtype="u8", colour="red")


@pytest.mark.parametrize(
    "kw,exc,words",
    [
        ({"opacity": [(0, float("nan"))]}, ValueError, r"opacity\[0\]\[1\]"),
        ({"opacity": [(0, 0.5, 1)]}, ValueError, r"opacity\[0\] is 2 numbers"),
        ({"opacity": 5}, ValueError, "list"),
        ({"opacity": [(0, 0), (1, 1)], "color": [(0, 1, 1)]}, ValueError, r"color\[0\]"),
        ({"opacity": [(0, 0), (1, 2)]}, ValueError, "opacity"),
        ({"opacity": [(0, 0), (1, 1)], "unit_distance": 0}, ValueError, "unit_distance"),
    ],
)
def test_bad_transfer_functions_raise(kw: dict, exc: type, words: str) -> None:
    with pytest.raises(exc, match=words):
        vge.TransferFunction(**kw)


def test_bad_presets_colormaps_and_files(tmp_path: pathlib.Path) -> None:
    v = vge.read(ENGINE)
    with pytest.raises(ValueError, match="unknown preset"):
        vge.TransferFunction.preset("ct-bones", v)
    with pytest.raises(ValueError, match="unknown colormap"):
        vge.TransferFunction.from_colormap("hot-pink", clim=(0, 1))
    with pytest.raises(ValueError, match="clim"):
        vge.TransferFunction.from_colormap("viridis", clim=(1, 1))
    with pytest.raises(ValueError, match="shape"):
        vge.TransferFunction.from_colormap(lambda t: t, clim=(0, 1))
    with pytest.raises(TypeError, match="callable"):
        vge.TransferFunction.from_colormap(42, clim=(0, 1))  # type: ignore[arg-type]
    bad = tmp_path / "tf.json"
    bad.write_text('{"opacity": [[0, 0], [1')
    with pytest.raises(ValueError, match="tf.json: line 1"):
        vge.TransferFunction.load(bad)
    with pytest.raises(OSError, match="missing.json"):
        vge.TransferFunction.load(tmp_path / "missing.json")
    notes = tmp_path / "notes.json"
    notes.write_text("my notes")
    with pytest.raises(FileExistsError):
        vge.TransferFunction.auto(v).save(notes)
    assert notes.read_text() == "my notes"


@pytest.mark.parametrize(
    "kw,words",
    [
        ({"mode": "xray"}, "mode"),
        ({"zoom": 0}, "zoom"),
        ({"size": 0}, "size"),
        ({"size": (10**6, 10**6)}, "size"),
        ({"window": (0, 100)}, "window"),
        ({"mode": "mip", "window": (100, 0)}, "window"),
        ({"mode": "iso", "iso": 1e6}, "outside"),
        ({"projection": "fisheye"}, "projection"),
        ({"view": "+w"}, "view"),
        ({"up": "sideways"}, "up"),
        ({"accel": "warp"}, "accel"),
        ({"step": 0}, "step"),
        ({"step": float("nan")}, "step"),
        ({"background": "mauve"}, "background"),
        ({"background": (0, 0, 300)}, "0..255"),
        ({"crop": ((10, 0, 0), (5, 10, 10))}, "crop"),
        ({"azimuth": float("inf")}, "azimuth"),
        ({"dtype": "float64"}, "dtype"),
    ],
)
def test_bad_render_options_raise(kw: dict, words: str) -> None:
    r = vge.Renderer(vge.read(ENGINE))
    with pytest.raises(ValueError, match=words):
        r.render(**kw)


def test_unknown_options_and_wrong_types_raise_type_errors() -> None:
    r = vge.Renderer(vge.read(ENGINE))
    with pytest.raises(TypeError):
        r.render(colour="red")
    with pytest.raises(TypeError):
        r.render(zoom="near")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        vge.Renderer("engine.nhdr")  # type: ignore[arg-type]


def test_saving_never_replaces_a_users_file(tmp_path: pathlib.Path) -> None:
    f = vge.Renderer(vge.read(ENGINE)).render(size=16)
    precious = tmp_path / "thesis.png"
    precious.write_text("not an image")
    with pytest.raises(FileExistsError):
        f.save(precious)
    assert precious.read_text() == "not an image"
    with pytest.raises(ValueError, match=".png"):
        f.save(tmp_path / "x.jpg")
    with pytest.raises(IsADirectoryError):
        f.save(tmp_path)
    ok = tmp_path / "ok.png"
    f.save(ok)
    f.save(ok)  # an image vge wrote may be replaced
    assert vge.read_image(ok).shape == (16, 16, 4)


def test_a_memory_budget_refuses_a_volume_too_large() -> None:
    with pytest.raises(MemoryError, match="max_memory"):
        vge.Renderer(vge.read(ENGINE), max_memory=1 << 20)
