"""The implementation of vge's Python API; `vge` (``__init__``) exports its public names."""

from __future__ import annotations

import json
import math
import os
import tempfile
import warnings
from typing import Any, Callable, Iterable, Optional, Sequence, Tuple, Union

import numpy as np

from . import _vge
from ._colormaps import TABLES

__version__: str = _vge.__version__


#: The names `TransferFunction.from_colormap` knows (each also reversed, with ``_r``).
COLORMAPS: Tuple[str, ...] = tuple(TABLES)
#: The presets' names, as `TransferFunction.preset` and ``vge render --preset`` take them.
PRESETS: Tuple[str, ...] = tuple(_vge.TransferFunction.presets())

_TYPES = {np.dtype(t) for t in ("u1", "i1", "u2", "i2", "u4", "i4", "f4", "f8")}
PathLike = Union[str, "os.PathLike[str]"]


def _triple(name: str, v: Any, positive: bool) -> Tuple[float, float, float]:
    try:
        t = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is three numbers (x, y, z), not {v!r}") from None
    if len(t) != 3 or not all(math.isfinite(x) for x in t):
        raise ValueError(f"{name} is three finite numbers (x, y, z), not {v!r}")
    if positive and not all(x > 0 for x in t):
        raise ValueError(f"{name} must be positive along every axis, not {v!r}")
    return (t[0], t[1], t[2])



def _direction(d: Any) -> Tuple[Tuple[float, float, float], ...]:
    try:
        m = np.asarray(d, dtype=float).reshape(3, 3)
    except (TypeError, ValueError):
        raise ValueError(f"direction is 9 numbers or a 3x3 matrix (columns: the x, y, z axes' world directions), not {d!r}") from None
    if not np.isfinite(m).all():
        raise ValueError(f"direction must be finite, not {m.tolist()}")
    norms = np.linalg.norm(m, axis=0)
    if not np.allclose(norms, 1.0, atol=1e-3):
        raise ValueError(
            f"direction's columns are unit vectors (lengths {np.round(norms, 4).tolist()}): the voxel size goes in spacing="
        )
    if abs(np.linalg.det(m)) < 1e-6:
        raise ValueError(f"direction {m.tolist()} is singular: two axes point the same way")
    return tuple((float(r[0]), float(r[1]), float(r[2])) for r in m)


def _castable(a: np.ndarray) -> np.ndarray:
    """An array of a type vge does not store, converted to one it does (a copy), or a
    `TypeError` that says what to cast to."""
    kinds = "uint8, int8, uint16, int16, uint32, int32, float32 or float64"
    if a.dtype == np.bool_:
        return a.astype(np.uint8)
    if a.dtype.kind in "iu" and a.dtype.itemsize == 8:
        small = np.dtype(np.int32 if a.dtype.kind == "i" else np.uint32)
        info = np.iinfo(small)
        if a.size and (a.min() < info.min or a.max() > info.max):
            raise TypeError(
                f"a volume's voxels are {kinds}; this {a.dtype} array has values {a.min()} .. {a.max()}, outside {small}: "
                "cast it with a.astype(np.float32) (or float64 to keep every digit)"
            )
        return a.astype(small)
    if a.dtype == np.float16:
        return a.astype(np.float32)
    hint = "a.astype(np.float32)" if a.dtype.kind in "fc" else "a.astype(np.uint8), .astype(np.int32) or .astype(np.float32)"
    raise TypeError(f"a volume's voxels are {kinds}, not {a.dtype}: cast it, e.g. with {hint}")


def _unmasked(m: "np.ma.MaskedArray[Any, Any]") -> np.ndarray:
    """A masked array's data with its masked voxels set to the smallest unmasked value."""
    mask = np.ma.getmaskarray(m)
    if mask.all():
        raise ValueError("every voxel of the masked array is masked: nothing to render")
    data = np.array(np.ma.getdata(m))  # a copy
    if mask.any():
        data[mask] = np.ma.min(m)
    return data

