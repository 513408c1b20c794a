"""Calibrated probabilities of the detectors' confidences (Platt scaling), and how good they are.

A detector's confidence is an SVM distance on its own scale; the structure search needs the
probability that a candidate is true. :class:`Platt` maps a confidence ``s`` to
``sigmoid(a s + b)``, fitted by maximum likelihood on out-of-fold detections of the training
images with Platt's smoothed targets (``(n+ + 1) / (n+ + 2)`` and ``1 / (n- + 2)``), so that a
score never seen with a false (true) candidate still gets a probability below one (above zero).
:class:`Calibration` holds one map per detector (joints, bodies) and goes into the checkpoint.

``reliability`` and ``expected_calibration_error`` measure a calibration on held-out data (the
reliability diagrams of train.py's TensorBoard log and of the evaluation report).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import expit, log_expit

# probabilities are kept inside [EPS, 1 - EPS] so that a log-odds is always finite
EPS = 1e-4


@dataclass(frozen=True)
class Platt:
    """``p(s) = sigmoid(a s + b)``; the identity-free default (a = 0, b = 0) is p = 1/2 everywhere."""

    a: float = 0.0
    b: float = 0.0

    def __call__(self, scores) -> np.ndarray:
        s = np.asarray(scores, np.float64)
        return np.clip(expit(self.a * s + self.b), EPS, 1 - EPS)

    def log_odds(self, scores) -> np.ndarray:
        p = self(scores)
        return np.log(p) - np.log1p(-p)

    @classmethod
    def fit(cls, scores, truth) -> "Platt":
        """Maximum-likelihood fit on confidences ``(n,)`` and their truth ``(n,)`` bool.

        Needs both classes; the slope is kept non-negative (a higher confidence never means a
        lower probability).
        """
        s = np.asarray(scores, np.float64).reshape(-1)
        y = np.asarray(truth, bool).reshape(-1)
        if len(s) != len(y):
            raise ValueError("one truth value per score")
        n_pos, n_neg = int(y.sum()), int((~y).sum())
        if n_pos == 0 or n_neg == 0:
            raise ValueError(f"calibration needs true and false detections (got {n_pos} true, {n_neg} false)")
        t = np.where(y, (n_pos + 1) / (n_pos + 2), 1 / (n_neg + 2))
        scale = max(float(np.std(s)), 1e-6)
        z = (s - s.mean()) / scale

        def loss(theta):
            u = theta[0] * z + theta[1]
            value = -np.sum(t * log_expit(u) + (1 - t) * log_expit(-u))
            r = expit(u) - t
            return value, np.array([np.sum(r * z), np.sum(r)])

        # scipy.optimize costs 0.6 s to import and only training fits: kept out of start-up
        from scipy.optimize import minimize

        res = minimize(loss, np.zeros(2), jac=True, method="L-BFGS-B", bounds=[(0.0, None), (None, None)])
        a = float(res.x[0]) / scale
        return cls(a, float(res.x[1]) - a * float(s.mean()))

    def to_state(self) -> dict:
        return {"a": float(self.a), "b": float(self.b)}

    @classmethod
    def from_state(cls, state: dict) -> "Platt":
        return cls(float(state["a"]), float(state["b"]))


@dataclass(frozen=True)
class Calibration:
    """The probability maps of one recognizer's detectors: ``joints`` (g1 + h1's confidences)
    and ``bodies`` (g2's pair confidences), with the number of out-of-fold samples each was
    fitted on and their expected calibration error there. ``pairs_given_joints``: g2's pair
    confidences mapped to the probability of a true edge *given that both joints are true*
    (fitted on the pairs of two true detections; the exact search's conditional score,
    ``optimizer.edge_evidence: conditional``), or None. ``pairs_both_true``: g2's pair
    confidences mapped to the probability that *both joints of the pair are true*, and
    ``both_true_rate`` that share among the pairs it was fitted on: together the evidence a pair's
    score gives about its joints (:meth:`joint_support`), or None (a checkpoint made before them)."""

    joints: Platt
    bodies: Platt
    stats: dict
    pairs_given_joints: Platt | None = None
    pairs_both_true: Platt | None = None
    both_true_rate: float | None = None

    def joint_support(self, pair_scores) -> np.ndarray | None:
        """``(M,)``: the log-likelihood ratio ``log P(s | both joints true) / P(s | not both)`` of
        each pair's confidence ``s`` (Bayes: the map's log-odds less the prior log-odds of its
        rate), or None without the map."""
        if self.pairs_both_true is None or self.both_true_rate is None:
            return None
        rate = float(np.clip(self.both_true_rate, EPS, 1 - EPS))
        return self.pairs_both_true.log_odds(pair_scores) - (np.log(rate) - np.log1p(-rate))

    def to_state(self) -> dict:
        given, both = self.pairs_given_joints, self.pairs_both_true
        return {"joints": self.joints.to_state(), "bodies": self.bodies.to_state(),
                "pairs_given_joints": None if given is None else given.to_state(),
                "pairs_both_true": None if both is None else both.to_state(),
                "both_true_rate": None if self.both_true_rate is None else float(self.both_true_rate),
                "stats": {k: float(v) for k, v in self.stats.items()}}

    @classmethod
    def from_state(cls, state: dict) -> "Calibration":
        given, both, rate = state.get("pairs_given_joints"), state.get("pairs_both_true"), state.get("both_true_rate")
        return cls(Platt.from_state(state["joints"]), Platt.from_state(state["bodies"]),
                   dict(state.get("stats", {})), None if given is None else Platt.from_state(given),
                   None if both is None else Platt.from_state(both), None if rate is None else float(rate))


def fit_calibration(joint_scores, joint_truth, pair_scores, pair_truth, both_true=None) -> Calibration:
    """Platt maps of both detectors from their out-of-fold confidences and truth; with
    ``both_true`` (a mask of the pairs whose two joints are true detections, where it holds both
    kinds of pair), also the map of a pair's confidence given its joints, and the map of both its
    joints being true with their share (where the mask holds both kinds)."""
    joints = Platt.fit(joint_scores, joint_truth)
    bodies = Platt.fit(pair_scores, pair_truth)
    stats = {"joint_samples": len(np.ravel(joint_scores)), "pair_samples": len(np.ravel(pair_scores)),
             "joint_ece": expected_calibration_error(joints(joint_scores), joint_truth),
             "pair_ece": expected_calibration_error(bodies(pair_scores), pair_truth)}
    given, both_map, rate = None, None, None
    if both_true is not None:
        both = np.asarray(both_true, bool).reshape(-1)
        s, t = np.ravel(pair_scores)[both], np.asarray(pair_truth, bool).reshape(-1)[both]
        if t.any() and not t.all():
            given = Platt.fit(s, t)
            stats.update(given_samples=len(s), given_ece=expected_calibration_error(given(s), t))
        if both.any() and not both.all():
            both_map, rate = Platt.fit(pair_scores, both), float(both.mean())
            stats.update(both_true_ece=expected_calibration_error(both_map(pair_scores), both))
    return Calibration(joints, bodies, stats, given, both_map, rate)


def reliability(probability, truth, bins: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per probability bin of equal width: ``(mean predicted, fraction true, count)``, each
    ``(bins,)`` (NaN where a bin is empty)."""
    p = np.asarray(probability, np.float64).reshape(-1)
    y = np.asarray(truth, bool).reshape(-1)
    which = np.minimum((p * bins).astype(np.int64), bins - 1)
    count = np.bincount(which, minlength=bins).astype(np.float64)
    with np.errstate(invalid="ignore"):
        mean_p = np.bincount(which, p, minlength=bins) / count
        frac = np.bincount(which, y.astype(np.float64), minlength=bins) / count
    return mean_p, frac, count


def expected_calibration_error(probability, truth, bins: int = 10) -> float:
    """``sum_b (n_b / n) |mean predicted_b - fraction true_b|`` over equal-width bins."""
    mean_p, frac, count = reliability(probability, truth, bins)
    ok = count > 0
    if not ok.any():
        return 0.0
    return float(np.sum(count[ok] * np.abs(mean_p[ok] - frac[ok])) / count.sum())
