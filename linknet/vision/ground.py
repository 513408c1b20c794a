"""Ground symbols at the candidate joints: how likely each pin is a pivot fixed to the frame.

Figures mark the pivots on the frame with a symbol drawn at the pin: hatching under a wall line,
a triangle, a filled square, a bracket. Which pins carry one decides which link is the frame, and
a false joint in the middle of a bar carries none. The ground detector reads the joint
detector's kind of HOG descriptors (section 5.1) of three windows centred on a candidate joint
(the joint window and 2x and 3x it: the symbol hangs off the pin), and an L2-regularised
logistic classifier on their concatenation scores each candidate. A Platt map fitted on
out-of-fold scores of the training images' stacked detections (the candidates the search meets,
false joints among them) turns a score into the probability that the candidate is a true ground
pivot.

The exact search adds each chosen pivot's log-odds to a hypothesis' log posterior, and picks the
pivots of every hypothesis by them (:mod:`linknet.structure.exact`); NSGA-II (the paper's
search) does not read them.

The settings were chosen on the training subsets only, leaving one family (sketcher) out at a
time (``bench/study_ground.py``): ground AP 0.78 / 0.94 (textbook / sketch) with the joint window
and 2x it, 0.80 / 0.95 with 3x as well; the penalty ``l2`` 0.01 of 0.001-0.1 (0.001: 0.79 / 0.95).
"""

from __future__ import annotations

import numpy as np
import torch

from linknet.calibration import Platt, expected_calibration_error
from linknet.evaluation.metrics import MATCH_FRACTION, average_precision, match_radius
from linknet.vision.joints import JointDetector, fit_logistic

#: the context windows, in joint windows, read around each candidate (with the joint window)
GROUND_SCALES = (2.0, 3.0)
#: the logistic classifier's L2 penalty
GROUND_L2 = 0.01


