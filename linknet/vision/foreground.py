"""Greedy foreground extraction h1 (section 5.1.2, Figure 5): drop background joint candidates.

Stages: (a) saturate the darkest and brightest ``saturate`` fraction of grey levels (MATLAB's
``imadjust(I, stretchlim(I))``); (b) Sobel edges; (c) dilate the edges by a disk of ``dilate`` px
at 800 x 600, scaled with the image diagonal, and label the connected regions; count each region's
edge pixels inside the middle 50 % of the image (the central box spanning the middle half of the
width and of the height); (d) the region with the highest count is the foreground, its holes
filled for sketches. Joint candidates outside the mask are dropped.

Past the paper: the region's small holes (up to a disc of ``small_holes`` of the image diagonal
in radius, 20 px at 800 x 600, the match radius) are always filled. A pin drawn as a ring has a
white inside wider than the dilation, so without this its centre, where the joint is, falls in
a hole of the foreground and the paper's rule drops a true joint (11 of the 268 true joints of
the textbook test families, 18 of 150 on the real-world drawings; with the fill 0 and 7). Large
holes, the inside of a linkage's loops, stay open.

Also past the paper: the edges of long horizontal and vertical rules (a plot's axes and frame,
grid lines, ruled paper) are dropped before the dilation (``rules``), so they no longer join an
unlabelled second mechanism, a legend or the tick labels to the drawing's region. Where a rule
crosses the drawing, the dilation bridges the gap it leaves.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from skimage.filters import sobel
from skimage.morphology import remove_small_holes

REFERENCE_DIAGONAL = 1000.0  # 800 x 600, the size the paper's dilation radius is given for


def saturate_grey_levels(grey: np.ndarray, fraction: float = 0.01) -> np.ndarray:
    """Stretch grey levels so the lowest and highest ``fraction`` of pixels saturate to 0 and 1.

    Where the two percentiles coincide (a nearly blank image) the image is returned unchanged,
    as ``stretchlim`` does.

    Shape:
        (H, W) -> (H, W) float32 in [0, 1]
    """
    grey = np.asarray(grey, dtype=np.float32)
    low, high = np.quantile(grey, [fraction, 1.0 - fraction])
    if high <= low:
        return np.clip(grey, 0.0, 1.0)
    return np.clip((grey - low) / (high - low), 0.0, 1.0).astype(np.float32)


def sobel_edges(grey: np.ndarray) -> np.ndarray:
    """Binary Sobel edges with MATLAB ``edge(I, 'sobel')``'s automatic threshold.

    The cut-off on the squared gradient magnitude is four times its mean.

    Shape:
        (H, W) -> (H, W) bool
    """
    magnitude = sobel(grey)
    squared = magnitude * magnitude
    mean = float(squared.mean())
    if mean <= 0:
        return np.zeros(grey.shape, dtype=bool)
    return squared > 4.0 * mean


def rule_lines(edges: np.ndarray, length: float = 0.5, run: float = 0.1) -> np.ndarray:
    """The edge pixels of long horizontal and vertical rules: plot axes, frames, grid lines.

    A rule row is a row whose edge pixels, gaps of up to 4 px bridged (where ticks and grid lines
    cross), cover at least ``length`` of the image width; its rule pixels are those of its runs
    at least ``run`` of the width long, so a bar that crosses the row keeps its edges. Columns
    alike, against the height.

    Shape:
        (H, W) bool -> (H, W) bool
    """
    rules = np.zeros_like(edges)
    ink = np.asarray(edges, dtype=bool).view(np.uint8)
    for axis in (1, 0):
        size = edges.shape[axis]
        line = np.zeros((3, 3), dtype=bool)
        line[(1, slice(None)) if axis == 1 else (slice(None), 1)] = True
        # a closing by a 5 px run along the axis (scipy's binary_closing by a 3 px one, twice,
        # to the bit, in a third of the time)
        bridged = ndimage.minimum_filter1d(ndimage.maximum_filter1d(ink, 5, axis=axis, mode="constant"), 5,
                                           axis=axis, mode="constant").view(bool)
        covered = bridged.sum(axis=axis, keepdims=True) >= length * size
        if not covered.any():
            continue
        runs, count = ndimage.label(bridged & covered, structure=line)
        long_runs = np.bincount(runs.ravel(), minlength=count + 1) >= run * size
        long_runs[0] = False
        rules |= long_runs[runs] & edges
    return rules


def dilate_by_disk(mask: np.ndarray, radius: int) -> np.ndarray:
    """``ndimage.binary_dilation(mask, structure=skimage.morphology.disk(radius))``, exactly, in
    a sixth of the time (13 ms against 83 ms at radius 7 on 800 x 600).

    The disk is the union of its rows, row ``dy`` a run of half-width ``isqrt(r^2 - dy^2)``: the
    dilation is the union of the mask's 1-D running maxima of those widths, each shifted by its
    ``dy`` (scipy's ``maximum_filter1d`` is linear in the image whatever the width).

    Shape:
        (H, W) bool -> (H, W) bool
    """
    mask = np.asarray(mask, dtype=bool)
    height = mask.shape[0]
    ink = mask.view(np.uint8)
    out = np.zeros_like(mask)
    runs: dict[int, np.ndarray] = {}
    for dy in range(-radius, radius + 1):
        half = math.isqrt(radius * radius - dy * dy)
        if half not in runs:
            runs[half] = ndimage.maximum_filter1d(ink, 2 * half + 1, axis=1, mode="constant").view(bool)
        row = runs[half]
        if dy >= 0:
            out[dy:] |= row[:height - dy]
        else:
            out[:height + dy] |= row[-dy:]
    return out


def holes_filled(mask: np.ndarray) -> np.ndarray:
    """``ndimage.binary_fill_holes(mask)``, exactly, in a third of the time: scipy floods the
    background from the border by repeated dilation; here the background's 4-connected
    components are labelled once and those touching the border are kept as background.

    Shape:
        (H, W) bool -> (H, W) bool
    """
    mask = np.asarray(mask, dtype=bool)
    background, _ = ndimage.label(~mask)  # 4-connected, as scipy's flood
    border = np.unique(np.concatenate([background[0], background[-1], background[:, 0], background[:, -1]]))
    outside = np.zeros(int(background.max()) + 1, bool)
    outside[border] = True
    outside[0] = False  # label 0: the mask itself
    return ~outside[background]


def foreground_mask(grey: np.ndarray, saturate: float = 0.01, dilate: int = 7, fill_holes: bool = False,
                    small_holes: float = 0.02, rules: float = 0.5) -> np.ndarray:
    """The foreground region of a drawing (section 5.1.2).

    Args:
        grey: grey image in [0, 1], 0 = ink.
        saturate: fraction of grey levels saturated at each end.
        dilate: dilation radius in px at 800 x 600 (the paper: 6-8); scaled with the diagonal.
        fill_holes: fill the holes of the region (the paper does so for sketches).
        small_holes: fill holes up to the area of a disc of this fraction of the image diagonal
            in radius (pin rings); 0 keeps the paper's rule.
        rules: drop the edges of rules covering this fraction of the image's rows or columns
            (:func:`rule_lines`); 0 keeps the paper's rule.

    Returns:
        The mask; all False only for a blank image.

    Shape:
        (H, W) -> (H, W) bool
    """
    grey = np.asarray(grey)
    if grey.ndim != 2:
        raise ValueError(f"expected a grey (H, W) image, got shape {grey.shape}")
    height, width = grey.shape
    edges = sobel_edges(saturate_grey_levels(grey, saturate))
    if rules > 0:
        edges &= ~rule_lines(edges, rules)
    radius = max(1, int(round(dilate * math.hypot(height, width) / REFERENCE_DIAGONAL)))
    dilated = dilate_by_disk(edges, radius)
    regions, count = ndimage.label(dilated)
    if count == 0:
        return np.zeros_like(dilated)
    centre = np.zeros_like(edges)
    centre[height // 4: height - height // 4, width // 4: width - width // 4] = True
    votes = np.bincount(regions[edges & centre], minlength=count + 1)
    votes[0] = 0
    if votes.max() == 0:
        # Nothing in the centre: fall back to the region with most edge pixels anywhere.
        votes = np.bincount(regions[edges], minlength=count + 1)
        votes[0] = 0
    mask = regions == int(np.argmax(votes))
    if fill_holes:
        mask = holes_filled(mask)
    elif small_holes > 0:
        r = small_holes * math.hypot(height, width)
        mask = remove_small_holes(mask, max_size=int(math.pi * r * r))
    return mask


def filter_by_mask(points: np.ndarray, confidence: np.ndarray, mask: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Keep the joint candidates whose (rounded) position lies on the mask.

    Shape:
        points (K, 2) xy, confidence (K,), mask (H, W) -> (K', 2), (K',)
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    confidence = np.asarray(confidence).reshape(-1)
    if len(points) != len(confidence):
        raise ValueError("one confidence per point")
    height, width = mask.shape
    cols = np.clip(np.rint(points[:, 0]).astype(np.int64), 0, width - 1)
    rows = np.clip(np.rint(points[:, 1]).astype(np.int64), 0, height - 1)
    keep = np.asarray(mask, dtype=bool)[rows, cols]
    return points[keep], confidence[keep]
