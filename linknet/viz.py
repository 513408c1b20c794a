"""Pictures of what linknet sees and concludes, drawn over the input image.

Heat maps and joint candidates (the paper's Figure 4), body connections with thickness by
confidence (Figure 7), solutions with bodies as coloured polygons and ground pivots hatched
(Figure 14). Everything returns an RGB uint8 array, so the same picture goes to a PNG file or to
TensorBoard.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from linknet.candidates import Candidates
from linknet.mechanics.linkage import Linkage

BODY_COLOURS = [(230, 25, 75), (60, 180, 75), (0, 130, 200), (245, 130, 48), (145, 30, 180),
                (70, 240, 240), (240, 50, 230), (128, 128, 0), (0, 128, 128), (170, 110, 40)]


def _canvas(image: np.ndarray, fade: float = 0.45) -> Image.Image:
    """The image as RGB, faded towards white so drawings over it stand out."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        a = (np.clip(a, 0, 1) * 255 + 0.5).astype(np.uint8)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    a = (a.astype(np.float32) * (1 - fade) + 255 * fade).astype(np.uint8)
    return Image.fromarray(a[..., :3]).convert("RGB")


def _scale(size) -> float:
    return max(size) / 800.0


def _confidence_unit(conf: np.ndarray) -> np.ndarray:
    """Confidences mapped to [0, 1] by rank-free min-max (for line widths and colours only)."""
    conf = np.asarray(conf, np.float64)
    if conf.size == 0:
        return conf
    lo, hi = float(conf.min()), float(conf.max())
    return np.ones_like(conf) if hi - lo < 1e-12 else (conf - lo) / (hi - lo)


def heatmap_overlay(image: np.ndarray, heatmap: np.ndarray, alpha: float = 0.55) -> np.ndarray:
    """Figure 4b: positive classifier distances as a colour map over the image."""
    import matplotlib  # only here: its import costs ~0.4 s, and only this picture needs it

    h = np.asarray(heatmap, np.float64)
    pos = np.clip(h, 0, None)
    top = np.percentile(pos[pos > 0], 99) if np.any(pos > 0) else 1.0
    unit = np.clip(pos / max(top, 1e-9), 0, 1)
    colours = (matplotlib.colormaps["inferno"](unit)[..., :3] * 255).astype(np.float32)
    base = np.asarray(_canvas(image, fade=0.2), np.float32)
    w = (alpha * (unit > 0))[..., None]
    return (base * (1 - w) + colours * w).astype(np.uint8)


def draw_candidates(image: np.ndarray, candidates: Candidates, edges: bool = True) -> np.ndarray:
    """Figures 4 and 7: joint candidates as circles and connections as lines, both thicker and
    more yellow the more confident the detector is; a candidate more likely a ground pivot than
    not (``ground_probability``, the ground symbols read) with a cyan triangle under it."""
    canvas = _canvas(image)
    draw = ImageDraw.Draw(canvas)
    s = _scale(canvas.size)
    cmap = lambda u: (int(120 + 135 * u), int(40 + 200 * u), int(160 * (1 - u)))  # purple -> yellow
    if edges and len(candidates.edges):
        unit = _confidence_unit(candidates.edge_confidence)
        for (i, j), u in sorted(zip(candidates.edges.tolist(), unit), key=lambda t: t[1]):
            (x0, y0), (x1, y1) = candidates.joints[i], candidates.joints[j]
            draw.line([(x0, y0), (x1, y1)], fill=cmap(u), width=max(1, int(round(s * (1 + 5 * u)))))
    unit = _confidence_unit(candidates.joint_confidence)
    for (x, y), u in zip(candidates.joints, unit):
        r = s * (7 + 5 * u)
        draw.ellipse([x - r, y - r, x + r, y + r], outline=cmap(u), width=max(1, int(round(s * (1 + 3 * u)))))
    ground = candidates.ground_probability
    for (x, y), p in zip(candidates.joints, ground if ground is not None else ()):
        if p >= 0.5:
            top, side = y + s * 13, s * 9
            draw.polygon([(x, top), (x - side, top + 1.6 * side), (x + side, top + 1.6 * side)],
                         outline=(0, 170, 210), width=max(1, int(round(s * (1 + 2 * p)))))
    return np.asarray(canvas)


def draw_linkage(image: np.ndarray, linkage: Linkage, extra_points: np.ndarray | None = None,
                 label_joints: bool = True) -> np.ndarray:
    """A mechanism over the image: each body (maximal clique) a translucent coloured polygon or
    bar, pins as white rings, ground pivots with a hatched base."""
    canvas = _canvas(image).convert("RGBA")
    overlay = Image.new("RGBA", canvas.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    s = _scale(canvas.size)
    pts = linkage.joints
    for k, body in enumerate(linkage.bodies):
        colour = BODY_COLOURS[k % len(BODY_COLOURS)]
        xy = pts[list(body)]
        if len(body) >= 3:
            centre = xy.mean(axis=0)
            order = np.argsort(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0]))
            draw.polygon([tuple(p) for p in xy[order]], fill=colour + (90,), outline=colour + (255,))
        for a in range(len(body)):
            for b in range(a + 1, len(body)):
                draw.line([tuple(xy[a]), tuple(xy[b])], fill=colour + (255,), width=max(2, int(5 * s)))
    for g in linkage.ground:
        x, y = pts[g]
        r = 14 * s
        draw.polygon([(x, y), (x - r, y + 1.6 * r), (x + r, y + 1.6 * r)], outline=(20, 20, 20, 255),
                     fill=(200, 200, 200, 200))
        for t in np.linspace(-r, r, 5):
            draw.line([(x + t, y + 1.6 * r), (x + t - 0.5 * r, y + 2.1 * r)], fill=(20, 20, 20, 255),
                      width=max(1, int(s)))
    for k, (x, y) in enumerate(pts):
        r = 6 * s
        draw.ellipse([x - r, y - r, x + r, y + r], fill=(255, 255, 255, 255), outline=(0, 0, 0, 255),
                     width=max(1, int(2 * s)))
        if label_joints:
            draw.text((x + r + 2, y - 3 * r), str(k), fill=(0, 0, 0, 255))
    for x, y in (np.zeros((0, 2)) if extra_points is None else extra_points):
        r = 5 * s
        draw.rectangle([x - r, y - r, x + r, y + r], outline=(0, 90, 255, 255), width=max(1, int(2 * s)))
    return np.asarray(Image.alpha_composite(canvas, overlay).convert("RGB"))


def side_by_side(*images: np.ndarray, gap: int = 8) -> np.ndarray:
    """Images of possibly different sizes in one row on white (Figure 14's columns)."""
    images = [np.repeat(a[..., None], 3, 2) if a.ndim == 2 else a[..., :3] for a in images]
    h = max(a.shape[0] for a in images)
    w = sum(a.shape[1] for a in images) + gap * (len(images) - 1)
    out = np.full((h, w, 3), 255, np.uint8)
    x = 0
    for a in images:
        out[: a.shape[0], x: x + a.shape[1]] = a
        x += a.shape[1] + gap
    return out
