"""Image-level effects: paper, scan and phone-photo artefacts, and geometric warps with labels.

Ink is drawn on white and multiplied onto a paper layer, so pencil greys and printed greys pick
up the paper's tint and texture the way they do on a real page. Every geometric warp returns the
3 x 3 homography it applied so the caller maps the labels through the same transform (labels stay
exact). All noise is vectorised numpy drawn from the caller's generator.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image, ImageFilter

from linknet.data.render.primitives import homography_points


def smooth_field(rng: np.random.Generator, height: int, width: int, cells: int) -> np.ndarray:
    """Smooth random field in about [-1, 1], ``(H, W)`` float32, with ``cells`` blobs across."""
    cells = max(int(cells), 2)
    ch = max(int(round(cells * height / max(width, 1))), 2)
    small = rng.uniform(-1.0, 1.0, size=(ch, cells)).astype(np.float32)
    img = Image.fromarray(small, mode="F").resize((width, height), Image.BICUBIC)
    return np.asarray(img)


def paper(rng: np.random.Generator, height: int, width: int, tint, texture: float,
          fibre: float = 0.0) -> np.ndarray:
    """A paper layer, float32 ``(H, W, 3)`` in [0, 1]: tint times blotchy texture and fibre noise."""
    tint = np.asarray(tint, dtype=np.float32) / 255.0
    if texture <= 0 and fibre <= 0:
        return np.broadcast_to(tint, (height, width, 3))
    layer = np.ones((height, width), np.float32)
    if texture > 0:
        layer += texture * (0.6 * smooth_field(rng, height, width, 6) + 0.4 * smooth_field(rng, height, width, 40))
    if fibre > 0:
        layer += fibre * rng.standard_normal((height, width)).astype(np.float32)
    return np.clip(layer[..., None] * tint, 0.0, 1.0)


def multiply(ink: np.ndarray, paper_layer: np.ndarray) -> np.ndarray:
    """Ink (uint8 RGB on white) multiplied onto paper: float32 ``(H, W, 3)``."""
    return ink.astype(np.float32) / 255.0 * paper_layer


def lighting(rng: np.random.Generator, image: np.ndarray, strength: float) -> np.ndarray:
    """Uneven light of a phone photo: a linear gradient plus a soft vignette, float image.

    The light field is smooth, so it is computed on a grid 8 times coarser and upsampled.
    """
    h, w = image.shape[:2]
    hs, ws = max(h // 8, 2), max(w // 8, 2)
    yy, xx = np.mgrid[0:hs, 0:ws].astype(np.float32)
    xx, yy = xx * (w / ws), yy * (h / hs)
    a = rng.uniform(0, 2 * np.pi)
    ramp = ((xx / w - 0.5) * np.cos(a) + (yy / h - 0.5) * np.sin(a))
    cx, cy = rng.uniform(0.3, 0.7) * w, rng.uniform(0.3, 0.7) * h
    vignette = ((xx - cx) ** 2 + (yy - cy) ** 2) / (w * w + h * h)
    gain = 1.0 - strength * (0.8 * (ramp + 0.5) * rng.uniform(0.3, 1.0) + 1.2 * vignette)
    shade = 1.0 - 0.25 * strength * (smooth_field(rng, hs, ws, 3) + 1.0) / 2
    field = np.clip(gain * shade, 0.2, 1.0).astype(np.float32)
    field = np.asarray(Image.fromarray(field, mode="F").resize((w, h), Image.BILINEAR))
    return image * field[..., None]


def add_noise(rng: np.random.Generator, image: np.ndarray, sigma: float) -> np.ndarray:
    """Sensor / scanner noise on a float image in [0, 1]."""
    if sigma <= 0:
        return image
    n = rng.standard_normal(image.shape[:2]).astype(np.float32)[..., None] * sigma
    return image + n


def speckle(rng: np.random.Generator, image: np.ndarray, count: int, colour=(0.25, 0.25, 0.25)) -> np.ndarray:
    """Dust specks of a scan: ``count`` dark pixels of 1-2 px."""
    h, w = image.shape[:2]
    out = image.copy()
    ys, xs = rng.integers(0, h - 1, count), rng.integers(0, w - 1, count)
    for dy in (0, 1):
        for dx in (0, 1):
            keep = rng.random(count) < 0.5
            out[ys[keep] + dy, xs[keep] + dx] = colour
    return out


def to_uint8(image: np.ndarray) -> np.ndarray:
    out = np.multiply(image, 255.0, dtype=np.float32)
    np.clip(out, 0.0, 255.0, out=out)
    out += 0.5
    return out.astype(np.uint8)


def blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of a uint8 image (PIL's, fast)."""
    if sigma <= 0:
        return image
    return np.asarray(Image.fromarray(image).filter(ImageFilter.GaussianBlur(sigma)))


def jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    """JPEG compression round trip of a uint8 image."""
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=int(quality))
    buf.seek(0)
    return np.asarray(Image.open(buf).convert(image.ndim == 2 and "L" or "RGB"))


def random_homography(rng: np.random.Generator, width: int, height: int, rotate_deg: float,
                      perspective: float, scale: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """A small random rotation + scale about the centre, then corner jitter (perspective).

    Returns the 3 x 3 matrix mapping source SPEC pixel coordinates to destination ones.
    """
    c = np.array([(width - 1) / 2, (height - 1) / 2])
    a = np.deg2rad(rng.uniform(-rotate_deg, rotate_deg))
    s = rng.uniform(*scale)
    rot = np.array([[s * np.cos(a), -s * np.sin(a)], [s * np.sin(a), s * np.cos(a)]])
    src = np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]], dtype=np.float64)
    dst = (src - c) @ rot.T + c
    dst += rng.uniform(-perspective, perspective, size=(4, 2)) * np.array([width, height])
    return homography_from_points(src, dst)


def homography_from_points(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The homography mapping four points ``src`` onto ``dst`` (direct linear solve)."""
    a, b = [], []
    for (x, y), (u, v) in zip(src, dst):
        a.append([x, y, 1, 0, 0, 0, -u * x, -u * y])
        a.append([0, 0, 0, x, y, 1, -v * x, -v * y])
        b += [u, v]
    h = np.linalg.solve(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    return np.append(h, 1.0).reshape(3, 3)


def warp(image: np.ndarray, h: np.ndarray, fill) -> np.ndarray:
    """Warp a uint8 image by the homography ``h`` (SPEC coordinates), filling uncovered pixels.

    PIL's perspective transform maps output to input in continuous coordinates (pixel centres at
    +0.5), so the matrix is conjugated by that half-pixel shift and inverted.
    """
    shift = np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1]])
    unshift = np.array([[1, 0, -0.5], [0, 1, -0.5], [0, 0, 1]])
    inv = np.linalg.inv(shift @ h @ unshift)
    inv = inv / inv[2, 2]
    img = Image.fromarray(image)
    out = img.transform(img.size, Image.PERSPECTIVE, tuple(inv.ravel()[:8]), resample=Image.BILINEAR,
                        fillcolor=tuple(int(v) for v in fill))
    return np.asarray(out)


def homography_keeps_inside(h: np.ndarray, points: np.ndarray, width: int, height: int, margin: float) -> bool:
    q = homography_points(h, points)
    return bool(np.all((q[:, 0] >= margin) & (q[:, 0] <= width - 1 - margin)
                       & (q[:, 1] >= margin) & (q[:, 1] <= height - 1 - margin)))
