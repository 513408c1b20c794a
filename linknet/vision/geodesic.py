"""Normalized geodesic time and distance between candidate joints (section 5.2, Eq. 1-4).

These are the two image features of the body detector g2. The grey image is a landscape whose
height is the pixel intensity (0 = ink, 1 = white paper); joints on one rigid body are usually
joined by a cheap path along the ink of that body.

Conventions (the paper leaves them open; these are the choices made here):

* **Path cost.** Minimum-cost paths on the 8-connected pixel grid with scikit-image's
  :class:`~skimage.graph.MCP_Geometric`: a step between neighbours ``a`` and ``b`` costs
  ``(I_a + I_b) / 2`` times the step length (1 or sqrt 2). For unit steps this is exactly Eq. 2
  (half weight at both ends, full weight inside); diagonal steps are weighted by their length,
  so a path through white costs its geometric length.
* **Paper level.** With ``paper_white`` (default) intensities are first divided by the paper's
  grey level, the median intensity (most of a figure is background), and clipped at 1: the
  worst case of the normalisation is "a line of white pixels", and on a tinted page or a grey
  scan the paper is that white. Without it the tint would shift every normalized time by a
  factor that differs from image to image.
* **Intensity floor.** Costs are ``max(I, intensity_floor)`` (default 0.02): with raw intensities
  a path along black ink is free, every wandering ink path ties with the direct one and the
  path length of Eq. 3 is undefined. With the floor, ink is 50 times cheaper than paper and the
  shortest of the cheap paths wins.
* **Normalized geodesic time** (Eq. 1-2 text): ``t_g(p, q)`` divided by the cost of the
  worst case, a line of white pixels from ``p`` to ``q``. On the 8-connected grid the cheapest
  all-white path costs the octile distance ``max(dx, dy) + (sqrt 2 - 1) min(dx, dy)``, so the
  value is exactly 1 on blank paper, in ``[intensity_floor, 1]`` always, and independent of the
  direction of the pair.
* **Normalized geodesic distance** (Eq. 3-4): the straight-line length between ``p`` and ``q``
  over the geometric length ``L(P)`` (sum of step lengths) of the minimum-time path. The
  straight-line length is measured on the same grid (the octile distance, the length of the
  straightest 8-connected path) so that a straight path scores exactly 1 at any angle; the
  Euclidean numerator of Eq. 4 would cap a straight bar at 22.5 degrees at 0.92.
* Two joints on the same pixel get time ``max(I, floor)`` of that pixel and distance 1 (the
  limits of a vanishing path).

Bounded search (what makes 20 joints cost well under a second instead of ~4 s for one full-image
MCP per joint, :func:`geodesic_features_reference`):

1. The image is cropped to the bounding box of the joints plus ``margin``.
2. Every pair is computed once (time and length are symmetric), from its more central joint
   (smaller distance to the farthest joint), and each single-source search stops as soon as all
   its targets are reached (``find_costs(..., find_all_ends=True)``).
3. Pairs are searched on grids whose cell grows with their distance: pairs closer than
   ``near_radius`` (where one pixel matters) on the full grid, pairs up to twice as far on a
   grid of 2 px cells, and so on up to ``scale`` px cells for the farthest pairs. The coarse
   grids are min-pooled, so thin ink lines stay dark and connected; the error is about one cell
   per path end, the same fraction of the pair's length in every band. ``scale=1`` gives the
   exact full-resolution values on the crop.

Tolerance against the straightforward computation (tests/test_geodesic.py, bench): with the
default ``scale`` (4 at 800 x 600), |time error| <= 0.08 on every pair, and |distance error|
<= 0.02 on half and <= 0.06 on 90 % of the pairs (the distance is the length of an argmin
path: where two routes nearly tie, a coarse grid may take the other one). ``scale=1``: equal
to 1e-9.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import ndimage
from skimage.graph import MCP_Geometric
from skimage.measure import block_reduce

INTENSITY_FLOOR = 0.02
SQRT2_MINUS_1 = math.sqrt(2.0) - 1.0


def octile_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Length of the straightest 8-connected path between pixels ``a`` and ``b`` (``(..., 2)``)."""
    d = np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))
    return d.max(axis=-1) + SQRT2_MINUS_1 * d.min(axis=-1)


