"""The image the detectors see: any input brought to the working scale, and back.

Where it sits: before the first stage (image -> features). The detectors were trained on 800 x 600
figures, so every image is resized to a longer side of :data:`WORKING_SIDE` px; every coordinate
the stages find is mapped back to the input's pixels with one mapping, pixel centres onto pixel
centres (:func:`working_to_input`), by the recognizer and the evaluation alike.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from linknet.errors import LinknetError
from linknet.fileio import load_rgb

#: Longer side of the image the detectors see (they were trained on 800 x 600 figures).
WORKING_SIDE = 800
#: Inputs smaller than this are icons, not drawings of a linkage.
MIN_INPUT_SIDE = 32
#: The shorter side at working scale must hold one 64 px detector window.
MIN_WORKING_SIDE = 64


def working_to_input(xy, sx: float, sy: float) -> np.ndarray:
    """Working-scale points ``(K, 2)`` in input pixels, ``sx``, ``sy`` working pixels per input
    pixel: pixel centres map onto pixel centres. At scale 1 the points come back unchanged.

    >>> working_to_input([[0.0, 1.0]], 0.5, 0.5).tolist()
    [[0.5, 2.5]]
    """
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    if sx == 1.0 and sy == 1.0:  # an input at working size: exactly the stages' coordinates
        return xy.copy()
    return (xy + 0.5) / [sx, sy] - 0.5


def input_to_working(xy, sx: float, sy: float) -> np.ndarray:
    """Input-pixel points ``(K, 2)`` at working scale (the inverse of :func:`working_to_input`)."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    if sx == 1.0 and sy == 1.0:
        return xy.copy()
    return (xy + 0.5) * [sx, sy] - 0.5


@dataclass(frozen=True, eq=False)
class PreparedImage:
    """A user's image, as given and at working scale.

    - ``rgb`` ``(H, W, 3)`` uint8: the input, transparency flattened onto white (for drawing).
    - ``grey`` ``(h, w)`` float32 in [0, 1], 0 = ink: what the detectors see, longer side
      :data:`WORKING_SIDE`.
    - ``sx``, ``sy``: working pixels per input pixel along x and y (equal up to rounding).
    """

    path: Path
    rgb: np.ndarray
    grey: np.ndarray
    sx: float
    sy: float

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def scale(self) -> tuple[float, float]:
        """``(sx, sy)``: working pixels per input pixel."""
        return (self.sx, self.sy)

    def to_input(self, xy: np.ndarray) -> np.ndarray:
        """Working-scale points ``(K, 2)`` in input pixels (pixel centres map onto pixel centres)."""
        return working_to_input(xy, self.sx, self.sy)

    def to_working(self, xy: np.ndarray) -> np.ndarray:
        """Input-pixel points ``(K, 2)`` at working scale (the inverse of :meth:`to_input`)."""
        return input_to_working(xy, self.sx, self.sy)


def prepare_image(path: str | os.PathLike, working_side: int = WORKING_SIDE, data: bytes | None = None) -> PreparedImage:
    """Load any image PIL reads (PNG, JPEG, grey, RGB, RGBA, palette, 16-bit) and resize it so
    that its longer side is ``working_side``.

    The grey image is the luminance of the RGB one, as :func:`linknet.fileio.load_grey` gives
    for training images; an input already at working size is used unresampled.

    ``data``: the file's bytes where they were read elsewhere (``path`` then names it in errors).

    Raises:
        LinknetError: the file is missing, empty, not an image, truncated, too large to decode,
            or too small or thin to hold a linkage.
    """
    path = Path(path)
    with warnings.catch_warnings():
        # PIL warns of "decompression bombs" above 89 Mpx; fileio's own limit gives the one line
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        rgb = load_rgb(path, data)
    h, w = rgb.shape[:2]
    if min(w, h) < MIN_INPUT_SIDE:
        raise LinknetError(f"image is {w} x {h}: too small to hold a linkage (at least "
                           f"{MIN_INPUT_SIDE} px a side)", path)
    scale = working_side / max(w, h)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    if min(size) < MIN_WORKING_SIDE:
        raise LinknetError(f"image is {w} x {h}: at working scale ({size[0]} x {size[1]}) its shorter "
                           f"side is under {MIN_WORKING_SIDE} px, too small to hold a linkage", path)
    grey = Image.fromarray(rgb).convert("L")
    if grey.size != size:
        grey = grey.resize(size, Image.Resampling.LANCZOS)
    return PreparedImage(path, rgb, np.asarray(grey, np.float32) / 255.0, size[0] / w, size[1] / h)
