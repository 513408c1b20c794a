"""Atomic file writes and image loading, shared by every stage that touches the disk.

Results and checkpoints are written to a temporary file in the destination folder and renamed
into place, so a killed run never leaves half a file behind. Images of any mode PIL reads (grey,
RGB, RGBA, palette, 16-bit) are loaded as one grey float array in [0, 1] (0 is ink, 1 is paper).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
from PIL import Image, UnidentifiedImageError

from linknet.errors import LinknetError

# A 20000 x 20000 image is 400 Mpx; PIL's own bomb check would raise a warning or a bare error.
MAX_IMAGE_PIXELS = 100_000_000


def atomic_write(path: str | os.PathLike, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Write a file through ``write(fileobj)`` into a temp file, then rename it into ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp makes the file private (0600); results are ordinary files (0666 less umask).
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    return atomic_write(path, lambda f: f.write(data))


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int | None = 1) -> Path:
    text = json.dumps(obj, indent=indent)
    return atomic_write_bytes(path, (text + "\n").encode())


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file, raising a one-line :class:`LinknetError` on a missing or broken file."""
    try:
        with open(path, "rb") as f:
            return json.loads(f.read().decode("utf-8"))
    except FileNotFoundError:
        raise LinknetError("no such file", path) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise LinknetError(f"not valid JSON ({e})", path) from None
    except IsADirectoryError:
        raise LinknetError("is a folder, expected a JSON file", path) from None


def save_image(path: str | os.PathLike, image: Image.Image | np.ndarray, **kwargs) -> Path:
    """Save a PIL image (or a uint8/float array) atomically; the format follows the suffix."""
    if isinstance(image, np.ndarray):
        image = to_pil(image)
    fmt = {".jpg": "JPEG", ".jpeg": "JPEG", ".gif": "GIF"}.get(Path(path).suffix.lower(), "PNG")
    return atomic_write(path, lambda f: image.save(f, format=fmt, **kwargs))


def to_pil(array: np.ndarray) -> Image.Image:
    """A float array in [0, 1] or a uint8 array, (H, W) or (H, W, 3), as a PIL image."""
    if array.dtype != np.uint8:
        array = (np.clip(array, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return Image.fromarray(array)


def open_image(path: str | os.PathLike) -> Image.Image:
    """Open and fully decode an image file, with a one-line error for anything that is not one."""
    path = Path(path)
    if not path.exists():
        raise LinknetError("no such file", path)
    if path.is_dir():
        raise LinknetError("is a folder, expected an image file", path)
    if path.stat().st_size == 0:
        raise LinknetError("empty file, expected an image", path)
    try:
        image = Image.open(path)
        w, h = image.size
        if w * h > MAX_IMAGE_PIXELS:
            raise LinknetError(
                f"image too large ({w} x {h} = {w * h / 1e6:.0f} Mpx, at most "
                f"{MAX_IMAGE_PIXELS / 1e6:.0f} Mpx)", path)
        image.load()
    except LinknetError:
        raise
    except UnidentifiedImageError:
        raise LinknetError("not an image file PIL can read (unknown or unsupported format)", path) from None
    except Image.DecompressionBombError:
        # PIL refuses at open, from the header alone, what is far above its own limit
        raise LinknetError(f"image too large (its header claims more than "
                           f"{2 * Image.MAX_IMAGE_PIXELS / 1e6:.0f} Mpx; at most "
                           f"{MAX_IMAGE_PIXELS / 1e6:.0f} Mpx)", path) from None
    except (OSError, SyntaxError, ValueError) as e:
        raise LinknetError(f"corrupt or truncated image ({e})", path) from None
    return image


def pil_to_grey(image: Image.Image) -> np.ndarray:
    """Any PIL mode as a grey float32 array in [0, 1]; transparency is flattened onto white."""
    if image.mode in ("I;16", "I;16B", "I;16L", "I;16N", "I"):
        a = np.asarray(image, dtype=np.float64)
        peak = 65535.0 if image.mode.startswith("I;16") or a.max() > 255 else 255.0
        return np.clip(a / peak, 0.0, 1.0).astype(np.float32)
    if image.mode == "F":
        a = np.asarray(image, dtype=np.float64)
        hi = max(float(a.max()), 1.0)
        return np.clip(a / hi, 0.0, 1.0).astype(np.float32)
    if image.mode == "P" and "transparency" in image.info:
        image = image.convert("RGBA")
    if image.mode in ("RGBA", "LA", "PA"):
        rgba = image.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        image = Image.alpha_composite(white, rgba)
    grey = image.convert("L")
    return np.asarray(grey, dtype=np.float32) / 255.0


def load_grey(path: str | os.PathLike) -> np.ndarray:
    """Load an image file as a grey float32 array (H, W) in [0, 1]."""
    return pil_to_grey(open_image(path))


def load_rgb(path: str | os.PathLike) -> np.ndarray:
    """Load an image file as uint8 RGB (H, W, 3), transparency flattened onto white."""
    grey_modes = ("I;16", "I;16B", "I;16L", "I;16N", "I", "F")
    image = open_image(path)
    if image.mode in grey_modes:
        g = (pil_to_grey(image) * 255 + 0.5).astype(np.uint8)
        return np.repeat(g[..., None], 3, axis=2)
    if image.mode in ("RGBA", "LA", "PA") or (image.mode == "P" and "transparency" in image.info):
        rgba = image.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        image = Image.alpha_composite(white, rgba)
    return np.asarray(image.convert("RGB"))
