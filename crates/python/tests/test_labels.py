"""Labels in Python: ``Renderer(ct, labels=..., label_colors=...)`` gives the command line's
bytes, takes integer arrays, and refuses what it cannot draw."""

from __future__ import annotations

import gzip
import pathlib

import numpy as np
import pytest

import vge
from conftest import run_cli

ITK = (
    "# ITK-SNAP Label Description File\n"
    '    0     0    0    0        0  0  0    "Clear Label"\n'
    '    1   242  230  191        1  1  1    "bone"\n'
    '    2   217   38   38        1  1  1    "vessels"\n'
)


def write_seg(path: pathlib.Path, labels: np.ndarray, spacing: tuple, origin: tuple, direction: tuple) -> None:
    """A .seg.nrrd (gzip) of a [z][y][x] uint8 label array."""
    nz, ny, nx = labels.shape
    cols = [[direction[r][a] * spacing[a] for r in range(3)] for a in range(3)]
    dirs = " ".join("(" + ",".join(repr(v) for v in c) + ")" for c in cols)
    header = [
        "NRRD0004", "type: unsigned char", "dimension: 3", "space: left-posterior-superior",
        f"sizes: {nx} {ny} {nz}", f"space directions: {dirs}", "encoding: gzip",
        "space origin: (" + ",".join(repr(float(o)) for o in origin) + ")",
        "Segment0_Color:=0.95 0.9 0.75", "Segment0_LabelValue:=1", "Segment0_Name:=bone",
        "Segment1_Color:=0.85 0.15 0.15", "Segment1_LabelValue:=2", "Segment1_Name:=vessels",
    ]
    path.write_bytes(("\n".join(header) + "\n\n").encode() + gzip.compress(np.ascontiguousarray(labels).tobytes()))


@pytest.fixture(scope="module")
def chest(datasets: pathlib.Path, tmp_path_factory: pytest.TempPathFactory) -> tuple:
    """The shared chest CT and a threshold segmentation of it at half resolution."""
    ct_path = datasets / "lidc-chest-ct" / "LIDC2.mha"
    ct = vge.read(ct_path)
    a = ct.to_numpy()
    labels = np.zeros(a.shape, np.uint8)
    labels[(a >= 120) & (a < 200)] = 2
    labels[a >= 200] = 1
    d = tmp_path_factory.mktemp("chest")
    seg = d / "chest.seg.nrrd"
    sp = tuple(s * 2 for s in ct.spacing)
    write_seg(seg, labels[::2, ::2, ::2], sp, ct.origin, ct.direction)
    colors = d / "chest.txt"
    colors.write_text(ITK)
    return ct_path, seg, colors


@pytest.mark.parametrize("flags,kw", [
    ([], {}),
    (["--label-colors", "COLORS", "--hide-labels", "bone"], {"label_colors": "COLORS", "hide_labels": ["bone"]}),
    (["--show-labels", "2", "--label-opacity", "0.3", "--integrator", "rectangle"],
     {"show_labels": [2], "label_opacity": 0.3, "render": {"integrator": "rectangle"}}),
])
def test_labels_in_python_are_the_cli_png_byte_for_byte(cli: pathlib.Path, tmp_path: pathlib.Path, chest: tuple,
                                                        flags: list, kw: dict) -> None:
    ct, seg, colors = chest
    want = tmp_path / "cli.png"
    flags = [str(colors) if f == "COLORS" else f for f in flags]
    run_cli(cli, "render", str(ct), "--labels", str(seg), "--size", "96", "--preset", "transparent",
            "--out", str(want), *flags)
    kw = {k: (str(colors) if v == "COLORS" else v) for k, v in kw.items()}
    render = kw.pop("render", {})
    r = vge.Renderer(vge.read(ct), "transparent", labels=seg, **kw)
    r.render(96, **render)
    got = tmp_path / "py.png"
    r.save(got)
    assert got.read_bytes() == want.read_bytes()


