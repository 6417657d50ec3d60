"""vge: a real-time CPU volume renderer with a bounded image error, for numpy arrays.

    import numpy as np, vge
    vol = vge.read("head.nrrd")                 # or vge.Volume(array, spacing=(1, 1, 2))
    img = vge.render(vol, tf="ct-bone", azimuth=30)   # an (H, W, 4) uint8 array
    img.save("head.png")

Volumes are indexed ``[z][y][x]`` (``axes="zyx"``, as SimpleITK, pydicom and tifffile hand
arrays out) or ``[x][y][z]`` (``axes="xyz"``, nibabel). The voxels are read in place when x is
fastest in memory (a C-ordered ``zyx`` array, a Fortran-ordered ``xyz`` one); otherwise they are
copied once, and ``Volume.copied`` says so. See docs/python.md.
"""

from ._api import (
    COLORMAPS,
    PRESETS,
    Frame,
    Renderer,
    TransferFunction,
    Turntable,
    Volume,
    __version__,
    read,
    read_image,
    render,
    show,
)

__all__ = [
    "Volume",
    "TransferFunction",
    "Renderer",
    "Frame",
    "Turntable",
    "read",
    "render",
    "read_image",
    "show",
    "COLORMAPS",
    "PRESETS",
]

# The classes say they are vge's (their reprs, help() and pickles name vge.Frame, ...).
for _c in (Volume, TransferFunction, Renderer, Frame, Turntable):
    _c.__module__ = __name__
del _c