def _cost_image(grey: np.ndarray, intensity_floor: float, paper_white: bool) -> np.ndarray:
    grey = np.asarray(grey)
    if grey.ndim != 2:
        raise ValueError(f"geodesic features need a grey (H, W) image, got shape {grey.shape}")
    cost = np.clip(grey.astype(np.float64), 0.0, 1.0)
    if paper_white:
        paper = float(np.median(cost))
        if paper > 0:
            cost = np.minimum(cost / paper, 1.0)
    return np.maximum(cost, intensity_floor)


def _pixels(joints: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Joint ``(x, y)`` -> ``(row, col)`` of the nearest pixel inside the image, ``(K, 2)`` int."""
    xy = np.asarray(joints, np.float64).reshape(-1, 2)
    rc = np.round(xy[:, ::-1]).astype(np.int64)
    return np.clip(rc, 0, np.array(shape) - 1)


def _path_length(path) -> float:
    p = np.asarray(path, np.float64)
    return float(np.sqrt((np.diff(p, axis=0) ** 2).sum(axis=1)).sum()) if len(p) > 1 else 0.0


def _passes(path: np.ndarray, joints: np.ndarray, radius: float) -> np.ndarray:
    """``(K,)``: which joints lie within ``radius`` of the path, its two ends' neighbourhoods
    (the points within ``radius`` of either end) left out; the end joints themselves are False."""
    if len(path) < 2:
        return np.zeros(len(joints), bool)
    ends = path[[0, -1]].astype(np.float64)
    p = path.astype(np.float64)
    inner = p[(np.linalg.norm(p - ends[0], axis=1) > radius) & (np.linalg.norm(p - ends[1], axis=1) > radius)]
    if not len(inner):
        return np.zeros(len(joints), bool)
    near = np.min(np.linalg.norm(inner[None, :, :] - joints[:, None, :].astype(np.float64), axis=2), axis=1) < radius
    return near & np.all(np.linalg.norm(joints[:, None, :] - ends[None], axis=2) > 0, axis=1)


def _paths_read(paths: list[np.ndarray], joints: np.ndarray | None = None, radius: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`_path_length` of each path and (with ``joints``) :func:`_passes` of each, ``(E,)``
    and ``(E, K)``, for all the paths at once (the same values)."""
    sizes = np.array([len(p) for p in paths], np.int64)
    points = np.concatenate(paths).astype(np.float64) if len(paths) else np.zeros((0, 2))
    which = np.repeat(np.arange(len(paths)), sizes)
    first = np.cumsum(sizes) - sizes
    steps = np.sqrt((np.diff(points, axis=0) ** 2).sum(axis=1)) if len(points) > 1 else np.zeros(0)
    # each path's steps summed on their own, as _path_length sums them (the same bits)
    lengths = np.array([steps[a:a + n - 1].sum() if n > 1 else 0.0 for a, n in zip(first, sizes)])
    if joints is None:
        return lengths, None
    k = len(joints)
    through = np.zeros((len(paths), k), bool)
    if not len(points):
        return lengths, through
    start, end = points[first[which]], points[(first + sizes - 1)[which]]
    inner = ((np.linalg.norm(points - start, axis=1) > radius) & (np.linalg.norm(points - end, axis=1) > radius)
             & (sizes[which] >= 2))
    if inner.any():
        j = joints.astype(np.float64)
        near = np.linalg.norm(points[inner][:, None, :] - j[None, :, :], axis=2) < radius  # (T, K)
        np.logical_or.at(through, which[inner], near)
    ends = np.stack([points[first], points[first + sizes - 1]], axis=1)  # (E, 2, 2)
    off_ends = np.all(np.linalg.norm(joints[None, :, None, :] - ends[:, None, :, :], axis=3) > 0, axis=2)
    return lengths, through & off_ends & (sizes >= 2)[:, None]


def _single_source(mcp: MCP_Geometric, start, ends: np.ndarray, joints: np.ndarray | None = None,
                   radius: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Geodesic time and minimum-time path length from ``start`` to every pixel of ``ends``,
    and (with ``joints``) which of ``joints`` each path passes (:func:`_passes`), ``(E, K)``."""
    costs, _ = mcp.find_costs([tuple(start)], [tuple(e) for e in ends], find_all_ends=True)
    times = costs[ends[:, 0], ends[:, 1]]
    paths = [np.asarray(mcp.traceback(tuple(e)), np.int64).reshape(-1, 2) for e in ends]
    lengths, through = _paths_read(paths, joints, radius)
    return times, lengths, through


def _normalize(time: np.ndarray, length: np.ndarray, rc: np.ndarray, cost: np.ndarray,
               ) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1-2 and 3-4 normalisation of raw times and lengths ``(K, K)`` between pixels ``rc``."""
    straight = octile_distance(rc[:, None, :], rc[None, :, :])
    same = straight == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(same, cost[rc[:, 0], rc[:, 1]][:, None], time / straight)
        d = np.where(same, 1.0, straight / length)
    np.fill_diagonal(t, 0.0)
    np.fill_diagonal(d, 1.0)
    return t, d


def geodesic_features_reference(grey: np.ndarray, joints: np.ndarray,
                                intensity_floor: float = INTENSITY_FLOOR, paper_white: bool = True,
                                through_radius: float | None = None):
    """The straightforward computation: one full-image MCP per joint, every pair both ways.

    The definition :func:`geodesic_features` is checked against (and its benchmark reference).
    Joint ``i``'s search gives row ``i``; the result is symmetrised (the two directions agree to
    rounding).

    Args:
        grey: ``(H, W)`` intensities in [0, 1], 0 = ink.
        joints: ``(K, 2)`` joint positions ``(x, y)`` in pixels.

    Returns:
        ``(time, distance)``, each ``(K, K)``: normalized geodesic time and distance; with
        ``through_radius`` also ``through`` ``(K, K, K)`` as :func:`geodesic_features` gives it
        (from the path of joint ``min(i, j)``'s search).
    """
    cost = _cost_image(grey, intensity_floor, paper_white)
    rc = _pixels(joints, cost.shape)
    k = len(rc)
    time, length = np.zeros((k, k)), np.zeros((k, k))
    through = np.zeros((k, k, k), bool)
    for i in range(k):
        mcp = MCP_Geometric(cost, fully_connected=True)
        costs, _ = mcp.find_costs([tuple(rc[i])])
        time[i] = costs[rc[:, 0], rc[:, 1]]
        paths = [np.asarray(mcp.traceback(tuple(e)), np.int64).reshape(-1, 2) for e in rc]
        length[i] = [_path_length(p) for p in paths]
        if through_radius is not None:
            for j in range(i + 1, k):
                through[i, j] = through[j, i] = _passes(paths[j], rc, through_radius)
    time, length = (time + time.T) / 2, (length + length.T) / 2
    t, d = _normalize(time, length, rc, cost)
    return (t, d) if through_radius is None else (t, d, through)


def geodesic_features(grey: np.ndarray, joints: np.ndarray, *, scale: int | None = None,
                      near_radius: float | None = None, margin: float | None = None,
                      intensity_floor: float = INTENSITY_FLOOR, paper_white: bool = True,
                      through: bool = False, through_radius: float | None = None):
    """Normalized geodesic time (Eq. 1-2) and distance (Eq. 3-4) for every pair of joints.

    The stages of the bounded search are listed in the module docstring.

    Args:
        grey: ``(H, W)`` intensities in [0, 1], 0 = ink.
        joints: ``(K, 2)`` candidate joint positions ``(x, y)`` in pixels.
        scale: the coarsest grid's cell size in pixels, for the farthest pairs (1: everything
            at full resolution, exact); default the largest power of two up to 1/250 of the
            image diagonal (4 at 800 x 600, 2 at 400 x 300).
        near_radius: pairs closer than this (pixels) are searched at full resolution, those up
            to twice as far on 2 px cells, ...; default 7.5 % of the image diagonal (75 px at
            800 x 600).
        margin: the crop around the joints' bounding box, pixels; default 5 % of the image
            diagonal.
        intensity_floor: the cost of black ink (see the module docstring).
        paper_white: divide intensities by the paper's level (the median) first.
        through: also return which other joints each pair's minimum-time path passes.
        through_radius: how near (pixels) a path must come to a joint to pass it; default 1 %
            of the image diagonal (10 px at 800 x 600, about a pin marker's radius).

    Returns:
        ``(time, distance)``, each ``(K, K)`` symmetric: normalized geodesic time in
        ``[intensity_floor, 1]`` (low: a cheap ink path joins the pair) and normalized geodesic
        distance in ``(0, 1]`` (high: the cheapest path is nearly straight). The diagonal holds
        time 0 and distance 1. With ``through``, a third array ``(K, K, K)`` bool, symmetric in
        its first two axes: ``[i, j, m]`` when the path between joints i and j comes within
        ``through_radius`` of joint m away from its ends (m != i, j). A pair whose cheapest
        path runs through a third joint is more likely two bodies meeting at that joint than
        one body.
    """
    cost = _cost_image(grey, intensity_floor, paper_white)
    h, w = cost.shape
    diagonal = math.hypot(h, w)
    near_radius = 0.075 * diagonal if near_radius is None else float(near_radius)
    margin = 0.05 * diagonal if margin is None else float(margin)
    if scale is None:
        scale = 2 ** max(int(math.floor(math.log2(max(diagonal / 250.0, 1.0)))), 0)
    scale = max(int(scale), 1)
    rc = _pixels(joints, cost.shape)
    k = len(rc)
    time, length = np.zeros((k, k)), np.zeros((k, k))
    radius = 0.01 * diagonal if through_radius is None else float(through_radius)
    through_out = np.zeros((k, k, k), bool)
    if k < 2:
        t, d = _normalize(time, length, rc, cost)
        return (t, d, through_out) if through else (t, d)
    pad = int(math.ceil(margin))
    lo = np.maximum(rc.min(axis=0) - pad, 0)
    hi = np.minimum(rc.max(axis=0) + pad + 1, (h, w))
    crop = cost[lo[0]:hi[0], lo[1]:hi[1]]
    local = rc - lo
    euclid = np.linalg.norm((rc[:, None, :] - rc[None, :, :]).astype(np.float64), axis=2)
    t_out, d_out = np.zeros((k, k)), np.ones((k, k))
    for cell, band in _bands(euclid, near_radius, scale):
        # Min-pooling keeps every ink line dark and connected on the coarser grids. The whole
        # crop is searched (a cheap ink detour may wander far from the pair, so no smaller
        # window is safe); the early stop keeps each search small.
        grid = block_reduce(crop, (cell, cell), np.min, cval=1.0) if cell > 1 else crop
        g_rc = np.minimum(local // cell, np.array(grid.shape) - 1)
        mcp = MCP_Geometric(grid, fully_connected=True)
        time[:], length[:] = 0.0, 0.0
        for i in range(k - 1):
            js = np.nonzero(band[i, i + 1:])[0] + i + 1
            if len(js):
                time[i, js], length[i, js], passed = _single_source(
                    mcp, g_rc[i], g_rc[js], g_rc if through else None, radius / cell)
                if through:
                    through_out[i, js] = through_out[js, i] = passed
        t, d = _normalize(time + time.T, length + length.T, g_rc, grid)
        t_out, d_out = np.where(band, t, t_out), np.where(band, d, d_out)
    np.fill_diagonal(t_out, 0.0)
    return (t_out, d_out, through_out) if through else (t_out, d_out)


def segment_ink(grey: np.ndarray, joints: np.ndarray, *, radius: float | None = None,
                samples: int = 64, intensity_floor: float = INTENSITY_FLOOR,
                paper_white: bool = True) -> np.ndarray:
    """Mean darkest cost near the straight segment between every pair of joints (ours, ``svm7``).

    The geodesic features follow the cheapest path wherever it wanders; this one looks only at
    a corridor along the straight line, where a binary link's bar is drawn: a pair joined by a
    detour (two bars crossing, a dashed reference line, a frame symbol) crosses paper there.

    The cost image is :func:`geodesic_features`' (paper-normalised, floored), min-filtered over
    a square of half-width ``radius`` (default 1 % of the image diagonal, 10 px at 800 x 600):
    a sample reads ink when ink lies within ``radius`` of it, so a thin line, a filled bar and
    the two outlines of a hollow capsule bar all count, and so does a joint a few pixels off
    its line. ``samples`` points are taken evenly on the segment, leaving out ``radius`` at each
    end (the pin markers); a segment shorter than twice that is sampled whole. (On the training
    families, leave-one-subset-out pair AP of ``svm7``: half-width 1 px 0.75, 10 px 0.78.)

    Returns:
        ``(K, K)`` symmetric, in ``[intensity_floor, 1]``: near the floor for a segment drawn in
        ink, 1 for one across blank paper; 0 on the diagonal.
    """

    cost = _cost_image(grey, intensity_floor, paper_white)
    radius = 0.01 * math.hypot(*cost.shape) if radius is None else float(radius)
    cost = ndimage.minimum_filter(cost, size=2 * int(round(radius)) + 1)
    xy = np.asarray(joints, np.float64).reshape(-1, 2)
    k = len(xy)
    out = np.zeros((k, k))
    if k < 2:
        return out
    i, j = np.triu_indices(k, 1)
    a, b = xy[i], xy[j]
    length = np.linalg.norm(b - a, axis=1)
    margin = np.where(length > 2 * radius, radius / np.maximum(length, 1e-9), 0.0)  # (P,)
    s = np.linspace(0.0, 1.0, int(samples))[None, :]
    s = margin[:, None] + s * (1.0 - 2.0 * margin[:, None])  # (P, S)
    pts = a[:, None, :] + s[..., None] * (b - a)[:, None, :]
    values = ndimage.map_coordinates(cost, [pts[..., 1].ravel(), pts[..., 0].ravel()], order=1, mode="nearest")
    out[i, j] = out[j, i] = values.reshape(len(i), -1).mean(axis=1)
    return out


#: :func:`is_dashed`: a segment is drawn dashed where at least this many gaps of paper, each
#: bounded by ink, interrupt it, ink covers a share of it within these bounds, and at most this
#: share of its runs of ink are strokes crossing it (chosen on the training families: ``python
#: bench/study_drawn_frame.py``).
DASH_GAPS = 3
DASH_INK = (0.3, 0.9)
DASH_CROSSED = 1 / 3


class DashReading(NamedTuple):
    """How a straight segment is drawn (:func:`segment_dashes`).

    ``gaps``: runs of paper between ink; ``share``: the share of the segment in ink;
    ``crossed``: the share of its runs of ink that are strokes crossing it (ink beyond the
    corridor on both sides), read only where the gaps and the share could be a dashed line's
    (0 otherwise).
    """

    gaps: int
    share: float
    crossed: float = 0.0


def segment_dashes(grey: np.ndarray, a, b, *, width: float = 5.0, end: float | None = None) -> DashReading:
    """How the straight segment from ``a`` to ``b`` (``(x, y)``) is drawn: a :class:`DashReading`.

    The segment is read every pixel, each sample the darkest of the cost image (as
    :func:`geodesic_features` makes it) within 2 pixels across the line (``width / 2.5``),
    leaving out ``end`` at each end (the pin markers; default 1 % of the diagonal). A sample is
    ink where it is darker than halfway from the segment's darkest (its 5th percentile) to
    paper, so a light or thin dashed line reads as well as a black one; a segment with nothing
    darker than 0.85 of paper on it is paper. ``gaps``: the runs of paper of two or more samples
    with ink on both sides that are paper across the whole corridor, ``width`` pixels either
    side, at their middle (a pencil stroke that wobbles, or two strokes side by side, leave the
    line's middle but not the corridor). ``crossed`` (read where the gaps and the share pass
    :func:`is_dashed`, else 0): the share of the runs of ink that have ink beyond the corridor
    (``width`` to ``2 width`` pixels out) on both sides, within ``width`` pixels along the line
    of the run: a stroke crossing the segment (hatching, a grid line, a plate's outline) and
    not a dash of it. A solid line has
    no gaps and a share near 1; a dashed one several gaps, a share between and few crossed
    runs; the segment across a grid or a shaded plate as many gaps, but most of its runs
    crossed; paper, or a hollow bar's middle, no ink. :func:`is_dashed` reads the three.
    """
    return _dashes(_cost_image(grey, INTENSITY_FLOOR, True), a, b, width, end)


def dash_reader(grey: np.ndarray, **options):
    """``dashed(a, b) -> bool``: :func:`is_dashed` of :func:`segment_dashes` on ``grey``, its
    cost image made once, for many segments of one image."""
    cost = _cost_image(grey, INTENSITY_FLOOR, True)
    return lambda a, b: is_dashed(*_dashes(cost, a, b, **options))


def _dashes(cost: np.ndarray, a, b, width: float = 5.0, end: float | None = None) -> DashReading:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    length = float(np.linalg.norm(b - a))
    end = 0.01 * math.hypot(*cost.shape) if end is None else float(end)
    if length <= 2 * end + 4:
        return DashReading(0, 0.0)
    u = (b - a) / length
    t = np.arange(end, length - end, 1.0)

    def across(offsets: np.ndarray) -> np.ndarray:  # (T, O): the cost at ``offsets`` across the line
        pts = a + t[:, None, None] * u + offsets[None, :, None] * np.array([-u[1], u[0]])
        v = ndimage.map_coordinates(cost, [pts[..., 1].ravel(), pts[..., 0].ravel()], order=1, mode="nearest")
        return v.reshape(len(t), len(offsets))

    offsets = np.arange(-width, width + 0.5, 1.0)
    values = across(offsets)
    narrow = np.abs(offsets) <= width / 2.5  # the middle of the corridor
    darkest, wide = values[:, narrow].min(axis=1), values.min(axis=1)
    low = float(np.percentile(darkest, 5))
    if low > 0.85:
        return DashReading(0, 0.0)
    level = (low + 1.0) / 2
    on, near = darkest < level, wide < level
    first, last = np.flatnonzero(on)[[0, -1]]
    # runs of paper between ink (where the samples switch from ink to paper and back) that
    # stay paper across the whole corridor at their middle: a wobbling stroke or two strokes
    # drawn side by side leave the middle now and then, but not the corridor
    switches = np.flatnonzero(np.diff(on[first:last + 1].astype(np.int8))) + first
    starts, ends = switches[::2] + 1, switches[1::2] + 1
    starts = starts[:len(ends)]
    gaps = int(np.sum(((ends - starts) >= 2) & ~near[(starts + ends) // 2]))
    share = float(on.mean())
    if gaps < DASH_GAPS or not DASH_INK[0] <= share <= DASH_INK[1]:
        return DashReading(gaps, share)  # not dashed whatever crosses it
    # the runs of ink, and which of them a stroke crosses: ink beyond the corridor on both
    # sides within ``width`` samples along the line of the run
    beyond = np.arange(np.floor(width) + 1, 2 * width + 0.5, 1.0)
    run_of, runs = ndimage.label(on)
    index = np.arange(1, runs + 1)

    def touched(side: np.ndarray) -> np.ndarray:  # (runs,): ink beyond the corridor on that side
        ink = ndimage.maximum_filter1d((across(side) < level).any(axis=1).astype(np.uint8), int(2 * width) + 1)
        return np.asarray(ndimage.maximum(ink, run_of, index)) > 0

    crossed = float(np.mean(touched(beyond) & touched(-beyond)))
    return DashReading(gaps, share, crossed)


def is_dashed(gaps: int, share: float, crossed: float = 0.0) -> bool:
    """A segment read by :func:`segment_dashes` is dashed: :data:`DASH_GAPS` gaps and more,
    ink over a share of it within :data:`DASH_INK` (a dashed line, not two pins far apart on
    paper, nor a solid bar crossed by a gap or two), and at most :data:`DASH_CROSSED` of its
    runs of ink crossing strokes (not hatching, a grid or a shaded plate seen across)."""
    return gaps >= DASH_GAPS and DASH_INK[0] <= share <= DASH_INK[1] and crossed <= DASH_CROSSED


def _bands(euclid: np.ndarray, near_radius: float, scale: int) -> list[tuple[int, np.ndarray]]:
    """Grid cell size and ``(K, K)`` pair mask of each distance band.

    Cells double from 1 px with the band's distance (``[0, r)``, ``[r, 2r)``, ...); the last band,
    unbounded, has cell ``scale``. The error a coarse grid makes is about one cell per path end,
    so relative to the pair's length it stays the same in every band.
    """
    bands, lower, cell = [], 0.0, 1
    while True:
        upper = near_radius * cell if cell < scale else np.inf
        mask = (euclid >= lower) & (euclid < upper)
        if mask.any():
            bands.append((cell, mask))
        if not np.isfinite(upper):
            return bands
        lower, cell = upper, min(cell * 2, scale)