class Volume:
    """A 3-D scalar volume: voxels and their placement (spacing and origin in world units).

    ``Volume(array, spacing=(1, 1, 1), origin=(0, 0, 0), axes="zyx")`` takes a 3-D numpy array
    of uint8, int8, uint16, int16, uint32, int32, float32 or float64. ``spacing`` and ``origin``
    are always given as (x, y, z). With ``axes="zyx"`` the array is indexed ``[z][y][x]``; with
    ``axes="xyz"``, ``[x][y][z]``. When x is fastest in memory (C order for ``zyx``, Fortran
    order for ``xyz``) the array is used in place: no copy, and changing the array changes the
    volume (a `Renderer` already built keeps the voxels it read). Otherwise one copy is made in
    that order (``copied`` is True). Volumes from `read` hold their own voxels. ``units`` names
    the values' units: ``"HU"`` for CT in Hounsfield units, which the CT presets expect.
    ``direction`` orients an oblique scan: 9 numbers or a 3x3 matrix, row-major, whose columns
    are the world directions of the x, y and z index axes (SimpleITK's ``GetDirection()`` as
    it is; nibabel's ``affine[:3, :3]`` with each column divided by its spacing).

    A 4-D array is a time series: ``axes="tzyx"`` (``array[t][z][y][x]``) or ``axes="xyzt"``
    (nibabel's 4-D ``get_fdata()``), and ``time`` (default 0) picks the time point the volume
    is; ``times`` says how many the array has (1 for a 3-D array).

    Other types are converted, in one copy: bool to uint8, int64 and uint64 (numpy's default
    integers) to int32 or uint32 when every value fits (else a `TypeError` says to cast to
    float32), float16 to float32. A numpy masked array's masked voxels take the smallest
    unmasked value (transparent under the usual TFs), in a copy.
    """

    copied: bool
    times: int

    def __init__(
        self,
        array: Any,
        spacing: Sequence[float] = (1.0, 1.0, 1.0),
        origin: Sequence[float] = (0.0, 0.0, 0.0),
        axes: str = "zyx",
        units: Optional[str] = None,
        direction: Any = None,
        time: Optional[int] = None,
    ) -> None:
        if units is not None and not isinstance(units, str):
            raise TypeError(f"units is a string such as 'HU', not {type(units).__name__}")
        if axes not in ("zyx", "xyz", "tzyx", "xyzt"):
            raise ValueError(
                f"axes is 'zyx' (array[z][y][x]), 'xyz' (array[x][y][z]), or for a time series "
                f"'tzyx' or 'xyzt', not {axes!r}"
            )
        copied = False
        if isinstance(array, np.ma.MaskedArray):
            array, copied = _unmasked(array), True
        a = np.asarray(array)
        times = 1
        if len(axes) == 4:
            if a.ndim != 4:
                raise ValueError(f"axes={axes!r} is a 4-D array; this one has {a.ndim} dimensions (shape {a.shape})")
            times = a.shape[0] if axes == "tzyx" else a.shape[3]
            t = 0 if time is None else time
            if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 0 <= t < times:
                raise ValueError(f"time is a time point 0..{times - 1} of the array's {times}, not {time!r}")
            a = a[t] if axes == "tzyx" else a[..., t]
            axes = axes.replace("t", "")
        elif time not in (None, 0):
            raise ValueError(f"time {time!r}: a 3-D array has one time point (a 4-D one takes axes='tzyx' or 'xyzt')")
        if a.dtype.newbyteorder("=") not in _TYPES:
            a = _castable(a)
            copied = True
        if a.ndim != 3:
            raise ValueError(f"a volume is a 3-D array; this one has {a.ndim} dimensions (shape {a.shape})")
        if a.size == 0:
            raise ValueError(f"the array is empty (shape {a.shape})")
        sp = _triple("spacing", spacing, positive=True)
        org = _triple("origin", origin, positive=False)
        dirs = None if direction is None else _direction(direction)
        if axes == "xyz":
            a = a.T  # a view: [z][y][x], C-ordered when the array was Fortran-ordered
        if not a.dtype.isnative:
            a = a.astype(a.dtype.newbyteorder("="))
            copied = True
        if not a.flags.c_contiguous:
            a = np.ascontiguousarray(a)
            copied = True
        if a.dtype.kind == "f" and not np.isfinite(a).any():
            raise ValueError("the array has no finite value (every voxel is NaN or infinite)")
        self._native = _vge.Volume(a, sp, org, units, dirs)
        self._axes = axes
        self.copied = copied
        self.times = times

    @classmethod
    def _of(cls, native: _vge.Volume) -> "Volume":
        v = cls.__new__(cls)
        v._native = native
        v._axes = "zyx"
        v.copied = False
        v.times = native.times
        return v

    @property
    def dims(self) -> Tuple[int, int, int]:
        """Voxels along x, y, z."""
        x, y, z = self._native.dims
        return (x, y, z)

    @property
    def shape(self) -> Tuple[int, int, int]:
        """The array shape of `to_numpy()`: (z, y, x)."""
        x, y, z = self.dims
        return (z, y, x)

    @property
    def spacing(self) -> Tuple[float, float, float]:
        """Voxel spacing along x, y, z (world units, millimetres for medical data)."""
        x, y, z = self._native.spacing
        return (x, y, z)

    @property
    def origin(self) -> Tuple[float, float, float]:
        """World position of voxel (0, 0, 0)."""
        x, y, z = self._native.origin
        return (x, y, z)

    @property
    def direction(self) -> Tuple[Tuple[float, float, float], ...]:
        """The direction matrix, row-major: column i is the world direction of index axis i
        (x, y, z), as ITK's; the identity unless the file or ``direction=`` says otherwise."""
        return tuple((float(r[0]), float(r[1]), float(r[2])) for r in self._native.direction)

    @property
    def dtype(self) -> np.dtype:
        """The voxel type as a numpy dtype."""
        return np.dtype(
            {"u8": "u1", "i8": "i1", "u16": "u2", "i16": "i2", "u32": "u4", "i32": "i4", "f32": "f4", "f64": "f8"}[
                self._native.dtype
            ]
        )

    @property
    def range(self) -> Tuple[float, float]:
        """Smallest and largest finite value (in the file's units: HU for CT that says so)."""
        (lo, hi), _ = self._native.value_range()
        return (lo, hi)

    @property
    def units(self) -> Optional[str]:
        """The values' units (``"HU"``), when the file or the caller says."""
        u = self._native.info()["units"]
        return None if u is None else str(u)

    @property
    def non_finite(self) -> int:
        """How many voxels are NaN or infinite (rendered as the nearest end of the range)."""
        return self._native.value_range()[1]

    def histogram(self, bins: int = 256, range: Optional[Tuple[float, float]] = None) -> Tuple[np.ndarray, np.ndarray]:
        """Counts of ``bins`` equal bins over the value range (or ``range``), and the bins'
        ``bins + 1`` edges, as ``numpy.histogram`` returns them; NaN and infinite voxels are
        not counted, values outside ``range`` count in its end bins."""
        if not isinstance(bins, (int, np.integer)) or isinstance(bins, bool) or bins < 1:
            raise ValueError(f"bins is a positive whole number, not {bins!r}")
        lo, hi = self.range if range is None else (float(range[0]), float(range[1]))
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"range is (low, high) with low at most high, not {range!r}")
        counts = self._native.histogram(int(bins), lo, hi)
        return counts, np.linspace(lo, hi, int(bins) + 1)

    def to_numpy(self, axes: Optional[str] = None) -> np.ndarray:
        """The voxels as an array in ``axes`` order (default: the order the volume was made
        with). An array's volume gives its array back (a view of the same memory, or of the
        one copy); a file's volume gives a new array."""
        axes = axes or self._axes
        if axes not in ("zyx", "xyz"):
            raise ValueError(f"axes is 'zyx' or 'xyz', not {axes!r}")
        a: np.ndarray = self._native.to_numpy()
        return a.T if axes == "xyz" else a

    def info(self) -> "dict[str, Any]":
        """What ``vge info --json`` prints of the volume: format, dims, spacing, origin,
        direction, dtype, range, units, modality, rescale, voxels, bytes, renderer_bytes, a
        64-bin histogram, notes and warnings."""
        return dict(self._native.info())

    def __repr__(self) -> str:
        x, y, z = self.dims
        lo, hi = self.range
        return f"<vge.Volume {x}x{y}x{z} {self.dtype} spacing={self.spacing} range={lo:g}..{hi:g}>"


