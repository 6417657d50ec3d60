"""What a new user met first (issue 28's rough edges): array types, masked arrays, direction,
threads, progress, jitter, colormaps, the names `import vge` exports, saving frames."""

from __future__ import annotations

import pathlib
import warnings
from typing import Any, List, Tuple

import numpy as np
import pytest

import vge

from conftest import ENGINE


def _blob(dtype: Any = np.uint8) -> np.ndarray:
    z, y, x = np.ogrid[0:24, 0:28, 0:32]
    return ((((x - 16) ** 2 + (y - 14) ** 2 + (z - 12) ** 2) < 81) * 200).astype(dtype)


def test_import_vge_exports_only_its_api() -> None:
    public = [n for n in dir(vge) if not n.startswith("_")]
    assert sorted(public) == sorted(vge.__all__)
    assert vge.Frame.__module__ == "vge" and repr(vge.Frame) == "<class 'vge.Frame'>"


def test_bool_and_int64_arrays_are_converted_and_say_so() -> None:
    ref = vge.render(vge.Volume(_blob()), "opaque", size=48)
    b = vge.Volume(_blob(np.uint8) > 0)
    assert b.copied and b.dtype == np.uint8 and b.range == (0.0, 1.0)
    i64 = vge.Volume(_blob(np.int64))  # numpy's default integer
    assert i64.copied and i64.dtype == np.int32
    assert np.array_equal(vge.render(i64, "opaque", size=48), vge.render(vge.Volume(_blob(np.int32)), "opaque", size=48))
    assert vge.Volume(_blob(np.uint64)).dtype == np.uint32
    assert vge.Volume(_blob(np.float16)).dtype == np.float32
    assert ref.shape == (48, 48, 4)
    big = _blob(np.int64) * (1 << 40)
    with pytest.raises(TypeError, match=r"outside int32: cast it with a.astype\(np.float32\)"):
        vge.Volume(big)
    with pytest.raises(TypeError, match=r"not complex128: cast it, e.g. with a.astype\(np.float32\)"):
        vge.Volume(_blob(np.complex128))
    with pytest.raises(TypeError, match="not object"):
        vge.Volume(_blob().astype(object))


def test_a_masked_arrays_mask_is_kept_as_the_lowest_value() -> None:
    a = _blob(np.int16) + 50
    mask = np.zeros(a.shape, bool)
    mask[:, :, :16] = True  # hide the left half of the ball
    m = np.ma.masked_array(a, mask=mask)
    v = vge.Volume(m)
    assert v.copied and v.range == (50.0, 250.0)
    half = v.to_numpy()
    assert (half[:, :, :16] == 50).all() and half.max() == 250
    tf = vge.TransferFunction([(100, 0), (200, 1)])
    full = vge.render(vge.Volume(a), tf, size=48, azimuth=0, elevation=0)
    cut = vge.render(v, tf, size=48, azimuth=0, elevation=0)
    assert np.count_nonzero(cut[:, :, :3].sum(axis=2)) > 0
    assert np.count_nonzero(cut[:, :, :3].sum(axis=2)) < 0.7 * np.count_nonzero(full[:, :, :3].sum(axis=2))
    with pytest.raises(ValueError, match="every voxel of the masked array is masked"):
        vge.Volume(np.ma.masked_all((4, 4, 4), dtype=np.uint8))


def test_direction_orients_an_oblique_volume_as_simpleitk_gives_it() -> None:
    a = _blob()
    a[:, :, 28:] = 250  # a slab at high x: where it shows says which way x points
    plain = vge.Volume(a)
    assert plain.direction == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    # x and y swapped (a 90-degree turn about z), as SimpleITK's GetDirection() flat tuple.
    turned = vge.Volume(a, direction=(0, -1, 0, 1, 0, 0, 0, 0, 1))
    assert turned.direction == ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert turned.info()["direction"] == [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    # Voxel (i, j, k) sits at world (-j, i, k): the array turned a quarter about z, placed
    # plainly, is the same volume in the world, and gives the same picture.
    quarter = vge.Volume(np.ascontiguousarray(np.rot90(a, -1, axes=(1, 2))))
    for az in (0, 30):
        f0 = vge.render(plain, "opaque", size=64, azimuth=az, elevation=40)
        f1 = vge.render(turned, "opaque", size=64, azimuth=az, elevation=40)
        assert not np.array_equal(f0, f1)
        assert np.abs(f1.astype(int) - vge.render(quarter, "opaque", size=64, azimuth=az, elevation=40)).max() <= 1
    bad_ones = (((1, 0, 0), "9 numbers or a 3x3"), ((2, 0, 0, 0, 1, 0, 0, 0, 1), "unit vectors"), ((1, 1, 0, 0, 0, 0, 0, 0, 1), "singular"))
    for bad, words in bad_ones:
        with pytest.raises(ValueError, match=words):
            vge.Volume(a, direction=bad)


def test_threads_give_the_same_bytes_and_bad_counts_are_refused() -> None:
    vol = vge.read(ENGINE)
    one = vge.Renderer(vol, threads=1).render(size=64)
    two = vge.Renderer(vol).render(size=64, threads=2)
    assert np.array_equal(one, two)
    for bad in (0, -1, True, 2.5):
        with pytest.raises(ValueError, match="threads is a whole number"):
            vge.Renderer(vol).render(size=16, threads=bad)


def test_progress_calls_back_to_the_end_and_can_stop_the_frame() -> None:
    r = vge.Renderer(vge.read(ENGINE))
    seen: List[Tuple[int, int]] = []
    r.render(size=200, progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1][0] == seen[-1][1] == 25 * 25
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)

    def stop(done: int, total: int) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        r.render(size=512, progress=stop, reference=True)
    r.turntable(2, size=32, progress=True)  # a bar (tqdm or a line), no error
    with pytest.raises(TypeError, match="progress is True"):
        r.render(size=16, progress="yes")