class GroundDetector:
    """Scores candidate joints as ground pivots: ``weight (D,)`` and ``bias`` of the logistic
    classifier on the descriptors of :meth:`describe`, and ``platt`` its out-of-fold
    calibration (None: uncalibrated, a probability of 1/2 everywhere). ``training``: what the fit
    measured (samples, out-of-fold AP and calibration error)."""

    def __init__(self, weight=None, bias: float = 0.0, platt: Platt | None = None,
                 scales: tuple[float, ...] = GROUND_SCALES, window: int = 64, cell: int = 8):
        self.scales = tuple(float(s) for s in scales)
        self.window, self.cell = int(window), int(cell)
        # the HOG windows of a CSVM joint detector with these context scales (its weights unused)
        self.features = JointDetector("csvm", window=self.window, cell=self.cell, context_scales=self.scales)
        dim = self.features.dim * len(self.features.geometries)
        self.weight = torch.zeros(dim) if weight is None else torch.as_tensor(weight, dtype=torch.float32).reshape(-1)
        if len(self.weight) != dim:
            raise ValueError(f"ground weights of length {len(self.weight)}, expected {dim}")
        self.bias = float(bias)
        self.platt = platt
        self.training: dict = {}

    @torch.no_grad()
    def describe(self, grey: np.ndarray, xy: np.ndarray) -> torch.Tensor:
        """The descriptors of the windows at the joints ``xy`` ``(K, 2)`` (pixel centres at
        ``+ 0.5``, as the joint detector reports them): ``(K, D)``."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        h, w = grey.shape
        centres = torch.as_tensor(np.clip(np.round(xy + 0.5), 0, [w - 1, h - 1]), dtype=torch.long)
        votes = self.features.votes(grey)
        return torch.cat([self.features.descriptors_at(votes, centres, k)
                          for k in range(len(self.features.geometries))], 1)

    def score(self, grey: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """The classifier's log-odds score of each joint ``(K,)``."""
        if len(np.reshape(xy, (-1, 2))) == 0:
            return np.zeros(0)
        return (self.describe(grey, xy) @ self.weight + self.bias).double().numpy()

    def probability(self, grey: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """The calibrated probability that each joint is a true ground pivot ``(K,)``."""
        s = self.score(grey, xy)
        return (self.platt or Platt())(s)

    def to_state(self) -> dict:
        return {"weight": self.weight.clone(), "bias": self.bias, "scales": list(self.scales),
                "window": self.window, "cell": self.cell,
                "platt": None if self.platt is None else self.platt.to_state(),
                "training": {k: float(v) for k, v in self.training.items()}}

    @classmethod
    def from_state(cls, state: dict) -> "GroundDetector":
        platt = state.get("platt")
        det = cls(state["weight"], float(state["bias"]), None if platt is None else Platt.from_state(platt),
                  tuple(state["scales"]), int(state["window"]), int(state["cell"]))
        det.training = dict(state.get("training", {}))
        return det


def ground_points(label, xy: np.ndarray, match_fraction: float = MATCH_FRACTION) -> tuple[np.ndarray, np.ndarray]:
    """The points one image's ground samples are read at: its detections ``xy`` (out-of-fold
    ones, as the search meets them) and the true joints no detection matched, ``(K, 2)``; and
    whether each lies within the match radius of a true ground pivot ``(K,)``."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    truth = np.asarray(label.linkage.joints, np.float64).reshape(-1, 2)
    radius = match_radius(label.width, label.height, match_fraction)
    if len(truth) and len(xy):
        missed = np.linalg.norm(truth[:, None] - xy[None], axis=2).min(axis=1) > radius
        xy = np.concatenate([xy, truth[missed]])
    elif len(truth):
        xy = truth
    pivots = truth[list(label.linkage.ground)]
    y = (np.linalg.norm(xy[:, None] - pivots[None], axis=2).min(axis=1) <= radius if len(pivots) and len(xy)
         else np.zeros(len(xy), bool))
    return xy, y


def ground_samples(detector: GroundDetector, images: list[np.ndarray], labels: list, detections: list,
                   match_fraction: float = MATCH_FRACTION) -> tuple[list[torch.Tensor], list[np.ndarray]]:
    """Per image, the descriptors and truth of the points of :func:`ground_points`."""
    xs, ys = [], []
    for grey, label, (xy, _) in zip(images, labels, detections):
        xy, y = ground_points(label, xy, match_fraction)
        xs.append(detector.describe(grey, xy))
        ys.append(y)
    return xs, ys


def train_ground_detector(images: list[np.ndarray], labels: list, detections: list, fold: np.ndarray | None,
                          l2: float = GROUND_L2, scales: tuple[float, ...] = GROUND_SCALES,
                          iterations: int = 200) -> GroundDetector | None:
    """The ground detector fitted on every image's detections (:func:`ground_samples`), with
    its Platt map from out-of-fold scores (a classifier per fold of ``fold``, fitted on the
    other folds' images). None where the images hold no ground pivot or nothing else, or too
    few folds to calibrate."""
    detector = GroundDetector(scales=scales)
    xs, ys = ground_samples(detector, images, labels, detections)
    y = np.concatenate(ys) if ys else np.zeros(0, bool)
    fold = None if fold is None else np.asarray(fold)
    if not y.any() or y.all() or fold is None or len(np.unique(fold)) < 2:
        return None
    x = torch.cat(xs).float()
    which = np.concatenate([np.full(len(v), f) for v, f in zip(ys, fold)])
    target = torch.as_tensor(y, dtype=torch.float32)
    oof = np.zeros(len(y))
    for f in np.unique(fold):
        inside = torch.as_tensor(which == f)
        w, b = fit_logistic(x[~inside], target[~inside], l2, iterations)
        oof[which == f] = (x[inside] @ w + b).double().numpy()
    try:
        platt = Platt.fit(oof, y)
    except ValueError:
        return None
    w, b = fit_logistic(x, target, l2, iterations)
    detector.weight, detector.bias, detector.platt = w.float(), float(b), platt
    detector.training = {"samples": len(y), "ground_samples": int(y.sum()),
                         "oof_ap": average_precision(oof, y, int(y.sum())),
                         "oof_ece": expected_calibration_error(platt(oof), y)}
    return detector