def read(
    path: PathLike,
    *,
    series: Optional[str] = None,
    max_voxels: Optional[int] = None,
    time: Optional[int] = None,
    channel: Optional[int] = None,
    level: Optional[int] = None,
    **raw: Any,
) -> Volume:
    """Reads a volume file or folder with vge's readers: NRRD, MetaImage, NIfTI, VTK, TIFF
    stacks, DICOM series (the largest, or ``series=UID``), and headerless raw data described by
    ``dims=(x, y, z), dtype="u16", endian="little"`` (and ``spacing``, ``offset``, ``rescale=
    (slope, intercept)``, ``units``). Of a file with a time axis (a 4-D NIfTI, a NRRD with a
    time axis) ``time`` picks the point (default the first; the volume's ``times`` says how
    many there are), of one with channels ``channel``; of an OME-Zarr pyramid (``.ome.zarr``
    folders, 0.4 and 0.5) ``level`` picks the level (0, the default, is the finest). A file that cannot be opened raises
    `OSError`; one that is malformed, truncated or too large (``max_voxels``), or lacks the
    time point asked for, raises `ValueError`, naming the file and the place."""
    for name, v in (("time", time), ("channel", channel), ("level", level)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
            raise ValueError(f"{name} is a non-negative integer, not {v!r}")
    return Volume._of(_vge.read(os.fspath(path), raw or None, series, max_voxels, time, channel, level))


def _finite_points(name: str, pts: Any, width: int) -> "list[list[float]]":
    out = []
    try:
        rows = list(pts)
    except TypeError:
        raise ValueError(f"{name} is a list of {width}-tuples, not {pts!r}") from None
    for i, p in enumerate(rows):
        try:
            row = [float(x) for x in p]
        except (TypeError, ValueError):
            raise ValueError(f"{name}[{i}] is {width} numbers, not {p!r}") from None
        if len(row) != width:
            raise ValueError(f"{name}[{i}] is {width} numbers, not {len(row)}: {p!r}")
        for j, x in enumerate(row):
            if not math.isfinite(x):
                raise ValueError(f"{name}[{i}][{j}] is {x}: every value must be finite")
        out.append(row)
    return out


class TransferFunction:
    """vge's transfer function: piecewise-linear opacity and colour over the volume's values.

    ``opacity`` is ``[(value, alpha), ...]`` with alpha the opacity of ``unit_distance`` world
    units of material (corrected for the actual step); ``color`` is ``[(value, r, g, b), ...]``
    with components in 0..1 (white when not given); ``gradient_opacity`` is ``[(gradient
    magnitude, factor), ...]``. Values are in the volume's units (HU for CT that says so).
    Malformed points raise `ValueError` naming the point.
    """

    # The name errors and `name` give a TF made from points (a colormap's says which).
    _source = "TransferFunction"

    def __init__(
        self,
        opacity: Iterable[Sequence[float]],
        color: Optional[Iterable[Sequence[float]]] = None,
        unit_distance: float = 1.0,
        gradient_opacity: Optional[Iterable[Sequence[float]]] = None,
    ) -> None:
        op = _finite_points("opacity", opacity, 2)
        if color is None:
            vals = [p[0] for p in op] or [0.0]
            col = [[min(vals), 1.0, 1.0, 1.0], [max(vals), 1.0, 1.0, 1.0]]
        else:
            col = _finite_points("color", color, 4)
        doc: "dict[str, Any]" = {"opacity": op, "color": col, "unit_distance": float(unit_distance)}
        if not math.isfinite(doc["unit_distance"]):
            raise ValueError(f"unit_distance must be finite, not {unit_distance!r}")
        if gradient_opacity is not None:
            doc["gradient_opacity"] = _finite_points("gradient_opacity", gradient_opacity, 2)
        self._native = _vge.TransferFunction.from_json(json.dumps(doc), self._source)

    @classmethod
    def _of(cls, native: _vge.TransferFunction) -> "TransferFunction":
        t = cls.__new__(cls)
        t._native = native
        return t

    @classmethod
    def preset(cls, name: str, volume: Volume) -> "TransferFunction":
        """A preset fitted to ``volume``'s values: one of `PRESETS` (``ct-bone``,
        ``ct-soft-tissue``, ``mri``, ...). A CT preset on data not in HU warns."""
        why = _vge.TransferFunction.preset_mismatch(name, _volume(volume)._native)
        t = cls._of(_vge.TransferFunction.preset(name, _volume(volume)._native))
        if why:
            warnings.warn(why, stacklevel=_caller_level())
        return t

    @classmethod
    def auto(cls, volume: Volume) -> "TransferFunction":
        """The automatic choice for ``volume``: what ``vge render`` uses without ``--preset``."""
        return cls._of(_vge.TransferFunction.auto(_volume(volume)._native))

    @classmethod
    def load(cls, path: PathLike) -> "TransferFunction":
        """A TF file: vge's JSON, ParaView's exported colour map, or a peers' scene file."""
        p = os.fspath(path)
        try:
            with open(p, "rb") as f:
                data = f.read((16 << 20) + 1)
        except OSError as e:
            raise OSError(f"{p}: {e.strerror or e}") from e
        if len(data) > 16 << 20:
            raise ValueError(f"{p}: larger than 16 MiB: not a transfer function")
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise ValueError(f"{p}: byte {e.start}: not UTF-8 text") from None
        return cls._of(_vge.TransferFunction.from_json(text, p))

    @classmethod
    def from_colormap(
        cls,
        cmap: Union[str, Callable[[np.ndarray], Any]],
        clim: Optional[Tuple[float, float]] = None,
        opacity: Union[str, Iterable[Sequence[float]]] = "linear",
        *,
        volume: Optional[Volume] = None,
        unit_distance: float = 1.0,
        samples: int = 256,
    ) -> "TransferFunction":
        """Colour from a colormap over ``clim=(low, high)`` (default: ``volume``'s range), as
        pyvista and napari take them. ``cmap`` is a name from `COLORMAPS` (``viridis``,
        ``magma``, ``inferno``, ``plasma``, ``cividis``, ``gray``, ``bone``, ``coolwarm``; ``_r``
        reverses) or any callable that, like a matplotlib ``Colormap``, maps values in [0, 1] to
        RGB(A) rows. ``opacity`` is ``"linear"`` (0 at low to 1 at high), ``"sigmoid"`` (a soft
        step at the middle), or ``[(value, alpha), ...]`` points."""
        if clim is None:
            if volume is None:
                raise ValueError("from_colormap needs clim=(low, high) or volume=")
            clim = _volume(volume).range
        lo, hi = float(clim[0]), float(clim[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"clim is (low, high) with low below high, not {clim!r}")
        if not isinstance(samples, int) or not 2 <= samples <= 4096:
            raise ValueError(f"samples is 2..4096, not {samples!r}")
        t = np.linspace(0.0, 1.0, samples)
        rgb = _colormap_rgb(cmap, t)
        values = lo + t * (hi - lo)
        color = [(float(v), float(r), float(g), float(b)) for v, (r, g, b) in zip(values, rgb)]
        if isinstance(opacity, str):
            if opacity == "linear":
                op = [(lo, 0.0), (hi, 1.0)]
            elif opacity == "sigmoid":
                s = 1.0 / (1.0 + np.exp(-12.0 * (np.linspace(0, 1, 33) - 0.5)))
                s = (s - s[0]) / (s[-1] - s[0])
                op = [(lo + float(u) * (hi - lo), float(a)) for u, a in zip(np.linspace(0, 1, 33), s)]
            else:
                raise ValueError(f"opacity is 'linear', 'sigmoid' or [(value, alpha), ...], not {opacity!r}")
        else:
            op = [(float(p[0]), float(p[1])) for p in _finite_points("opacity", opacity, 2)]
        made = cls.__new__(cls)
        label = cmap if isinstance(cmap, str) else type(cmap).__name__
        made._source = f"colormap {label} {lo:g}..{hi:g}"
        made.__init__(op, color, unit_distance=unit_distance)  # type: ignore[misc]
        return made

    @property
    def name(self) -> str:
        """Where the TF came from (a preset's name, a file, ``soft (auto)``)."""
        return str(self._native.name)

    def to_json(self) -> str:
        """vge's JSON of the TF (``vge render --tf`` reads it)."""
        return str(self._native.to_json())

    def save(self, path: PathLike) -> None:
        """Writes `to_json()` to ``path`` (refusing to replace a file that is not a TF)."""
        p = os.fspath(path)
        if os.path.exists(p):
            try:
                TransferFunction.load(p)
            except (OSError, ValueError):
                raise FileExistsError(f"{p}: exists and is not a transfer function; vge will not overwrite it") from None
        with open(p, "w", encoding="utf-8") as f:
            f.write(self.to_json())

    def opacity_at(self, value: float) -> float:
        """Opacity per unit distance at ``value``."""
        return float(self._native.opacity_at(float(value)))

    def color_at(self, value: float) -> Tuple[float, float, float]:
        """Colour at ``value``."""
        r, g, b = self._native.color_at(float(value))
        return (r, g, b)

    def __repr__(self) -> str:
        return f"<vge.TransferFunction {self.name}>"


def _colormap_rgb(cmap: Union[str, Callable[[np.ndarray], Any]], t: np.ndarray) -> np.ndarray:
    if isinstance(cmap, str):
        name, rev = (cmap[:-2], True) if cmap.endswith("_r") else (cmap, False)
        if name not in TABLES:
            raise ValueError(f"unknown colormap {cmap!r}: one of {', '.join(COLORMAPS)} (or a callable)")
        table = np.frombuffer(bytes.fromhex(TABLES[name]), dtype=np.uint8).reshape(256, 3) / 255.0
        if rev:
            table = table[::-1]
        x = np.linspace(0.0, 1.0, 256)
        return np.stack([np.interp(t, x, table[:, k]) for k in range(3)], axis=1)
    if not callable(cmap):
        raise TypeError(f"cmap is a colormap name or a callable like a matplotlib Colormap, not {type(cmap).__name__}")
    rgba = np.asarray(cmap(t), dtype=float)
    if rgba.ndim != 2 or rgba.shape[0] != len(t) or rgba.shape[1] not in (3, 4):
        raise ValueError(f"the colormap returned shape {rgba.shape}; a colormap maps N values to (N, 3) or (N, 4) colours")
    if not np.isfinite(rgba).all() or rgba.min() < 0 or rgba.max() > 1:
        raise ValueError("the colormap returned colours outside 0..1")
    return rgba[:, :3]


def _caller_level() -> int:
    """The `stacklevel` of a warning that names the first caller outside this package."""
    import sys

    level, f = 1, sys._getframe(1)
    while f is not None and str(f.f_globals.get("__name__")).split(".")[0] == "vge":
        level += 1
        f = f.f_back  # type: ignore[assignment]
    return level


def _labels(labels: Any, scan: Volume) -> Optional[Volume]:
    """A segmentation as a Volume: a file's, a Volume, or an integer array (of the scan's shape:
    placed as the scan; else at spacing 1 from the origin, as ``Volume(array)``)."""
    if labels is None or isinstance(labels, Volume):
        return labels
    if isinstance(labels, (str, os.PathLike)):
        return read(labels)
    if isinstance(labels, np.ndarray):
        if labels.dtype.kind not in "uib":
            raise TypeError(f"labels is an integer array (a label map), not {labels.dtype}")
        if labels.shape == scan.shape:
            return Volume(labels, spacing=scan.spacing, origin=scan.origin, direction=scan.direction)
        return Volume(labels)
    raise TypeError(f"labels is a vge.Volume, an integer numpy array or a path, not {type(labels).__name__}")


def _overlay(v: Any, scan: Volume) -> Optional[Volume]:
    """An overlay as a Volume: a file's, a Volume, or an array (of the scan's shape: placed as
    the scan)."""
    if v is None or isinstance(v, Volume):
        return v
    if isinstance(v, (str, os.PathLike)):
        return read(v)
    if isinstance(v, np.ndarray):
        if v.shape == scan.shape:
            return Volume(v, spacing=scan.spacing, origin=scan.origin, direction=scan.direction)
        return Volume(v)
    raise TypeError(f"overlay is a vge.Volume, a numpy array or a path, not {type(v).__name__}")


def _overlay_tf(tf: Any, ov: Volume) -> TransferFunction:
    """``overlay_tf=``: a TF, a preset's name, or None for the default hot ramp over the
    overlay's upper half (as ``vge render --overlay``'s)."""
    if isinstance(tf, TransferFunction):
        return tf
    if isinstance(tf, str):
        return TransferFunction.preset(tf, ov)
    if tf is None:
        lo, hi = ov.range
        mid, top = lo + 0.5 * (hi - lo), max(hi, lo + 1e-9)
        return TransferFunction(
            [(lo, 0.0), (mid, 0.0), (top, 0.5)],
            color=[(mid, 0.9, 0.1, 0.0), (lo + 0.75 * (hi - lo), 1.0, 0.5, 0.0), (top, 1.0, 1.0, 0.3)],
        )
    raise TypeError(f"overlay_tf is a vge.TransferFunction, a preset's name or None, not {type(tf).__name__}")


def _label_colors(c: Any) -> Any:
    """``label_colors=``: a table file's path, or ``{value: look}`` with a look ``(r, g, b)``,
    ``(r, g, b, opacity)`` or ``{"color": (r, g, b), "opacity": 1, "visible": True, "name": ""}``,
    colours 0 .. 1; as the native module takes it."""
    if c is None:
        return None
    if isinstance(c, (str, os.PathLike)):
        return os.fspath(c)
    if not isinstance(c, dict):
        raise TypeError(f"label_colors is a path or a dict of label value to colour, not {type(c).__name__}")
    looks = []
    for value, look in c.items():
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or not 0 <= value < 1 << 24:
            raise ValueError(f"label_colors: {value!r} is not a label value 0 .. 2**24 - 1")
        opacity, visible, name = 1.0, True, ""
        if isinstance(look, dict):
            unknown = set(look) - {"color", "opacity", "visible", "name"}
            if unknown:
                raise ValueError(f"label_colors[{value}]: unknown keys {sorted(unknown)} (color, opacity, visible, name)")
            rgb = look.get("color", (1.0, 1.0, 1.0))
            opacity = look.get("opacity", 1.0)
            visible = bool(look.get("visible", True))
            name = str(look.get("name", ""))
        else:
            seq = list(look)
            if len(seq) == 4:
                seq, opacity = seq[:3], seq[3]
            rgb = seq
        try:
            rgb = [float(x) for x in rgb]
        except (TypeError, ValueError):
            raise ValueError(f"label_colors[{value}]: a colour is 3 numbers 0 .. 1, not {look!r}") from None
        if len(rgb) != 3 or not all(0.0 <= x <= 1.0 for x in rgb):
            raise ValueError(f"label_colors[{value}]: a colour is 3 numbers 0 .. 1, not {look!r}")
        looks.append((int(value), (rgb[0], rgb[1], rgb[2]), _unit(f"label_colors[{value}] opacity", opacity), visible, name))
    return looks


def _label_list(what: str, labels: Any) -> Optional["list[Union[int, str]]"]:
    if labels is None:
        return None
    if isinstance(labels, (str, int, np.integer)):
        labels = [labels]
    out: "list[Union[int, str]]" = []
    for x in labels:
        if isinstance(x, str):
            out.append(x)
        elif isinstance(x, (int, np.integer)) and not isinstance(x, bool) and 0 <= x < 1 << 24:
            out.append(int(x))
        else:
            raise ValueError(f"{what}: {x!r} is neither a label value nor a label's name")
    return out


def _unit(what: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or not 0.0 <= float(x) <= 1.0:
        raise ValueError(f"{what} is a number from 0 to 1, not {x!r}")
    return float(x)


def _volume(v: Any) -> Volume:
    if isinstance(v, Volume):
        return v
    if isinstance(v, np.ndarray):
        return Volume(v)
    raise TypeError(f"expected a vge.Volume or a 3-D numpy array, not {type(v).__name__}")


def _png_bytes(frames: "Sequence[np.ndarray]", delay_ms: int = 100) -> bytes:
    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "frame.png")
        _vge.save_image(p, [_as_u8(f) for f in frames], delay_ms)
        with open(p, "rb") as f:
            return f.read()


def _as_u8(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a)
    if a.dtype.kind == "f":
        return np.ascontiguousarray((np.clip(a, 0.0, 1.0) * 255.0).round().astype(np.uint8))
    raise ValueError(f"an image is uint8 or float, not {a.dtype}")


class Frame(np.ndarray):
    """A rendered image: an (H, W, 4) numpy array (uint8 sRGB with alpha 255, or float32 linear
    RGB with alpha 1) that also carries its ``stats`` and shows itself in Jupyter."""

    stats: "dict[str, Any]"
    #: With ``render(depth=True)``: the (H, W) float32 depth image (see `Renderer.render`).
    depth: Optional[np.ndarray]

    def __new__(cls, array: np.ndarray, stats: "dict[str, Any]") -> "Frame":
        obj = np.asarray(array).view(cls)  # __array_finalize__ sets depth to None
        obj.stats = stats
        return obj

    def __array_finalize__(self, obj: Any) -> None:
        self.stats = getattr(obj, "stats", {})
        # A slice or a copy of a frame is not the picture the depth image is of.
        self.depth = None

    def _repr_png_(self) -> Optional[bytes]:
        # A slice or a reduction of a frame is still a Frame: only an image shows as one.
        if self.ndim != 3 or self.shape[2] not in (3, 4) or self.dtype.kind not in "uf":
            return None
        return _png_bytes([np.asarray(self)])

    def save(self, path: PathLike) -> None:
        """Writes the image by the file's extension: ``.png`` (the same bytes as ``vge render
        --out``), ``.pfm`` (float RGB, as ``vge render --out x.pfm``: a uint8 frame's values
        divided by 255), ``.tif``/``.tiff`` (8-bit RGB, or 32-bit float RGB of a float32 frame)
        or ``.npy`` (the array, alpha included, as ``numpy.save``). A file that is not such an
        image is never replaced."""
        p = os.fspath(path)
        if p.lower().endswith(".npy"):
            _save_npy(p, np.asarray(self))
        else:
            _vge.save_image(p, [_as_image(np.asarray(self))], 100)


def _as_image(a: np.ndarray) -> np.ndarray:
    """An image array as `save_image` takes it: uint8 as it is, float as float32."""
    a = np.asarray(a)
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a)
    if a.dtype.kind == "f":
        return np.ascontiguousarray(a, dtype=np.float32)
    raise ValueError(f"an image is uint8 or float, not {a.dtype}")


def _save_npy(p: str, a: np.ndarray) -> None:
    if os.path.isdir(p):
        raise IsADirectoryError(f"{p}: is a folder")
    if os.path.exists(p):
        with open(p, "rb") as f:
            if f.read(6) != b"\x93NUMPY":
                raise FileExistsError(f"{p}: exists and is not a .npy file; vge will not overwrite it")
    tmp = p + ".vge-tmp"
    with open(tmp, "wb") as f:
        np.save(f, a)
    os.replace(tmp, p)


def _size(size: Union[int, Tuple[int, int]]) -> Tuple[int, int]:
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        w = h = int(size)
    else:
        try:
            w, h = (int(x) for x in size)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise ValueError(f"size is N or (width, height), not {size!r}") from None
    if w < 1 or h < 1:
        raise ValueError(f"size must be at least 1x1, not {w}x{h}")
    return w, h


class Turntable(list):  # type: ignore[type-arg]
    """The frames of `Renderer.turntable`: a list of `Frame`s that shows itself in Jupyter as
    an animated PNG and saves as one."""

    delay_ms: int = 100

    def _repr_png_(self) -> bytes:
        return _png_bytes(list(self), self.delay_ms)

    def save(self, path: PathLike, delay_ms: Optional[int] = None) -> None:
        """Writes the frames as an animated PNG, ``delay_ms`` apart (the same bytes as
        ``vge render --turntable N --out``)."""
        d = self.delay_ms if delay_ms is None else delay_ms
        _vge.save_image(os.fspath(path), [_as_u8(np.asarray(f)) for f in self], d)



def _depth(d: Any) -> Optional[float]:
    if d is None or d is False:
        return None
    if d is True:
        return 0.5
    if isinstance(d, (int, float, np.floating, np.integer)) and 0 < float(d) <= 1:
        return float(d)
    raise ValueError(f"depth is True, False or the opacity at which a ray's depth is taken, in (0, 1], not {d!r}")


def _threads(n: Any) -> Optional[int]:
    if n is None:
        return None
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or not 1 <= n <= 4096:
        raise ValueError(f"threads is a whole number 1 .. 4096 (or None: one per core), not {n!r}")
    return int(n)


def _progress(p: Any, frames: int) -> Tuple[Optional[Callable[[int, int], None]], Callable[[], None]]:
    """The native renderer's progress callback for ``progress=``, and what ends it."""
    if p is None or p is False:
        return None, lambda: None
    if p is True:
        what = "rendering" if frames == 1 else f"rendering {frames} frames"
        try:
            from tqdm.auto import tqdm  # type: ignore[import-untyped]
        except ImportError:
            import sys

            def line(done: int, total: int) -> None:
                sys.stderr.write(f"\r{what}: {100 * done // max(1, total)}%")
                sys.stderr.flush()

            def end() -> None:
                sys.stderr.write("\n")

            return line, end
        bar = tqdm(total=1, desc=what, unit=" bundles", leave=False)

        def tell(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        return tell, bar.close
    if callable(p):
        return p, lambda: None
    raise TypeError(f"progress is True, False, None or a callable taking (done, total), not {type(p).__name__}")

class Renderer:
    """A volume's renderer: the sample grid and acceleration maps, kept between frames.

    ``Renderer(volume, tf=None)``: ``volume`` is a `Volume` (or a 3-D array, taken as
    ``Volume(array)``), ``tf`` a `TransferFunction`, a preset's name, or None for the automatic
    choice. Building reads the voxels once; frames reuse the grid, and the maps while the TF and
    settings stay the same. Rendering releases the GIL, and Ctrl-C stops a frame. ``threads``
    is the number of worker threads of every frame (default: one per core; a frame's
    ``threads=`` overrides it); the image is the same whatever the count.

    ``labels`` renders a segmentation with the scan, in the same rays (docs/labels.md): a
    `Volume`, a file's path (any format vge reads; a 3D Slicer ``.seg.nrrd`` brings its
    segments' names and colours) or an integer array (of the scan's shape: placed as the scan).
    It is placed by its own geometry. ``label_colors`` is a table file (ITK-SNAP, Slicer, JSON)
    or ``{value: (r, g, b) | (r, g, b, opacity) | {"color", "opacity", "visible", "name"}}``
    (colours 0 .. 1; without it, a distinct colour each); ``show_labels`` shows only the labels
    listed (values or names), ``hide_labels`` hides those listed; ``label_opacity`` multiplies
    every label's opacity. ``overlay`` is a second intensity volume (PET on CT; a `Volume`, a
    path or an array of the scan's shape) drawn in the same rays through ``overlay_tf`` (a
    `TransferFunction` or a preset's name; default: a hot ramp over its upper half). The same
    options give the same bytes as ``vge render --labels ... --overlay ...``.
    """

    def __init__(
        self,
        volume: Union[Volume, np.ndarray],
        tf: Union[TransferFunction, str, None] = None,
        *,
        layout: str = "bricked",
        max_memory: Optional[int] = None,
        threads: Optional[int] = None,
        labels: Union[Volume, np.ndarray, PathLike, None] = None,
        label_colors: Any = None,
        show_labels: Optional[Iterable[Union[int, str]]] = None,
        hide_labels: Optional[Iterable[Union[int, str]]] = None,
        label_opacity: float = 1.0,
        overlay: Union[Volume, np.ndarray, PathLike, None] = None,
        overlay_tf: Union[TransferFunction, str, None] = None,
    ) -> None:
        self.volume = _volume(volume)
        self.tf = self._tf(tf)
        lab = _labels(labels, self.volume)
        self.labels = lab
        if lab is None and (label_colors is not None or show_labels is not None or hide_labels is not None or label_opacity != 1.0):
            raise ValueError("label_colors, show_labels, hide_labels and label_opacity need labels=")
        ov = _overlay(overlay, self.volume)
        self.overlay = ov
        if ov is None and overlay_tf is not None:
            raise ValueError("overlay_tf needs overlay=")
        ov_tf = _overlay_tf(overlay_tf, ov) if ov is not None else None
        self._native = _vge.Renderer(
            self.volume._native,
            layout,
            max_memory,
            _threads(threads),
            None if lab is None else lab._native,
            _label_colors(label_colors),
            _label_list("show_labels", show_labels),
            _label_list("hide_labels", hide_labels),
            _unit("label_opacity", label_opacity),
            None if ov is None else ov._native,
            None if ov_tf is None else ov_tf._native,
        )
        non_finite = self.volume.non_finite
        if non_finite:
            lo, hi = self.volume.range
            warnings.warn(
                f"{non_finite} voxel{' is' if non_finite == 1 else 's are'} NaN or infinite; they render as the nearest end of the finite range {lo:g} .. {hi:g} (NaN as {lo:g})",
                stacklevel=_caller_level(),
            )
        self.stats: Optional["dict[str, Any]"] = None
        self._last: "list[Frame]" = []

    @property
    def label_counts(self) -> "dict[int, int]":
        """Each label value of ``labels`` and how many of its voxels hold it (0, the
        background, included); empty without labels."""
        return dict(self._native.label_counts())

    def _tf(self, tf: Union[TransferFunction, str, None]) -> TransferFunction:
        if tf is None:
            return TransferFunction.auto(self.volume)
        if isinstance(tf, str):
            return TransferFunction.preset(tf, self.volume)
        if isinstance(tf, TransferFunction):
            return tf
        raise TypeError(f"tf is a vge.TransferFunction, a preset's name or None, not {type(tf).__name__}")

    def _frames(self, n: int, size: Union[int, Tuple[int, int]], tf: Any, dtype: str, background: Any, kw: "dict[str, Any]") -> "list[Frame]":
        if dtype not in ("uint8", "float32"):
            raise ValueError(f"dtype is 'uint8' or 'float32', not {dtype!r}")
        w, h = _size(size)
        t = self.tf if tf is None else self._tf(tf)
        jitter = kw.get("jitter")
        if jitter is not None and (not isinstance(jitter, (int, np.integer)) or isinstance(jitter, bool) or not 0 <= jitter < 1 << 64):
            raise ValueError(f"jitter is None or a seed, a whole number 0 .. 2**64 - 1, not {jitter!r}")
        kw["threads"] = _threads(kw.get("threads"))
        kw["depth"] = _depth(kw.get("depth"))
        tell, done = _progress(kw.pop("progress", None), n)
        try:
            images, stats, depths = self._native.render(
                t._native, width=w, height=h, frames=n, background=background, float=dtype == "float32", progress=tell, **kw
            )
        finally:
            done()
        # Each frame its own statistics; the renderer's are the last frame's.
        frames = [Frame(a, dict(st)) for a, st in zip(images, stats)]
        for f, d in zip(frames, depths):
            f.depth = d
        self.stats = dict(stats[-1])
        self._last = frames
        return frames

    def render(
        self,
        size: Union[int, Tuple[int, int]] = 512,
        azimuth: Optional[float] = None,
        elevation: Optional[float] = None,
        zoom: float = 1.5,
        projection: str = "perspective",
        mode: str = "composite",
        *,
        tf: Union[TransferFunction, str, None] = None,
        dtype: str = "uint8",
        background: Any = "black",
        **options: Any,
    ) -> Frame:
        """Renders one frame: an (H, W, 4) `Frame`, uint8 (or ``dtype="float32"``, linear).

        The options are ``vge render``'s, with the same defaults and meaning: ``size`` (N or
        (width, height)), ``azimuth`` and ``elevation`` in degrees (15 above the horizon by
        default; a one-slice volume is shown face-on when neither is given), ``zoom``,
        ``pan=(x, y)``, ``view`` ("+x", "anterior", ...), ``up`` ("+z", ...), ``roll``,
        ``projection`` ("perspective" or "parallel"), ``fov``, ``mode`` ("composite", "mip",
        "minip", "average", "iso" with ``iso=value``), ``window=(low, high)`` for projections
        (automatic by default) and ``colormap`` ("gray" or "tf"), ``step`` (in voxels),
        ``accel`` ("none", "leap", "leap+ert", "adaptive"), ``integrator`` ("refined", the
        default whatever ``accel`` is, unlike the command line, where naming ``--accel`` also
        picks "rectangle"; "rectangle", "preintegrated"), ``ert``, ``refine_tolerance``, ``reference``,
        ``jitter``, ``shading`` (True/False), ``light=(x, y, z)``, ``shadows``, ``ao``,
        ``ao_radius`` (voxels), ``ambient``, ``diffuse``,
        ``specular``, ``shininess``, ``background`` ("black",
        "white" or (R, G, B) in 0..255), ``crop=((x0, y0, z0), (x1, y1, z1))`` in voxels, and
        ``simd`` ("auto", "avx512", "avx2", "scalar"). ``tf`` overrides the renderer's TF for
        this frame. ``depth=True`` also gives the frame's depth image as ``frame.depth``: an
        (H, W) float32 array of each pixel's distance along its ray, in world units from the
        camera's eye (from the plane through it, for a parallel projection), at which the
        opacity composited front to back first reaches one half (``depth=0.05``, say, takes
        the first faint material instead), to within one step; NaN where no ray reaches it.
        ``threads`` sets the worker threads of this frame. ``progress=True`` shows a
        progress bar (tqdm's, in a notebook too, where tqdm is installed; else a line on
        stderr); a callable is called with (done, total) bundles of 8x8 rays as they finish.
        The frame's statistics are in ``.stats`` (as ``vge render --json``)."""
        kw = dict(options, azimuth=azimuth, elevation=elevation, zoom=zoom, projection=projection, mode=mode)
        return self._frames(1, size, tf, dtype, background, kw)[0]

    def turntable(
        self,
        n: int,
        size: Union[int, Tuple[int, int]] = 512,
        *,
        tf: Union[TransferFunction, str, None] = None,
        dtype: str = "uint8",
        background: Any = "black",
        **options: Any,
    ) -> Turntable:
        """``n`` frames around the vertical axis, from ``azimuth`` (default 0), as ``vge render
        --turntable n``; the other options as `render`'s. The `Turntable` (a list of frames)
        shows itself in Jupyter as an animated PNG; its ``save`` and `Renderer.save` write one."""
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise ValueError(f"a turntable has at least 1 frame, not {n!r}")
        return Turntable(self._frames(int(n), size, tf, dtype, background, options))

    def save(self, path: PathLike, delay_ms: int = 100) -> None:
        """Writes the last `render` as a PNG, or the last `turntable` as an animated PNG
        (``delay_ms`` apart): the same bytes as ``vge render --out`` with the same options. A
        file that is not an image is never replaced."""
        if not self._last:
            self.render()
        _vge.save_image(os.fspath(path), [_as_u8(np.asarray(f)) for f in self._last], delay_ms)

    def _repr_png_(self) -> bytes:
        if not self._last:
            self.render()
        return _png_bytes(self._last[-1:])

    def __repr__(self) -> str:
        x, y, z = self.volume.dims
        return f"<vge.Renderer {x}x{y}x{z} tf={self.tf.name}>"


def render(
    volume: Union[Volume, np.ndarray],
    tf: Union[TransferFunction, str, None] = None,
    **options: Any,
) -> Frame:
    """One frame in one call: ``Renderer(volume, tf).render(**options)``."""
    return Renderer(volume, tf).render(**options)


def read_image(path: PathLike) -> np.ndarray:
    """A PNG (uint8) or PFM (float32) image as an (H, W, 4) array (what ``vge render`` wrote)."""
    a: np.ndarray = _vge.read_image(os.fspath(path))
    return a


def show(volume_or_renderer: Union[Volume, Renderer, np.ndarray], **options: Any) -> Any:
    """A live view in Jupyter: drag to orbit, wheel to zoom, shift-drag to pan, double-click to
    reset, beside controls for the TF, opacity, blend mode, window, shading and size. Needs
    anywidget (``pip install anywidget``). ``options`` are `Renderer.render`'s; returns the
    widget (``vge._widget.Viewer``), whose camera and settings are traits (``w.azimuth = 40``)
    and whose ``w.renderer.render(**w.render_options)`` is the frame it shows. See docs/python.md."""
    from ._widget import show as _show

    return _show(volume_or_renderer, **options)
