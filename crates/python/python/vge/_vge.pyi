"""Type stub of vge's native module (crates/python/src). Use the documented API in `vge`."""

from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

__version__: str

class Volume:
    def __init__(
        self,
        array: np.ndarray,
        spacing: Sequence[float],
        origin: Sequence[float],
        units: Optional[str] = None,
        direction: Optional[Sequence[Sequence[float]]] = None,
    ) -> None: ...
    @property
    def times(self) -> int: ...
    @property
    def dims(self) -> Tuple[int, int, int]: ...
    @property
    def spacing(self) -> Tuple[float, float, float]: ...
    @property
    def origin(self) -> Tuple[float, float, float]: ...
    @property
    def direction(self) -> Tuple[Tuple[float, float, float], ...]: ...
    @property
    def dtype(self) -> str: ...
    def value_range(self) -> Tuple[Tuple[float, float], int]: ...
    def histogram(self, bins: int, lo: float, hi: float) -> np.ndarray: ...
    def to_numpy(self) -> np.ndarray: ...
    def info(self) -> "dict[str, Any]": ...

class TransferFunction:
    @staticmethod
    def from_json(text: str, source: str) -> "TransferFunction": ...
    @staticmethod
    def preset(name: str, volume: Volume) -> "TransferFunction": ...
    @staticmethod
    def auto(volume: Volume) -> "TransferFunction": ...
    @staticmethod
    def preset_mismatch(name: str, volume: Volume) -> Optional[str]: ...
    @staticmethod
    def presets() -> "list[str]": ...
    def to_json(self) -> str: ...
    @property
    def name(self) -> str: ...
    def opacity_at(self, v: float) -> float: ...
    def color_at(self, v: float) -> Tuple[float, float, float]: ...

class Renderer:
    def __init__(
        self,
        volume: Volume,
        layout: str = "bricked",
        max_memory: Optional[int] = None,
        threads: Optional[int] = None,
        labels: Optional[Volume] = None,
        label_colors: Any = None,
        show_labels: Optional["list[Union[int, str]]"] = None,
        hide_labels: Optional["list[Union[int, str]]"] = None,
        label_opacity: float = 1.0,
        overlay: Optional[Volume] = None,
        overlay_tf: Optional[TransferFunction] = None,
    ) -> None: ...
    def label_counts(self) -> "list[Tuple[int, int]]": ...
    @property
    def dims(self) -> Tuple[int, int, int]: ...
    def render(
        self,
        tf: TransferFunction,
        *,
        width: int = 512,
        height: int = 512,
        frames: int = 1,
        background: Any = None,
        float: bool = False,
        threads: Optional[int] = None,
        progress: Any = None,
        depth: Optional[float] = None,
        **options: Any,
    ) -> Tuple["list[np.ndarray]", "list[dict[str, Any]]", "list[np.ndarray]"]: ...

def read(
    path: str,
    raw: Optional["dict[str, Any]"],
    series: Optional[str],
    max_voxels: Optional[int],
    time: Optional[int] = None,
    channel: Optional[int] = None,
    level: Optional[int] = None,
) -> Volume: ...
def save_image(path: str, images: Sequence[np.ndarray], delay_ms: int = 100) -> None: ...
def encode_png(image: np.ndarray) -> bytes: ...
def read_image(path: str) -> np.ndarray: ...
def check_background(b: Any) -> Tuple[float, float, float]: ...