def test_jitter_must_be_a_seed() -> None:
    r = vge.Renderer(vge.read(ENGINE))
    for bad in (-1, 1 << 64, 2.5, True):
        with pytest.raises(ValueError, match="jitter is None or a seed"):
            r.render(size=16, jitter=bad)
    assert np.array_equal(r.render(size=32, jitter=7), r.render(size=32, jitter=7))


def test_jet_and_turbo_are_colormaps_as_matplotlibs_are() -> None:
    assert "jet" in vge.COLORMAPS and "turbo" in vge.COLORMAPS
    for name in ("jet", "turbo", "jet_r"):
        tf = vge.TransferFunction.from_colormap(name, clim=(0, 255))
        assert name in tf.name
    jet = vge.TransferFunction.from_colormap("jet", clim=(0, 1))
    assert jet.color_at(0.0)[2] > 0.45 and jet.color_at(0.0)[0] == 0.0  # dark blue
    assert jet.color_at(1.0)[0] > 0.45 and jet.color_at(1.0)[2] == 0.0  # dark red
    turbo = vge.TransferFunction.from_colormap("turbo", clim=(0, 1))
    r, g, b = turbo.color_at(0.5)
    assert g > 0.8 and r < g and b < g  # turbo's middle is green


def test_frames_save_as_npy_pfm_and_tiff(tmp_path: pathlib.Path) -> None:
    f = vge.Renderer(vge.read(ENGINE)).render(size=40)
    f.save(tmp_path / "f.npy")
    assert np.array_equal(np.load(tmp_path / "f.npy"), f)
    f.save(tmp_path / "f.pfm")
    back = vge.read_image(tmp_path / "f.pfm")
    assert np.allclose(back[:, :, :3], f[:, :, :3] / 255.0, atol=1e-6)
    f.save(tmp_path / "f.tif")
    tif = (tmp_path / "f.tif").read_bytes()
    assert tif[:4] in (b"II*\x00", b"MM\x00*") and len(tif) >= 40 * 40 * 3
    ff = vge.Renderer(vge.read(ENGINE)).render(size=40, dtype="float32")
    ff.save(tmp_path / "ff.tiff")
    assert (tmp_path / "ff.tiff").stat().st_size > 40 * 40 * 12
    note = tmp_path / "notes.npy"
    note.write_text("mine")
    with pytest.raises(FileExistsError, match="not a .npy file"):
        f.save(note)
    assert note.read_text() == "mine"
    with pytest.raises(ValueError, match="name the file so"):
        f.save(tmp_path / "f.jpg")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f.save(tmp_path / "again.png")


def test_a_depth_image_gives_each_pixels_first_hit() -> None:
    z, y, x = np.ogrid[0:64, 0:64, 0:64]
    def ball(cy: float) -> vge.Volume:
        a = (((x - 31.5) ** 2 + (y - cy) ** 2 + (z - 31.5) ** 2) <= 144) * 200
        return vge.Volume(a.astype(np.uint8))
    tf = vge.TransferFunction([(100, 0), (101, 1)])
    far = vge.Renderer(ball(31.5), tf).render(size=33, azimuth=0, elevation=0, depth=True)
    near = vge.Renderer(ball(21.5), tf).render(size=33, azimuth=0, elevation=0, depth=True)
    assert far.depth is not None and near.depth is not None
    assert far.depth.shape == (33, 33) and far.depth.dtype == np.float32
    # The camera looks along +y: the ball 10 voxels lower in y is 10 world units nearer.
    assert abs(far.depth[16, 16] - near.depth[16, 16] - 10) <= 1
    # Where the picture is black no ray hit: NaN, and only there.
    hit = far[:, :, :3].sum(axis=2) > 0
    assert np.array_equal(np.isfinite(far.depth), hit)
    # The picture is the same with or without its depth; a slice has none.
    plain = vge.Renderer(ball(31.5), tf).render(size=33, azimuth=0, elevation=0)
    assert plain.depth is None and np.array_equal(plain, far)
    part = far[4:8]
    assert isinstance(part, vge.Frame) and part.depth is None
    for bad in (0, 1.5, -0.1, "near"):
        with pytest.raises(ValueError, match="depth is True, False or the opacity"):
            vge.render(ball(31.5), tf, size=8, depth=bad)


def test_progress_true_drives_a_tqdm_bar_where_tqdm_is_installed(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys
    import types

    bars: List[Any] = []

    class Bar:  # tqdm's API as vge uses it: total, n, update(), close()
        def __init__(self, total: int, desc: str, unit: str, leave: bool) -> None:
            self.total, self.n, self.desc, self.closed = total, 0, desc, False
            bars.append(self)

        def update(self, k: int) -> None:
            assert k >= 0
            self.n += k

        def close(self) -> None:
            self.closed = True

    auto = types.ModuleType("tqdm.auto")
    auto.tqdm = Bar  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "tqdm", types.ModuleType("tqdm"))
    monkeypatch.setitem(sys.modules, "tqdm.auto", auto)
    vge.Renderer(vge.read(ENGINE)).turntable(3, size=64, progress=True)
    (bar,) = bars
    assert bar.desc == "rendering 3 frames" and bar.closed
    assert bar.total == bar.n == 3 * 8 * 8
