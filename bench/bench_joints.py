"""Joint detection on one 800 x 600 image: the dense heat map against scikit-image hog per window.

``seconds``: ``JointDetector.heatmap`` (the root classifier as one factored convolution over the
dense HOG map, stride 4, bilinear to every pixel), best of several runs. ``reference_seconds``:
the straightforward way, ``skimage.feature.hog`` on the 64 x 64 window of every node of the same
stride-4 grid and a dot product with the same weights; it is timed on a seeded random subsample
of windows and extrapolated linearly to all the grid's windows (one hog call per window, so the
cost is linear). The reference uses hard orientation binning (scikit-image has no
interpolation), so the heat maps are compared with a detector of ``interpolate=False`` and the
same weights: equal up to the window-border gradients, which scikit-image zeroes and the dense
map takes from the neighbouring pixels. Asserted: equal within 1e-4 on every timed window whose
two-pixel frame is blank, and correlation > 0.95 over all timed windows (a stroke crossing the
frame changes a border cell, which scikit-image then describes from zeroed gradients).
Extra fields: ``detect_seconds`` (heat map + NMS + context re-scoring of a CSVM),
``heatmap_interpolated_seconds``, ``windows``, ``timed_windows``, ``max_abs_difference``.

``window_descriptors_800x600``: the descriptors of 60 windows at each of a CSVM's three levels
(what joint training computes for every image's negatives, and detection for its proposals)
as recognition computes them, every window's cells gathered from the votes' running row sums,
(their one pass over the votes included) against pooling each window's cells from its slice of the votes (training's way, the shipped
checkpoints' sums: :func:`linknet.vision.joints.window_pooling`); asserted within 2e-5, and the
pooled ones equal to the bit to gathering every window's pixels by index first.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import torch
from PIL import Image, ImageDraw
from skimage.feature import hog

from linknet.vision.features import blocks_from_votes
from linknet.vision.joints import _ROW_SUMS, JointDetector, window_pooling


def drawing(seed: int = 0, width: int = 800, height: int = 600) -> np.ndarray:
    """A linkage-like figure: bars, pin rings, hatching and a line of text-like boxes."""
    rng = np.random.default_rng(seed)
    im = Image.new("L", (width, height), 255)
    d = ImageDraw.Draw(im)
    pts = rng.uniform([80, 80], [width - 80, height - 80], (7, 2))
    for i in range(6):
        d.line([tuple(pts[i]), tuple(pts[i + 1])], fill=0, width=4)
    for x, y in pts:
        d.ellipse([x - 8, y - 8, x + 8, y + 8], fill=255, outline=0, width=3)
    for k in range(12):
        d.line([(100 + 8 * k, 560), (110 + 8 * k, 548)], fill=0, width=2)
        d.rectangle([500 + 14 * k, 40, 510 + 14 * k, 54], outline=40)
    return np.asarray(im, np.float32) / 255


def _best(fn, repeats: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _gathered_descriptors(det: JointDetector, votes: torch.Tensor, centres: torch.Tensor, level: int) -> torch.Tensor:
    """The reference: every window's pixels gathered from the votes by index, then pooled."""
    g = det.geometries[level]
    offsets = torch.arange(g.window)
    rows = (centres[:, 1] + det.pad - g.half)[:, None, None] + offsets[None, :, None]
    cols = (centres[:, 0] + det.pad - g.half)[:, None, None] + offsets[None, None, :]
    patches = votes[0].permute(1, 2, 0)[rows, cols].permute(0, 3, 1, 2)  # (N, bins, w, w)
    return blocks_from_votes(patches, g.cell, det.block).permute(0, 2, 3, 1).reshape(len(centres), -1)


