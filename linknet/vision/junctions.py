"""Where the drawing's straight strokes end: evidence for a pin, whatever its glyph.

A pin is where bars end or meet: a ring's centre, an arrowhead's tip, a bare corner. A template
learns what a pin glyph looks like; the strokes say where bars end, in any style.
:func:`straight_strokes` finds the straight strokes once (probabilistic Hough lines on the ink's
skeleton, merged into lines) and :func:`stroke_ends` counts the strokes that end at each
candidate (a crossing's or a bar's middle has none). The fused joint detector can weigh the count
(``learned.strokes``, :class:`~linknet.vision.learned.FusedJointDetector`).
"""
from __future__ import annotations

import math

import numpy as np
from skimage.filters import threshold_otsu
from skimage.morphology import skeletonize
from skimage.transform import probabilistic_hough_line

#: Sizes at 800 x 600 (a diagonal of 1000 px), scaled with the image diagonal.
REFERENCE_DIAGONAL = 1000.0


def ink_mask(grey: np.ndarray, darkest: float = 0.75) -> np.ndarray:
    """The ink of a grey image in [0, 1] (0 = ink): below Otsu's threshold, and at most ``darkest``."""
    grey = np.asarray(grey, np.float64)
    if float(grey.max()) - float(grey.min()) < 1e-6:
        return np.zeros(grey.shape, bool)
    return grey < min(darkest, float(threshold_otsu(grey)))


def straight_strokes(grey: np.ndarray, min_length: float = 24.0, gap: float = 3.0, angle: float = 4.0,
                     offset: float = 2.5) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """The drawing's straight strokes, each ``(centre (2,), unit direction (2,), t_min, t_max)``:
    the line through ``centre`` along the direction, its ink spanning ``[t_min, t_max]`` along
    it. Hough segments of at least ``min_length`` px (sizes at 800 x 600) on the ink's skeleton,
    those within ``angle`` degrees and ``offset`` px of one another merged into one stroke."""
    scale = math.hypot(*grey.shape) / REFERENCE_DIAGONAL
    skeleton = skeletonize(ink_mask(grey))
    segments = probabilistic_hough_line(skeleton, threshold=10, line_length=max(8, int(round(min_length * scale))),
                                        line_gap=max(1, int(round(gap * scale))), rng=0)
    lines: list[dict] = []
    cos_tol = math.cos(math.radians(angle))
    for (x0, y0), (x1, y1) in segments:
        a, b = np.array([x0, y0], float), np.array([x1, y1], float)
        d = (b - a) / max(np.linalg.norm(b - a), 1e-9)
        for line in lines:
            if abs(float(line["d"] @ d)) < cos_tol:
                continue
            normal = np.array([-line["d"][1], line["d"][0]])
            if max(abs(float((a - line["o"]) @ normal)), abs(float((b - line["o"]) @ normal))) > offset * scale:
                continue
            line["points"] += [a, b]
            break
        else:
            lines.append({"o": a, "d": d, "points": [a, b]})
    out = []
    for line in lines:
        pts = np.array(line["points"])
        centre = pts.mean(0)
        _, _, vt = np.linalg.svd(pts - centre)
        d = vt[0]
        t = (pts - centre) @ d
        out.append((centre, d, float(t.min()), float(t.max())))
    return out


def stroke_ends(grey: np.ndarray, xy: np.ndarray, strokes=None, beside: float = 3.0, end: float = 14.0) -> np.ndarray:
    """How many straight strokes end at each point ``xy (K, 2)``: the stroke's line within
    ``beside`` px of the point, one of its ends within ``end`` px (sizes at 800 x 600).
    ``strokes``: :func:`straight_strokes` of ``grey`` (found here where None). Returns ``(K,)``."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    scale = math.hypot(*grey.shape) / REFERENCE_DIAGONAL
    strokes = straight_strokes(grey) if strokes is None else strokes
    if not strokes or not len(xy):
        return np.zeros(len(xy), int)
    c = np.array([s[0] for s in strokes])
    d = np.array([s[1] for s in strokes])
    lo = np.array([s[2] for s in strokes])
    hi = np.array([s[3] for s in strokes])
    rel = xy[:, None, :] - c[None]  # (K, S, 2)
    t = (rel * d[None]).sum(-1)
    near = np.abs(rel[..., 0] * d[None, :, 1] - rel[..., 1] * d[None, :, 0]) <= beside * scale
    ending = near & ((np.abs(t - lo) <= end * scale) | (np.abs(t - hi) <= end * scale))
    return ending.sum(1)
