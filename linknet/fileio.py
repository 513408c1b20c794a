"""Atomic file writes and image loading, shared by every stage that touches the disk.

Results and checkpoints are written to a temporary file in the destination folder and renamed
into place, so a killed run never leaves half a file behind. A place that cannot be written (a
folder under a file, a read-only disk, a path that is a folder) is a one-line
:class:`~linknet.errors.LinknetError` naming the path, from :func:`ensure_dir` and the atomic
writers alike; :func:`check_outputs` refuses, before any work, outputs that would overwrite an
input or each other. Images of any mode PIL reads (grey,
RGB, RGBA, palette, 16-bit) are loaded as one grey float array in [0, 1] (0 is ink, 1 is paper).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
from PIL import Image, UnidentifiedImageError

from linknet.errors import LinknetError

# A 20000 x 20000 image is 400 Mpx; PIL's own bomb check would raise a warning or a bare error.
MAX_IMAGE_PIXELS = 100_000_000


def _reason(e: OSError) -> str:
    return e.strerror or type(e).__name__


def ensure_dir(path: str | os.PathLike) -> Path:
    """Create the folder ``path`` (and its parents) unless it exists; one line where it cannot be.

    Raises:
        LinknetError: ``path`` is a file, lies under a file, or cannot be created or written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise LinknetError("exists and is not a folder", path)
    blocker = next((a for a in path.parents if a.exists() and not a.is_dir()), None)
    if blocker is not None:
        raise LinknetError(f"cannot create this folder: {blocker} is a file", path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise LinknetError(f"cannot create this folder ({_reason(e)})", path) from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise LinknetError("folder is not writable", path)
    return path


def _identity(path: str | os.PathLike):
    """What makes two spellings the same file: the inode where it exists, else the resolved path."""
    p = Path(path)
    try:
        st = p.stat()
        return ("file", st.st_dev, st.st_ino)
    except OSError:
        return ("path", str(p.resolve()))


def check_outputs(outputs: Iterable[tuple[str | os.PathLike, Any]], inputs: Iterable[str | os.PathLike]) -> None:
    """Refuse, before any work, outputs that would overwrite an input or each other.

    Args:
        outputs: ``(output path, the input it is written for or None)`` pairs.
        inputs: every file the command reads. The same file under another spelling (a relative
            path, ``..``, a symlink, a hard link) counts as the same.

    Raises:
        LinknetError: naming the output and the input (or the other output) it collides with,
            or an output that is a folder.
    """
    given = {}
    for p in inputs:
        given.setdefault(_identity(p), p)
    written: dict = {}
    for out, source in outputs:
        if Path(out).is_dir():
            raise LinknetError("is a folder, cannot write a file there", out)
        key = _identity(out)
        if key in given:
            raise LinknetError(f"the output {out} would overwrite this input (choose another output "
                               "folder or name)", given[key])
        if key in written:
            other = written[key]
            whose = f"for both {other} and {source}" if source is not None and other != source else "twice"
            raise LinknetError(f"would be written {whose} (give the inputs different names, or "
                               "separate --out folders)", out)
        written[key] = source


def atomic_write(path: str | os.PathLike, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Write a file through ``write(fileobj)`` into a temp file, then rename it into ``path``.

    Raises:
        LinknetError: ``path`` is a folder, or its folder cannot be created or written (the
            message names ``path`` and the fault; nothing is left behind).
    """
    path = Path(path)
    if path.is_dir():
        raise LinknetError("is a folder, cannot write a file there", path)
    ensure_dir(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise LinknetError(f"cannot write ({_reason(e)})", path) from None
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
    except OSError as e:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise LinknetError(f"cannot write ({_reason(e)})", path) from None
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
    except OSError as e:
        raise LinknetError(f"cannot read ({_reason(e)})", path) from None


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


def open_image(path: str | os.PathLike, data: bytes | None = None) -> Image.Image:
    """Open and fully decode an image file, with a one-line error for anything that is not one.

    ``data``: the file's bytes, read elsewhere (a batch's client sends them to its workers);
    ``path`` then only names the file in errors.
    """
    path = Path(path)
    if data is None:
        if not path.exists():
            raise LinknetError("no such file", path)
        if path.is_dir():
            raise LinknetError("is a folder, expected an image file", path)
    if (len(data) if data is not None else path.stat().st_size) == 0:
        raise LinknetError("empty file, expected an image", path)
    try:
        image = Image.open(path if data is None else io.BytesIO(data))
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


def load_rgb(path: str | os.PathLike, data: bytes | None = None) -> np.ndarray:
    """Load an image file (or its ``data``, see :func:`open_image`) as uint8 RGB (H, W, 3),
    transparency flattened onto white."""
    grey_modes = ("I;16", "I;16B", "I;16L", "I;16N", "I", "F")
    image = open_image(path, data)
    if image.mode in grey_modes:
        g = (pil_to_grey(image) * 255 + 0.5).astype(np.uint8)
        return np.repeat(g[..., None], 3, axis=2)
    if image.mode in ("RGBA", "LA", "PA") or (image.mode == "P" and "transparency" in image.info):
        rgba = image.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        image = Image.alpha_composite(white, rgba)
    return np.asarray(image.convert("RGB"))