def _window_descriptors(det: JointDetector, grey: np.ndarray, repeats: int) -> dict:
    """``JointDetector.descriptors_at`` for 60 windows (a training image's random negatives) at
    each of a CSVM's levels from the row sums, against pooling each window from its slice."""
    height, width = grey.shape
    votes = det.votes(grey)
    g = torch.Generator().manual_seed(2)
    centres = torch.stack([torch.randint(0, width, (60,), generator=g), torch.randint(0, height, (60,), generator=g)], 1)
    levels = range(len(det.geometries))

    def pooled():
        with window_pooling():
            return [det.descriptors_at(votes, centres, k) for k in levels]

    for level, reference in zip(levels, pooled()):
        assert torch.equal(reference, _gathered_descriptors(det, votes, centres, level))
        assert (det.descriptors_at(votes, centres, level) - reference).abs().max() < 2e-5
    def gathered():  # the row sums computed afresh, as once per image
        _ROW_SUMS.clear()
        return [det.descriptors_at(votes, centres, k) for k in levels]

    return {"seconds": _best(gathered, repeats), "reference_seconds": _best(pooled, repeats), "windows": len(centres), "levels": len(levels)}


def run(quick: bool = False) -> dict:
    grey = drawing()
    height, width = grey.shape
    generator = torch.Generator().manual_seed(0)
    weight = torch.randn(3, 1764, generator=generator) * 0.05
    bias = torch.tensor([-0.5, -0.5, -0.5])

    def detector(interpolate: bool, method: str = "svm") -> JointDetector:
        det = JointDetector(method, stride=4, interpolate=interpolate)
        det.weight.copy_(weight[: det.weight.shape[0]])
        det.bias.copy_(bias[: det.bias.shape[0]])
        return det

    repeats = 2 if quick else 5
    hard = detector(False)
    seconds = _best(lambda: hard.heatmap(grey), repeats)
    interpolated = detector(True)
    interpolated_seconds = _best(lambda: interpolated.heatmap(grey), repeats)
    csvm = detector(True, "csvm")
    detect_seconds = _best(lambda: csvm.detect(grey), repeats)

    # The reference on a random subsample of the stride-4 grid's windows.
    heat = hard.heatmap(grey)
    padded = hard.padded(grey)[0, 0].numpy().astype(np.float64)
    rows = np.arange(0, height, 4)
    cols = np.arange(0, width, 4)
    windows = len(rows) * len(cols)
    timed = 60 if quick else 300
    rng = np.random.default_rng(1)
    ys, xs = rng.choice(rows, timed), rng.choice(cols, timed)
    w0, b0 = weight[0].numpy().astype(np.float64), float(bias[0])
    reference = np.empty(timed)
    blank_border = np.empty(timed, dtype=bool)
    t = time.perf_counter()
    for k, (y, x) in enumerate(zip(ys, xs)):
        top, left = y + hard.pad - 32, x + hard.pad - 32
        window = padded[top:top + 64, left:left + 64]
        features = hog(window, orientations=9, pixels_per_cell=(8, 8), cells_per_block=(2, 2),
                       block_norm="L2-Hys", feature_vector=True)
        reference[k] = features @ w0 + b0
    reference_seconds = (time.perf_counter() - t) / timed * windows
    for k, (y, x) in enumerate(zip(ys, xs)):
        # Blank (white) two-pixel frame: the border gradients are zero in both implementations.
        top, left = y + hard.pad - 33, x + hard.pad - 33
        frame = padded[top:top + 66, left:left + 66].copy()
        frame[3:-3, 3:-3] = 1.0
        blank_border[k] = bool((frame == 1.0).all())
    difference = np.abs(heat[ys, xs] - reference)
    correlation = float(np.corrcoef(heat[ys, xs], reference)[0, 1])
    assert blank_border.sum() >= timed // 4 and difference[blank_border].max() < 1e-4, difference[blank_border]
    assert correlation > 0.95, correlation
    descriptors = _window_descriptors(csvm, grey, repeats)
    return {"window_descriptors_800x600": descriptors, "joint_detection_800x600": {
        "seconds": seconds, "reference_seconds": reference_seconds,
        "heatmap_interpolated_seconds": interpolated_seconds, "detect_seconds": detect_seconds,
        "windows": windows, "timed_windows": timed,
        "max_abs_difference_blank_border": float(difference[blank_border].max()),
        "max_abs_difference": float(difference.max()), "heat_range": float(heat.max() - heat.min()),
        "correlation": correlation}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats, as bench/run.py --quick")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    print(json.dumps(run(quick=args.quick)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