def test_an_integer_array_of_the_scans_shape_is_placed_as_the_scan() -> None:
    n = 40
    z, y, x = np.mgrid[0:n, 0:n, 0:n]
    scan = vge.Volume(np.full((n, n, n), 40, np.uint8), spacing=(0.5, 0.5, 0.5))
    labels = np.zeros((n, n, n), np.int32)
    labels[(x - 20) ** 2 + (y - 12) ** 2 + (z - 20) ** 2 <= 36] = 7
    labels[(x - 20) ** 2 + (y - 28) ** 2 + (z - 20) ** 2 <= 36] = 9
    tf = vge.TransferFunction([(0, 0), (30, 0.02), (255, 0.02)], color=[(0, 0.8, 0.8, 0.8)])
    colors = {7: (1.0, 0.0, 0.0), 9: {"color": (0.0, 1.0, 0.0), "name": "back"}}
    r = vge.Renderer(scan, tf, labels=labels, label_colors=colors)
    assert r.label_counts[7] == r.label_counts[9] > 100
    front = r.render(64, azimuth=0, elevation=0, dtype="float32")[32, 32]
    back = r.render(64, azimuth=180, elevation=0, dtype="float32")[32, 32]
    assert front[0] > front[1] + 0.4 and back[1] > back[0] + 0.4, (front, back)
    hidden = vge.Renderer(scan, tf, labels=labels, label_colors=colors, hide_labels=[7])
    p = hidden.render(64, azimuth=0, elevation=0, dtype="float32")[32, 32]
    assert p[1] > p[0] + 0.4, p
    only = vge.Renderer(scan, tf, labels=labels, label_colors=colors, show_labels=["back"])
    assert np.array_equal(only.render(64, azimuth=0, elevation=0), hidden.render(64, azimuth=0, elevation=0))


def test_what_cannot_be_drawn_is_refused_by_name() -> None:
    scan = vge.Volume(np.zeros((8, 8, 8), np.uint8))
    floats = np.zeros((8, 8, 8), np.float32)
    with pytest.raises(TypeError, match="integer array"):
        vge.Renderer(scan, labels=floats)
    halves = np.zeros((8, 8, 8), np.int16)
    halves[1, 2, 3] = -4
    with pytest.raises(ValueError, match=r"voxel \(3, 2, 1\) has the value -4"):
        vge.Renderer(scan, labels=halves)
    ok = np.ones((8, 8, 8), np.uint8)
    with pytest.raises(ValueError, match="label_colors"):
        vge.Renderer(scan, labels=ok, label_colors={1: (2.0, 0.0, 0.0)})
    with pytest.raises(ValueError, match="hide_labels.*liver"):
        vge.Renderer(scan, labels=ok, hide_labels=["liver"])
    with pytest.raises(ValueError, match="need labels="):
        vge.Renderer(scan, label_opacity=0.5)
    with pytest.raises(ValueError, match="label_opacity"):
        vge.Renderer(scan, labels=ok, label_opacity=2)
    far = vge.Volume(ok, origin=(500, 0, 0))
    with pytest.raises(ValueError, match="does not overlap"):
        vge.Renderer(scan, labels=far)
    r = vge.Renderer(scan, labels=ok)
    with pytest.raises(ValueError, match="not with a projection"):
        r.render(16, mode="mip")
    with pytest.raises(ValueError, match="reference=True"):
        r.render(16, reference=True)


def test_an_overlay_is_the_cli_png_byte_for_byte(cli: pathlib.Path, tmp_path: pathlib.Path, chest: tuple) -> None:
    """A synthetic hot spot (a Gaussian at the aorta's arch, on a 3x coarser grid) on the
    chest CT, with its labels: the CLI's PNG, whatever front end."""
    ct_path, seg, _ = chest
    ct = vge.read(ct_path)
    n = 40
    z, y, x = np.mgrid[0:n, 0:n, 0:n].astype(np.float32)
    blob = 10.0 * np.exp(-((x - 20) ** 2 + (y - 20) ** 2 + (z - 20) ** 2) / 30.0)
    sp = tuple(3 * s for s in ct.spacing)
    hot = vge.Volume(blob.astype(np.float32), spacing=sp, origin=ct.origin, direction=ct.direction)
    path = tmp_path / "hot.nrrd"
    # The same overlay as a file for the command line.
    cols = [[ct.direction[r][a] * sp[a] for r in range(3)] for a in range(3)]
    header = (
        "NRRD0004\ntype: float\ndimension: 3\nspace: left-posterior-superior\n"
        f"sizes: {n} {n} {n}\nspace directions: "
        + " ".join("(" + ",".join(repr(v) for v in c) + ")" for c in cols)
        + "\nspace origin: (" + ",".join(repr(float(o)) for o in ct.origin) + ")\nencoding: raw\nendian: little\n\n"
    )
    path.write_bytes(header.encode() + blob.astype("<f4").tobytes())
    want = tmp_path / "cli.png"
    run_cli(cli, "render", str(ct_path), "--labels", str(seg), "--overlay", str(path), "--size", "96",
            "--preset", "transparent", "--out", str(want))
    r = vge.Renderer(ct, "transparent", labels=seg, overlay=hot)
    a = r.render(96)
    got = tmp_path / "py.png"
    r.save(got)
    assert got.read_bytes() == want.read_bytes()
    plain = vge.Renderer(ct, "transparent", labels=seg).render(96)
    assert not np.array_equal(a, plain), "the overlay shows"
    with pytest.raises(ValueError, match="overlay_tf needs overlay"):
        vge.Renderer(ct, overlay_tf="hot")
