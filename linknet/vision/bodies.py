"""Body detection g2 and the unused-joint filter h2 (section 5.2 of the paper).

Rigid bodies are not searched for with a window detector: every pair of candidate joints is
scored from the normalized geodesic time and distance between them (:mod:`linknet.vision.geodesic`)
and, for SVM4, the two joint confidences. The four methods of Table 1:

* ``svm4``: a soft linear SVM on ``(t_g, d_g, min confidence, max confidence)``;
* ``svm2``: the same on ``(t_g, d_g)``;
* ``svm6`` (ours, past the paper): SVM4's features plus whether the pair's minimum-time path
  passes a third candidate joint and that joint's confidence (0 when it passes none). Two joints
  of neighbouring bodies are joined by a cheap, nearly straight ink path through the joint the
  bodies share, which SVM4 cannot tell from a body of its own;
* ``svm7`` (ours): SVM6's features plus the ink of a corridor along the pair's straight segment
  (:func:`linknet.vision.geodesic.segment_ink`), through a degree-2 polynomial map (the features, their
  squares and their pairwise products) before the linear SVM: whether a long cheap path means
  one body depends on how straight it is and whether it passes a joint, an interaction no
  hyperplane in the raw features can draw;
* ``dg``: unsupervised, ``|d_g| - dg_threshold`` (a nearly straight cheapest path: connected);
* ``tg``: unsupervised, ``tg_threshold - |t_g|`` (a cheap path: connected; the paper's previous
  work).

Every score is signed so that "confidence > 0 = keep the connection" holds for all four: the
SVMs give the signed distance to their hyperplane in standardised feature space, the
unsupervised scores their distance to a fixed threshold. Connections with negative confidence
are dropped (section 5.2.2), then joints left without connections (h2,
:func:`filter_unused_joints`).

Training (section 5.2.1) is stacked: the training images are split into ``k`` folds, a joint
detector trained on ``k - 1`` folds detects joints on the remaining one, and the body SVM learns
from those realistic, out-of-fold detections. A pair is a positive example when both of its
joints match true joints (2 % of the image diagonal) that share a true edge.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields
from typing import Callable, Protocol

import numpy as np
import torch
from tqdm import tqdm

from linknet.calibration import Calibration, fit_calibration
from linknet.candidates import Candidates
from linknet.errors import LinknetError
from linknet.evaluation.metrics import (
    MATCH_FRACTION,
    average_precision,
    match_joints,
    match_radius,
    pair_truth,
    scoring_truth,
)
from linknet.registry import Registry
from linknet.vision.geodesic import geodesic_features, segment_ink
from linknet.vision.joints import fit_linear_svm
from linknet.vision.pairnet import PairVerifier, stacked_pair_verifier, training_pairs


@dataclass(frozen=True)
class BodyMethod:
    """A body detection method, as ``bodies.method`` names it.

    Args:
        name: the config name (``svm4``). label: its name in Tables 4 and 7 (``SVM4``).
        features: the pair features it scores (:func:`pair_features` columns, in order).
        quadratic: its SVM works on the degree-2 polynomial map of the standardised features.
        threshold: unsupervised: the :class:`BodyDetector` attribute holding its fixed threshold
            on its one feature (None: a supervised SVM). keep_above: the unsupervised rule keeps
            pairs whose feature lies above the threshold (else below).
        learned: one of its features is the learned pair verifier's logit
            (:mod:`linknet.vision.pairnet`), trained with it (not one of the split protocol's).
    """

    name: str
    label: str
    features: tuple[str, ...]
    quadratic: bool = False
    threshold: str | None = None
    keep_above: bool = True
    learned: bool = False

    @property
    def supervised(self) -> bool:
        return self.threshold is None

    @property
    def dimension(self) -> int:
        """Length of the SVM's weight vector (the features, or their quadratic map)."""
        f = len(self.features)
        return f + f * (f + 1) // 2 if self.quadratic else f


_SVM4 = ("geodesic_time", "geodesic_distance", "min_joint_confidence", "max_joint_confidence")
_SVM6 = _SVM4 + ("passes_joint", "passed_joint_confidence")

#: The body detection methods, by config name (``bodies.method``).
BODY_METHODS: Registry[BodyMethod] = Registry("body detection method")
BODY_METHODS.register("svm4", BodyMethod("svm4", "SVM4", _SVM4))
BODY_METHODS.register("svm2", BodyMethod("svm2", "SVM2", ("geodesic_time", "geodesic_distance")))
BODY_METHODS.register("dg", BodyMethod("dg", "|d_g|", ("geodesic_distance",), threshold="dg_threshold",
                                       keep_above=True))
BODY_METHODS.register("tg", BodyMethod("tg", "|t_g|", ("geodesic_time",), threshold="tg_threshold",
                                       keep_above=False))
BODY_METHODS.register("svm6", BodyMethod("svm6", "SVM6", _SVM6))
BODY_METHODS.register("svm7", BodyMethod("svm7", "SVM7", _SVM6 + ("segment_ink",), quadratic=True))
BODY_METHODS.register("svm8", BodyMethod("svm8", "SVM8", _SVM6 + ("segment_ink", "pair_net"), quadratic=True,
                                         learned=True))


class JointDetectorLike(Protocol):
    """Whatever ``train_joints`` returns and ``detect`` accepts (a trained g1 + h1)."""


def body_method(name: str) -> BodyMethod:
    """The registry entry of ``name``; an unknown name is an error naming ``bodies.method``."""
    return BODY_METHODS.get(name, "bodies.method")


def quadratic_map(z: torch.Tensor) -> torch.Tensor:
    """``(N, F)`` -> ``(N, F + F (F + 1) / 2)``: the features, then ``z_a z_b`` for ``a <= b``."""
    a, b = torch.triu_indices(z.shape[1], z.shape[1])
    return torch.cat([z, z[:, a] * z[:, b]], dim=1)


def svm_dimension(method: str) -> int:
    """Length of the SVM's weight vector for ``method`` (its features, or their quadratic map)."""
    return body_method(method).dimension


def _ink_options(geodesic: dict) -> dict:
    """The settings of :func:`segment_ink` among the geodesic ones (the same cost image)."""
    return {k: v for k, v in geodesic.items() if k in ("intensity_floor", "paper_white")}


def all_pairs(num_joints: int) -> np.ndarray:
    """Every pair ``(i, j)``, ``i < j``, of ``num_joints`` joints in row-major order, ``(P, 2)``."""
    i, j = np.triu_indices(num_joints, 1)
    return np.stack([i, j], 1).astype(np.int64)


def pair_features(time: np.ndarray, distance: np.ndarray, joint_confidence: np.ndarray,
                  method: str, through: np.ndarray | None = None,
                  segment: np.ndarray | None = None, pair_net: np.ndarray | None = None) -> np.ndarray:
    """Body features of every pair of joints (the order of :func:`all_pairs`).

    Args:
        time: ``(K, K)`` normalized geodesic time. distance: ``(K, K)`` normalized geodesic
            distance (:func:`linknet.vision.geodesic.geodesic_features`).
        joint_confidence: ``(K,)`` the joint detector's confidences.
        method: ``svm4`` (t_g, d_g, min conf, max conf), ``svm2`` (t_g, d_g), ``dg`` (d_g),
            ``tg`` (t_g), ``svm6`` (SVM4's, passes a joint, the strongest passed joint's
            confidence) or ``svm7`` (SVM6's and the segment's ink).
        through: ``(K, K, K)`` which joints each pair's path passes (``svm6``, ``svm7``; the
            third output of ``geodesic_features(..., through=True)``).
        segment: ``(K, K)`` the ink of a corridor along each pair's straight segment (``svm7``,
            ``svm8``; :func:`linknet.vision.geodesic.segment_ink`).
        pair_net: ``(K, K)`` the pair verifier's logit of each pair (``svm8``;
            :meth:`linknet.vision.pairnet.PairVerifier.matrix`).

    Returns:
        ``(P, F)`` float64, ``P = K (K - 1) / 2``, ``F`` = 4, 2, 1, 1, 6, 7, 8 (the raw features;
        the quadratic map of ``svm7`` and ``svm8`` is applied by :class:`BodyDetector`).
    """
    features = body_method(method).features
    conf = np.asarray(joint_confidence, np.float64).reshape(-1)
    k = len(conf)
    if np.shape(time) != (k, k) or np.shape(distance) != (k, k):
        raise ValueError(f"time and distance must be ({k}, {k}) for {k} joint confidences")
    i, j = all_pairs(k).T
    t, d = np.asarray(time, np.float64)[i, j], np.asarray(distance, np.float64)[i, j]
    columns = {"geodesic_time": t, "geodesic_distance": d}
    if "min_joint_confidence" in features:
        columns["min_joint_confidence"] = np.minimum(conf[i], conf[j])
        columns["max_joint_confidence"] = np.maximum(conf[i], conf[j])
    if "passes_joint" in features:
        if through is None or np.shape(through) != (k, k, k):
            raise ValueError(f"{method} needs the ({k}, {k}, {k}) passed-joint array of geodesic_features")
        passed = np.asarray(through, bool)[i, j]  # (P, K)
        any_passed = passed.any(axis=1)
        columns["passes_joint"] = any_passed.astype(np.float64)
        columns["passed_joint_confidence"] = np.where(
            any_passed, np.where(passed, conf[None, :], -np.inf).max(axis=1), 0.0)
    if "segment_ink" in features:
        if segment is None or np.shape(segment) != (k, k):
            raise ValueError(f"{method} needs the ({k}, {k}) segment ink of segment_ink")
        columns["segment_ink"] = np.asarray(segment, np.float64)[i, j]
    if "pair_net" in features:
        if pair_net is None or np.shape(pair_net) != (k, k):
            raise ValueError(f"{method} needs the ({k}, {k}) logits of the pair verifier")
        columns["pair_net"] = np.asarray(pair_net, np.float64)[i, j]
    return np.stack([columns[f] for f in features], 1) if k > 1 else np.zeros((0, len(features)))


def positive_connections(joints, joint_confidence, pairs, pair_confidence) -> Candidates:
    """g2's decision (section 5.2.2): the pairs with positive confidence; every joint is kept."""
    pair_confidence = np.asarray(pair_confidence, np.float64).reshape(-1)
    keep = pair_confidence > 0
    return Candidates(joints, joint_confidence, np.asarray(pairs, np.int64).reshape(-1, 2)[keep],
                      pair_confidence[keep])


def filter_unused_joints(candidates: Candidates) -> Candidates:
    """h2: drop the joints left with no connection (section 5.2.2), re-indexing the edges."""
    used = np.zeros(candidates.num_joints, bool)
    used[candidates.edges.reshape(-1)] = True
    return candidates.subset(np.nonzero(used)[0])


class BodyDetector:
    """The body detector g2: scores every pair of candidate joints.

    Args:
        method: a name of :data:`BODY_METHODS`.
        weight: hyperplane normal in standardised feature space (SVMs only), ``(F,)``, or for
            the quadratic methods in the space of :func:`quadratic_map`.
        bias: the hyperplane offset (SVMs only).
        mean, std: ``(F,)`` the feature standardisation learned on the training pairs.
        dg_threshold, tg_threshold: the fixed thresholds of the unsupervised scores.
        geodesic: keyword arguments of :func:`~linknet.vision.geodesic.geodesic_features`
            (``scale``, ``intensity_floor``, ``paper_white``).
        verifier: the learned pair verifier whose logit is a feature (``svm8``), else None.

    ``training`` holds, after :func:`train_body_detector`, the statistics and out-of-fold joint
    detections of stacked training (not saved in the state).
    """

    def __init__(self, method: str = "svm4", weight=None, bias=0.0, mean=None, std=None,
                 dg_threshold: float = 0.95, tg_threshold: float = 0.25, geodesic: dict | None = None,
                 verifier: PairVerifier | None = None):
        entry = body_method(method)
        f, n = len(entry.features), entry.dimension
        self.method, self.entry = method, entry
        self.weight = torch.as_tensor(np.zeros(n) if weight is None else weight, dtype=torch.float64).reshape(n)
        self.bias = torch.as_tensor(bias, dtype=torch.float64).reshape(())
        self.mean = torch.as_tensor(np.zeros(f) if mean is None else mean, dtype=torch.float64).reshape(f)
        self.std = torch.as_tensor(np.ones(f) if std is None else std, dtype=torch.float64).reshape(f)
        self.dg_threshold, self.tg_threshold = float(dg_threshold), float(tg_threshold)
        self.geodesic = dict(geodesic or {})
        self.verifier = verifier
        self.training: dict = {}
        if entry.supervised and weight is not None and float(self.weight.norm()) == 0:
            raise ValueError("an SVM body detector needs a non-zero weight vector")

    def confidence(self, features: np.ndarray) -> np.ndarray:
        """Signed confidence of pairs from their features ``(P, F)`` -> ``(P,)`` (> 0: keep)."""
        x = torch.as_tensor(np.asarray(features, np.float64)).reshape(-1, len(self.mean))
        if not self.entry.supervised:
            threshold = getattr(self, self.entry.threshold)
            return (x[:, 0] - threshold if self.entry.keep_above else threshold - x[:, 0]).numpy()
        norm = self.weight.norm()
        if float(norm) == 0:
            raise ValueError(f"this {self.method} body detector is untrained (zero weights)")
        z = (x - self.mean) / self.std
        if self.entry.quadratic:
            z = quadratic_map(z)
        return ((z @ self.weight + self.bias) / norm).numpy()

    def segment_features(self, grey: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """What the method reads along each pair's straight segment, ``(K, K)`` each: the
        segment's ink (:func:`~linknet.vision.geodesic.segment_ink`) and the pair verifier's
        logits, each None where the method does not read it."""
        segment = verified = None
        if "segment_ink" in self.entry.features:
            segment = segment_ink(grey, joints, **_ink_options(self.geodesic))
        if "pair_net" in self.entry.features:
            if self.verifier is None:
                raise ValueError(f"this {self.method} body detector has no pair verifier")
            verified = self.verifier.matrix(grey, joints)
        return segment, verified

    def score_pairs(self, grey: np.ndarray, joints: np.ndarray, joint_confidence: np.ndarray,
                    features: tuple[np.ndarray, ...] | None = None,
                    segment_features: tuple[np.ndarray | None, np.ndarray | None] | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Every pair of candidate joints with its confidence (the PR curves of Figures 16, 19).

        Args:
            grey: ``(H, W)`` grey image in [0, 1], 0 = ink.
            joints: ``(K, 2)`` candidate joints ``(x, y)``; joint_confidence: ``(K,)``.
            features: precomputed ``(time, distance, through)`` of these joints (a cache, see
                :func:`cached_geodesic_features`), else computed.
            segment_features: precomputed :meth:`segment_features` of these joints, else computed.

        Returns:
            ``(pairs (P, 2), confidence (P,))``, all ``P = K (K - 1) / 2`` pairs ``i < j``.
        """
        conf = np.asarray(joint_confidence, np.float64).reshape(-1)
        joints = np.asarray(joints, np.float64).reshape(-1, 2)
        if len(joints) != len(conf):
            raise ValueError("one confidence per joint")
        if len(joints) < 2:
            return np.zeros((0, 2), np.int64), np.zeros(0)
        if features is None:
            features = geodesic_features(grey, joints, through=True, **self.geodesic)
        time, distance, through = features
        segment, verified = segment_features or self.segment_features(grey, joints)
        return all_pairs(len(joints)), self.confidence(pair_features(time, distance, conf, self.method,
                                                                     through, segment, verified))

    def score(self, grey: np.ndarray, joints: np.ndarray, joint_confidence: np.ndarray,
              features: tuple[np.ndarray, np.ndarray] | None = None) -> Candidates:
        """g2: the candidates with the connections of positive confidence (all joints kept).

        Follow with :func:`filter_unused_joints` (h2).
        """
        pairs, conf = self.score_pairs(grey, joints, joint_confidence, features)
        return positive_connections(joints, joint_confidence, pairs, conf)

    def to_state(self) -> dict:
        """Plain tensors and numbers (``torch.load(weights_only=True)`` safe); ``verifier`` only
        where there is one (a detector without keeps the state it had before it)."""
        state = {"method": self.method, "weight": self.weight.clone(), "bias": self.bias.clone(),
                 "mean": self.mean.clone(), "std": self.std.clone(),
                 "dg_threshold": self.dg_threshold, "tg_threshold": self.tg_threshold,
                 "geodesic": dict(self.geodesic)}
        if self.verifier is not None:
            state["verifier"] = self.verifier.to_state()
        return state

    @classmethod
    def from_state(cls, state: dict) -> "BodyDetector":
        keys = {"method", "weight", "bias", "mean", "std", "dg_threshold", "tg_threshold", "geodesic"}
        missing = keys - set(state)
        if missing:
            raise KeyError(f"body detector state lacks {', '.join(sorted(missing))}")
        verifier = PairVerifier.from_state(state["verifier"]) if state.get("verifier") else None
        if body_method(state["method"]).learned and verifier is None:
            raise KeyError(f"a {state['method']} body detector state lacks its verifier")
        return cls(state["method"], state["weight"], state["bias"], state["mean"], state["std"],
                   state["dg_threshold"], state["tg_threshold"], state["geodesic"], verifier)


# --------------------------------------------------------------------------- training data


def _training_truth(pairs: np.ndarray, joints: np.ndarray, joint_confidence: np.ndarray, label,
                    match_fraction: float = MATCH_FRACTION) -> tuple[np.ndarray, np.ndarray]:
    """The training labels of detected pairs: joints matched to the label's (within
    ``match_fraction`` of the image diagonal, :func:`linknet.evaluation.metrics.match_joints`), then
    :func:`linknet.evaluation.metrics.pair_truth` on every true edge. ``(is_true, scored)``."""
    truth = scoring_truth(label)
    radius = match_radius(label.width, label.height, match_fraction)
    match = match_joints(joints, joint_confidence, truth.linkage.joints, radius, truth.ignore_xy)
    return pair_truth(pairs, match.pred_to_true, truth.linkage.edges)


def _feature_key(grey: np.ndarray, joints: np.ndarray, geodesic: dict) -> str:
    h = hashlib.sha1()
    h.update(np.ascontiguousarray(grey, np.float32).tobytes())
    h.update(str(grey.shape).encode())
    h.update(np.ascontiguousarray(joints, np.float64).tobytes())
    h.update(repr(sorted(geodesic.items())).encode())
    return h.hexdigest()


def cached_geodesic_features(grey: np.ndarray, joints: np.ndarray, geodesic: dict,
                             cache: dict | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``geodesic_features(..., through=True)`` memoised in ``cache`` by image, joints and settings:
    ``(time, distance, through)``."""
    if cache is None:
        return geodesic_features(grey, joints, through=True, **geodesic)
    key = _feature_key(grey, joints, geodesic)
    if key not in cache:
        cache[key] = geodesic_features(grey, joints, through=True, **geodesic)
    return cache[key]


def fold_assignment(n: int, folds: int, seed: int = 0, groups: list | None = None) -> np.ndarray:
    """``(n,)`` the fold of each of ``n`` images: at random into ``folds`` near-equal folds, or,
    with ``groups`` (one key per image, e.g. each label's subset) of at least two distinct keys,
    whole groups at random into at most ``folds`` folds (no group in two)."""
    rng = np.random.default_rng(seed)
    keys = sorted(set(groups), key=str) if groups is not None else []
    if len(keys) < 2:
        fold = np.empty(n, np.int64)
        for f, part in enumerate(np.array_split(rng.permutation(n), min(int(folds), n))):
            fold[part] = f
        return fold
    group_fold = {}
    for f, part in enumerate(np.array_split(rng.permutation(len(keys)), min(int(folds), len(keys)))):
        group_fold.update({keys[g]: f for g in part})
    return np.array([group_fold[g] for g in groups], np.int64)


def stacked_joint_detections(images: list[np.ndarray], labels: list,
                             train_joints: Callable[[list[np.ndarray], list], JointDetectorLike],
                             detect: Callable[[JointDetectorLike, np.ndarray], tuple[np.ndarray, np.ndarray]],
                             folds: int = 5, seed: int = 0, progress: bool = False, groups: list | None = None
                             ) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """Out-of-fold joint detections for every training image (Figure 8).

    The images are split at random into ``folds`` near-equal folds (or of whole ``groups``,
    :func:`fold_assignment`); for each fold a joint detector is trained on the other folds and
    detects the joints of this fold's images.

    Returns:
        ``(detections, fold)``: per image ``(xy (K, 2), confidence (K,))``, and ``(N,)`` the fold
        of each image.
    """
    n = len(images)
    if len(labels) != n:
        raise ValueError("one label per image")
    if n < 2 or folds < 2:
        raise LinknetError(f"stacked training needs at least 2 images and 2 folds (got {n} images, "
                           f"{folds} folds)", "bodies.folds")
    fold = fold_assignment(n, folds, seed, groups)
    detections = []
    for grey, detector in zip(images, out_of_fold_detectors(images, labels, train_joints, fold, progress)):
        xy, conf = detect(detector, grey)
        detections.append((np.asarray(xy, np.float64).reshape(-1, 2), np.asarray(conf, np.float64).reshape(-1)))
    return detections, fold


def out_of_fold_detectors(images: list[np.ndarray], labels: list,
                          train_joints: Callable[[list[np.ndarray], list], JointDetectorLike], fold: np.ndarray,
                          progress: bool = False) -> list:
    """Per image, the joint detector ``train_joints`` trained on the images of the other folds
    (``fold``: ``(N,)`` the fold of each image; one detector a fold, trained in fold order)."""
    detectors: list = [None] * len(images)
    for f in tqdm(range(int(fold.max()) + 1), desc="stacked joint detectors", unit="fold", disable=not progress):
        train = np.nonzero(fold != f)[0]
        detector = train_joints([images[i] for i in train], [labels[i] for i in train])
        for i in np.nonzero(fold == f)[0]:
            detectors[i] = detector
    return detectors


@dataclass
class PairSamples:
    """Body training data of a set of images: per image, the detections and their pair features."""

    time: list[np.ndarray]          # (K, K) each
    distance: list[np.ndarray]      # (K, K) each
    through: list[np.ndarray]       # (K, K, K) each
    segment: list[np.ndarray]       # (K, K) each
    joints: list[np.ndarray]        # (K, 2) each
    joint_confidence: list[np.ndarray]  # (K,) each
    is_true: list[np.ndarray]       # (P,) each
    scored: list[np.ndarray]        # (P,) each
    pair_net: list                  # (K, K) each: the verifier's out-of-fold logits (None: none)

    def features(self, method: str) -> tuple[np.ndarray, np.ndarray]:
        """Stacked features ``(N, F)`` and labels ``(N,)`` in {-1, +1} of the scored pairs."""
        xs = [pair_features(t, d, c, method, p, g, v)[s] for t, d, p, g, c, s, v in
              zip(self.time, self.distance, self.through, self.segment, self.joint_confidence, self.scored,
                  self.pair_net)]
        ys = [np.where(y[s], 1.0, -1.0) for y, s in zip(self.is_true, self.scored)]
        f = len(body_method(method).features)
        return (np.concatenate(xs) if xs else np.zeros((0, f))), (np.concatenate(ys) if ys else np.zeros(0))


def pair_samples(images: list[np.ndarray], labels: list, detections: list, geodesic: dict | None = None,
                 cache: dict | None = None, match_fraction: float = MATCH_FRACTION, progress: bool = False,
                 pair_net: list | None = None) -> PairSamples:
    """Geodesic features and truth of every pair of the given detections, image by image
    (``pair_net``: the verifier's ``(K, K)`` logits of each image's detections, or None)."""
    geodesic = dict(geodesic or {})
    out = PairSamples([], [], [], [], [], [], [], [], list(pair_net) if pair_net is not None else [None] * len(images))
    items = zip(images, labels, detections)
    if progress:
        items = tqdm(items, total=len(images), desc="geodesic features", unit="image")
    for grey, label, (xy, conf) in items:
        time, distance, through = cached_geodesic_features(grey, xy, geodesic, cache)
        segment = segment_ink(grey, xy, **_ink_options(geodesic))
        is_true, scored = _training_truth(all_pairs(len(xy)), xy, conf, label, match_fraction)
        for lst, v in zip((out.time, out.distance, out.through, out.segment, out.joints,
                           out.joint_confidence, out.is_true, out.scored),
                          (time, distance, through, segment, xy, conf, is_true, scored)):
            lst.append(v)
    return out


def fit_body_detector(samples: PairSamples, method: str, svm_c: float = 1.0, balanced: bool = True,
                      iterations: int = 200, dg_threshold: float = 0.95, tg_threshold: float = 0.25,
                      geodesic: dict | None = None) -> tuple[BodyDetector, dict]:
    """Fit the body SVM (or set up an unsupervised score) on pair samples.

    The SVM is :func:`linknet.vision.joints.fit_linear_svm` (squared hinge + L2, L-BFGS) on standardised
    features. True connections are a few percent of all pairs; with ``balanced`` each positive
    is counted ``round(negatives / positives)`` times, so both classes weigh the same in the
    loss and the zero threshold keeps most true connections (the optimizer can only find
    edges that survive g2).

    Returns:
        ``(detector, stats)`` with the pair counts and the SVM's objective per evaluation.
    """
    entry = body_method(method)
    x, y = samples.features(method)
    stats = {"pairs": int(len(y)), "true_pairs": int((y > 0).sum()), "losses": []}
    if not entry.supervised:
        return BodyDetector(method, dg_threshold=dg_threshold, tg_threshold=tg_threshold, geodesic=geodesic), stats
    if stats["true_pairs"] == 0 or stats["true_pairs"] == len(y):
        raise LinknetError(f"body training needs true and false connections among the detected pairs "
                           f"(got {stats['true_pairs']} true of {len(y)})", "bodies")
    w, b, mean, std, svm_stats = fit_pair_svm(x, y, entry.quadratic, svm_c, balanced, iterations)
    stats.update(svm_stats)
    return BodyDetector(method, w, b, mean, std, dg_threshold, tg_threshold, geodesic), stats


def fit_pair_svm(x: np.ndarray, y: np.ndarray, quadratic: bool = False, svm_c: float = 1.0, balanced: bool = True,
                 iterations: int = 200) -> tuple[torch.Tensor, torch.Tensor, np.ndarray, np.ndarray, dict]:
    """The body SVM on pair features ``x (N, F)``, labels ``y (N,)`` in {-1, +1}: standardised
    features (then :func:`quadratic_map` where ``quadratic``), positives repeated to balance the
    classes where ``balanced``, :func:`linknet.vision.joints.fit_linear_svm`.

    Returns:
        ``(w, b, mean (F,), std (F,), stats)``: the hyperplane in standardised (mapped) space,
        the standardisation, and ``losses`` (and ``positive_weight`` where balanced).
    """
    stats: dict = {}
    mean, std = x.mean(axis=0), x.std(axis=0)
    std = np.where(std > 1e-12, std, 1.0)
    z = (x - mean) / std
    if quadratic:
        z = quadratic_map(torch.from_numpy(z)).numpy()
    if balanced:
        repeat = max(int(round((y < 0).sum() / (y > 0).sum())), 1)
        z = np.concatenate([z] + [z[y > 0]] * (repeat - 1))
        y = np.concatenate([y] + [y[y > 0]] * (repeat - 1))
        stats["positive_weight"] = repeat
    w, b, losses = fit_linear_svm(torch.from_numpy(z), torch.from_numpy(y), svm_c, iterations)
    stats["losses"] = losses
    return w, b, mean, std, stats


def train_body_detector(images: list[np.ndarray], labels: list,
                        train_joints: Callable[[list[np.ndarray], list], JointDetectorLike] | None = None,
                        detect: Callable[[JointDetectorLike, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
                        method: str = "svm4", folds: int = 5, seed: int = 0, svm_c: float = 1.0,
                        progress: bool = False, *, detections: list | None = None, balanced: bool = True,
                        dg_threshold: float = 0.95, tg_threshold: float = 0.25,
                        geodesic: dict | None = None, cache: dict | None = None,
                        match_fraction: float = MATCH_FRACTION, svm_iterations: int = 200,
                        fold: np.ndarray | None = None, verifier: PairVerifier | None = None,
                        pair_net: list | None = None, calibration_fold: np.ndarray | None = None) -> BodyDetector:
    """Stacked training of the body detector (section 5.2.1).

    1. Out-of-fold joint detections of every image (:func:`stacked_joint_detections`), unless
       ``detections`` are given (e.g. another method's ``detector.training["detections"]``).
    2. Geodesic features and truth of every detected pair (:func:`pair_samples`; ``cache``
       memoises the features across calls).
    3. The SVM on those pairs (:func:`fit_body_detector`).
    4. Where the fold of each image is known (``fold``, or from step 1): the calibration of both
       detectors from out-of-fold confidences (:func:`out_of_fold_calibration`), on the folds
       ``calibration_fold`` where given (e.g. whole subsets), else on ``fold``.

    A learned method (``svm8``) needs the pair ``verifier`` and its out-of-fold logits of every
    image's detections, ``pair_net`` (:func:`train_pair_verifier_stacked`).

    Returns:
        The :class:`BodyDetector`; its ``training`` dict holds ``detections``, ``fold``, the pair
        counts, the SVM objective (``losses``), the training AP of the pairs and ``calibration``
        (a :class:`~linknet.calibration.Calibration`, or None without folds).
    """
    body_method(method)
    if detections is None:
        if train_joints is None or detect is None:
            raise ValueError("give train_joints and detect, or the out-of-fold detections")
        detections, fold = stacked_joint_detections(images, labels, train_joints, detect, folds, seed, progress)
    elif len(detections) != len(images):
        raise ValueError("one detection set per image")
    if body_method(method).learned and (verifier is None or pair_net is None):
        raise ValueError(f"{method} needs the pair verifier and its out-of-fold logits")
    samples = pair_samples(images, labels, detections, geodesic, cache, match_fraction, progress, pair_net)
    detector, stats = fit_body_detector(samples, method, svm_c, balanced, svm_iterations, dg_threshold=dg_threshold,
                                        tg_threshold=tg_threshold, geodesic=geodesic)
    x, y = samples.features(method)
    stats["train_ap"] = average_precision(detector.confidence(x), y > 0, int((y > 0).sum()))
    calibration = None
    cal_fold = fold if calibration_fold is None else np.asarray(calibration_fold)
    if cal_fold is not None and len(np.unique(cal_fold)) >= 2:
        calibration = out_of_fold_calibration(samples, labels, cal_fold, method, match_fraction, svm_c=svm_c,
                                              balanced=balanced, iterations=svm_iterations,
                                              dg_threshold=dg_threshold, tg_threshold=tg_threshold,
                                              geodesic=geodesic)
    detector.verifier = verifier
    detector.training = dict(stats, detections=detections, fold=fold, calibration=calibration)
    return detector


def _detections_truth(labels: list, detections: list, match_fraction: float) -> list:
    """``(is_true, scored)`` of every pair of each image's detections (:func:`_training_truth`)."""
    return [_training_truth(all_pairs(len(xy)), xy, conf, lab, match_fraction)
            for lab, (xy, conf) in zip(labels, detections)]


def train_pair_verifier_stacked(images: list[np.ndarray], labels: list, detections: list, fold: np.ndarray,
                                extra: tuple | None = None, negatives: float = 1.0,
                                match_fraction: float = MATCH_FRACTION, progress: bool = False, log=None,
                                **options) -> tuple[PairVerifier, list]:
    """The learned pair verifier (:mod:`linknet.vision.pairnet`) on the pairs of out-of-fold
    joint detections (every true pair, a random ``negatives`` fraction of the false ones), with
    the truth body training uses, and its out-of-fold logits of every image
    (:func:`linknet.vision.pairnet.stacked_pair_verifier`; ``extra``: strips of other images,
    :func:`pair_strip_samples`)."""
    truth = _detections_truth(labels, detections, match_fraction)
    return stacked_pair_verifier(images, [xy for xy, _ in detections], [t for t, _ in truth],
                                 sampled_pairs(truth, negatives, options.get("seed", 0)), fold, extra, progress,
                                 log, **options)


def pair_strip_samples(images: list[np.ndarray], labels: list, detections: list, negatives: float = 1.0,
                       seed: int = 0, match_fraction: float = MATCH_FRACTION) -> tuple:
    """The verifier's training strips of the scored pairs of ``detections`` on labelled images:
    every true pair and a random ``negatives`` fraction of the false ones."""
    truth = _detections_truth(labels, detections, match_fraction)
    return training_pairs(images, [xy for xy, _ in detections], [t for t, _ in truth],
                          sampled_pairs(truth, negatives, seed))


def sampled_pairs(truth: list, negatives: float, seed: int) -> list[np.ndarray]:
    """Per image, the scored pairs to learn from: every true one, a random ``negatives`` fraction
    of the false ones (all of them at 1)."""
    if negatives >= 1.0:
        return [s for _, s in truth]
    rng = np.random.default_rng(seed)
    return [s & (t | (rng.random(len(t)) < negatives)) for t, s in truth]


def _subset(samples: PairSamples, keep) -> PairSamples:
    return PairSamples(*[[getattr(samples, f.name)[i] for i in keep] for f in fields(samples)])


def out_of_fold_calibration(samples: PairSamples, labels: list, fold: np.ndarray, method: str,
                            match_fraction: float = MATCH_FRACTION, **fit_options) -> Calibration | None:
    """Platt maps of the joint and body confidences from out-of-fold detections.

    The joint detections are out-of-fold already (stacking); the pairs are scored by a body
    detector fitted on the other folds' images (:func:`fit_body_detector` with ``fit_options``).
    Both are taken as the structure search meets them: the pairs of positive confidence (g2's
    decision), and the joints with at least one such pair (h2). The pairs of two true detections
    also give the map of a pair given its joints (``pairs_given_joints``). None where the out-of-fold
    detections lack true or false examples of either kind.
    """
    fold = np.asarray(fold)
    scores: list = [None] * len(fold)
    for f in np.unique(fold):
        inside = np.flatnonzero(fold == f)
        outside = np.flatnonzero(fold != f)
        detector, _ = fit_body_detector(_subset(samples, outside), method, **fit_options)
        for i in inside:
            feats = pair_features(samples.time[i], samples.distance[i], samples.joint_confidence[i], method,
                                  samples.through[i], samples.segment[i], samples.pair_net[i])
            scores[i] = detector.confidence(feats) if len(feats) else np.zeros(0)
    parts = [calibration_samples(samples.joints[i], samples.joint_confidence[i], all_pairs(len(samples.joints[i])),
                                 scores[i], samples.is_true[i], samples.scored[i], label, match_fraction)
             for i, label in enumerate(labels)]
    try:
        return fit_calibration(*(np.concatenate(column) for column in zip(*parts)))
    except ValueError:  # too few images for both classes: the search falls back to confidences
        return None


def calibration_samples(xy: np.ndarray, conf: np.ndarray, pairs: np.ndarray, scores: np.ndarray,
                        is_true: np.ndarray, scored: np.ndarray, label, match_fraction: float = MATCH_FRACTION):
    """One image's samples of the Platt maps, as the structure search meets them: the pairs of
    positive confidence (g2's decision) and the joints with at least one such pair (h2).
    ``(joint confidences, joint truth, pair confidences, pair truth, pair of two true joints)``."""
    positive = scores > 0
    keep = positive & scored
    connected = np.zeros(len(xy), bool)
    connected[pairs[positive].ravel()] = True
    truth = scoring_truth(label)
    radius = match_radius(label.width, label.height, match_fraction)
    match = match_joints(xy, conf, truth.linkage.joints, radius, truth.ignore_xy)
    use = connected & match.scored
    true_joint = match.is_tp & match.scored
    both = (true_joint[pairs[:, 0]] & true_joint[pairs[:, 1]])[keep] if len(pairs) else np.zeros(0, bool)
    return conf[use], match.is_tp[use], scores[keep], is_true[keep], both
