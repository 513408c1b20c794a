"""The recognizer, top to bottom, as the stages of the paper's Figure 2.

    image -> working scale -> joint detector (g1) -> foreground filter (h1)
          -> body detector (g2) -> unused-joint filter (h2) -> NSGA-II (h3) -> solutions

This module is the one place where the stages are built (from a config), trained and chained;
the command line, the evaluation and the studies call it and never rebuild it.

- :class:`Model`: the trained detectors and the config they were trained with (one checkpoint,
  :func:`save_model` / :func:`load_model`).
- :class:`Stages`: one variant of the recognizer (which joint method of Table 1, which body
  detector, which constraints), built by :func:`build_stages`; ``detect``, ``score_pairs`` and
  ``optimize`` are g1 + h1, g2 on every pair and h3.
- :func:`recognize`: every stage on one image at working scale (:func:`prepare_image`), a
  :class:`Recognition`; :meth:`Recognition.to_input` maps it to the input's pixels and
  :meth:`Recognition.to_json` writes SPEC section 2.
- :func:`resolve` and :func:`score_joint_pairs`: what a correction in ``linknet serve`` reruns, h3
  with the user's corrections held fixed and g2 on one joint's pairs; the other stages do not
  rerun.
- :func:`train`: the shipped model (g1 on every image, g2 by stacked k-fold learning, section
  5.2.1); :func:`train_subset_detectors`: every variant the split protocol compares.
"""

from __future__ import annotations

import hashlib
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from tqdm import tqdm

from linknet import __version__
from linknet.calibration import Calibration
from linknet.candidates import Candidates, Solution, recognition_json
from linknet.config import Config, config_from_dict, config_to_dict, missing_keys
from linknet.errors import LinknetError
from linknet.fileio import atomic_write
from linknet.mechanics.linkage import Linkage
from linknet.structure.optimize import ENGINES, drawn_frame, optimize
from linknet.vision.bodies import (
    BODY_METHODS,
    BodyDetector,
    cached_geodesic_features,
    filter_unused_joints,
    fold_assignment,
    out_of_fold_detectors,
    pair_strip_samples,
    positive_connections,
    stacked_joint_detections,
    train_body_detector,
    train_pair_verifier_stacked,
)
from linknet.vision.foreground import filter_by_mask, foreground_mask
from linknet.vision.geodesic import dash_reader
from linknet.vision.ground import GroundDetector, train_ground_detector
from linknet.vision.joints import (
    JOINT_METHODS,
    JointDetector,
    JointVariant,
    joint_variants,
    train_joint_detector,
    window_pooling,
)
from linknet.vision.learned import (
    FUSED_VARIANT,
    LEARNED_VARIANTS,
    NET_VARIANT,
    FusedJointDetector,
    LearnedJointDetector,
    fit_fusion,
    train_learned_detector,
)
from linknet.vision.prepare import (  # noqa: F401  (the pipeline's first stage, re-exported)
    MIN_INPUT_SIDE,
    MIN_WORKING_SIDE,
    WORKING_SIDE,
    PreparedImage,
    prepare_image,
    working_to_input,
)

if TYPE_CHECKING:
    from linknet.config import BodyConfig, OptimizerConfig

CHECKPOINT_FORMAT = "linknet-model"
CHECKPOINT_VERSION = 3
#: config keys added since checkpoint version 3 began, with the value that reproduces what a
#: checkpoint trained before them did (its config lacks them; config_from_dict takes the default)
#: (a whole section added: the defaults of its keys that matter)
ADDED_KEYS = {"optimizer.edge_evidence": "marginal", "optimizer.ground_evidence": True,
              "learned": {"enabled": False}, "learned.floor": -2.0,
              "bodies.verifier_images": 200, "bodies.verifier_epochs": 12, "bodies.verifier_width": 16,
              "bodies.verifier_negatives": 0.25, "bodies.verifier_train_negatives": 1.0,
              "bodies.verifier_fold_epochs": 0, "joints.scaled_kinds": [],
              "optimizer.tracer_prior": None, "optimizer.pair_support": 0.0,
              "optimizer.rerank": {}, "optimizer.rerank_pool": 30, "learned.strokes": False,
              "bodies.calibrate_by_subset": False}


@dataclass(eq=False)
class Model:
    """Trained joint and body detectors, their calibration (out-of-fold Platt maps, see
    :mod:`linknet.calibration`), the ground detector (:mod:`linknet.vision.ground`; None in a
    checkpoint made before it) and the resolved config that made them."""

    config: Config
    joints: JointDetector
    bodies: BodyDetector
    calibration: Calibration | None = None
    ground: GroundDetector | None = None


# --------------------------------------------------------------------------- the stages


@dataclass(eq=False)
class Stages:
    """One variant of the recognizer's stages, with explicit settings (see :func:`build_stages`).

    Args:
        joint_detector: g1. use_context: re-score with its context classifiers (CSVM).
        proposal_threshold: root distance above which peaks are proposed.
        foreground: keyword arguments of :func:`~linknet.vision.foreground.foreground_mask` (h1),
            or None for no foreground filter.
        body_detector: g2.
        optimizer: h3's settings (:class:`~linknet.config.OptimizerConfig`).
        feature_cache: a dict memoising the geodesic features of joint sets (shared by the
            variants run on one image), or None.
        calibration: the probability maps of these detectors, or None (uncalibrated).
        ground_detector: the ground symbols' detector, or None.
    """

    joint_detector: JointDetector
    use_context: bool
    proposal_threshold: float
    foreground: dict | None
    body_detector: BodyDetector | None
    optimizer: "OptimizerConfig"
    feature_cache: dict | None = None
    calibration: Calibration | None = None
    ground_detector: GroundDetector | None = None

    def detect(self, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g1 then h1: joint candidates ``(K, 2)`` and confidences ``(K,)``, working pixels."""
        xy, conf = self.joint_detector.detect(grey, use_context=self.use_context, threshold=self.proposal_threshold)
        if self.foreground is not None:
            xy, conf = filter_by_mask(xy, conf, foreground_mask(grey, **self.foreground))
        return xy, conf

    def score_pairs(self, grey: np.ndarray, xy: np.ndarray, conf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g2 on every pair of joints: ``(pairs (P, 2), confidence (P,))``."""
        det = self.body_detector
        if len(xy) < 2:
            return det.score_pairs(grey, xy, conf)
        # the segments' features (the pair verifier's network and SciPy's filters, which let go
        # of the GIL) are computed beside the geodesic search (scikit-image's MCP, which holds
        # it): both cores at work, the same numbers
        with ThreadPoolExecutor(1) as pool:
            segment = pool.submit(det.segment_features, grey, xy)
            features = cached_geodesic_features(grey, xy, det.geodesic, self.feature_cache)
            return det.score_pairs(grey, xy, conf, features, segment.result())

    def calibrate(self, candidates: Candidates) -> Candidates:
        """The candidates with their calibrated probabilities (as they are without a calibration)."""
        return candidates.with_probabilities(self.calibration)

    def optimize(self, candidates: Candidates, seed: int):
        """h3: a :class:`linknet.structure.optimize.OptimizationResult`."""
        return optimize(candidates, self.optimizer, seed=seed)


def joint_variant(label: str) -> JointVariant:
    """The joint method of Table 1 called ``label`` (``"CSVM+FG"``), or a learned one (``"FUSED+FG"``)."""
    known = joint_variants() + LEARNED_VARIANTS
    for v in known:
        if v.label == label:
            return v
    raise LinknetError(f"unknown joint method {label!r} (known: {', '.join(v.label for v in known)})")


def build_stages(config: Config, joint_detector: JointDetector, body_detector: BodyDetector | None = None,
                 variant: JointVariant | None = None, constraints: str | None = None,
                 feature_cache: dict | None = None, calibration: Calibration | None = None,
                 engine: str | None = None, ground: GroundDetector | None = None) -> Stages:
    """The stages of ``config`` around trained detectors.

    Args:
        variant: which joint method of Table 1 (None: the config's ``joints.method`` and
            ``joints.foreground``).
        constraints: the optimizer's mechanical constraints (None: ``optimizer.constraints``).
        engine: the structure search (None: ``optimizer.engine``).
        ground: the ground detector (None: none).
    """
    if variant is None:
        variant = JointVariant("", JOINT_METHODS[config.joints.method].use_context, config.joints.foreground)
    fg = config.foreground
    foreground = (dict(saturate=fg.saturate, dilate=fg.dilate, fill_holes=fg.fill_holes,
                       small_holes=fg.small_holes, rules=fg.rules) if variant.foreground else None)
    optimizer = config.optimizer
    if constraints:
        optimizer = replace(optimizer, constraints=constraints)
    if engine:
        optimizer = replace(optimizer, engine=engine)
    return Stages(joint_detector, variant.use_context, config.joints.proposal_threshold, foreground,
                  body_detector, optimizer, feature_cache, calibration, ground)


def model_stages(model: Model) -> Stages:
    """The stages of a trained model, as its config says."""
    return build_stages(model.config, model.joints, model.bodies, calibration=model.calibration, ground=model.ground)


def detect_joints(detector: JointDetector, grey: np.ndarray, config: Config, use_context: bool | None = None):
    """g1 then h1 of ``config`` with ``detector``: ``(xy (K, 2), confidence (K,))``.

    ``use_context``: override the config's joint method (False: the CSVM's root alone).
    """
    variant = None
    if use_context is not None:
        variant = JointVariant("", use_context, config.joints.foreground)
    return build_stages(config, detector, variant=variant).detect(grey)


def candidates_from_pairs(xy, conf, pairs, pair_conf) -> Candidates:
    """g2's decision (the pairs of positive confidence), then h2 (joints left unconnected go)."""
    return filter_unused_joints(positive_connections(xy, conf, pairs, pair_conf))


def vision_stages(stages: Stages, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """g1, h1 and g2 on one grey working-scale image: the joint detections ``(K, 2)``, ``(K,)``
    and every pair of them with its score ``(P, 2)``, ``(P,)``."""
    xy, conf = stages.detect(grey)
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    conf = np.asarray(conf, np.float64).reshape(-1)
    pairs, pconf = stages.score_pairs(grey, xy, conf)
    return xy, conf, np.asarray(pairs, np.int64).reshape(-1, 2), np.asarray(pconf, np.float64).reshape(-1)


def candidates(model: Model, grey: np.ndarray) -> Candidates:
    """g1, h1, g2, h2 on one grey working-scale image, with calibrated probabilities (and the
    dashed frame links, for an engine that takes them: :func:`with_dashed_frames`)."""
    stages = model_stages(model)
    return drawn_evidence(stages, stages.calibrate(candidates_from_pairs(*vision_stages(stages, grey))), grey)


#: The probability given to a pair of candidate joints drawn dashed that g2 did not connect
#: (chosen on new images of the training families: ``python bench/study_drawn_frame.py``).
DASHED_EDGE_PROBABILITY = 0.8


def with_dashed_frames(cands: Candidates, grey: np.ndarray, dashed=None) -> Candidates:
    """The candidates with the pairs drawn dashed as frame links (``edge_frame``); ``dashed``:
    a :func:`~linknet.vision.geodesic.dash_reader` of ``grey`` (made here where None).

    A figure draws the frame between two pivots dashed, and g2, trained on solid bars, scores
    such a pair low or not at all. Every pair of candidate joints is read
    (:func:`~linknet.vision.geodesic.segment_dashes`): an edge read dashed is marked a frame link
    (its probability raised to :data:`DASHED_EDGE_PROBABILITY`), and a pair read dashed that g2
    left out joins as a frame edge of that probability (confidence 0). The exact search takes a
    binary link so marked only as the frame. Without calibrated probabilities only the marks.
    """
    dashed = dashed or dash_reader(grey)
    xy = cands.joints
    have = {tuple(e) for e in cands.edges.tolist()}
    marks = np.array([dashed(xy[i], xy[j]) for i, j in cands.edges.tolist()], bool).reshape(-1)
    if cands.edge_probability is None:
        return replace(cands, edge_frame=marks)
    new = [(i, j) for i in range(cands.num_joints) for j in range(i + 1, cands.num_joints)
           if (i, j) not in have and dashed(xy[i], xy[j])]
    edges = np.concatenate([cands.edges, np.asarray(new, np.int64).reshape(-1, 2)])
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    confidence = np.concatenate([cands.edge_confidence, np.zeros(len(new))])
    p = DASHED_EDGE_PROBABILITY
    probability = np.concatenate([np.where(marks, np.maximum(cands.edge_probability, p), cands.edge_probability),
                                  np.full(len(new), p)])
    frame = np.concatenate([marks, np.ones(len(new), bool)])
    return replace(cands, edges=edges[order], edge_confidence=confidence[order],
                   edge_probability=probability[order], edge_frame=frame[order], edge_given_joints=None,
                   edge_support=None)


def drawn_evidence(stages, cands: Candidates, grey: np.ndarray, dashed=None) -> Candidates:
    """:func:`with_dashed_frames` where the stages' engine takes drawn frames, else ``cands``;
    then, where the settings ask for the conditional score, :func:`with_given_joints`, and
    where they ask for ground evidence and the stages have a ground detector, each joint's
    probability of being a ground pivot (:func:`with_ground`)."""
    config = getattr(stages, "optimizer", None)
    if config is None or not ENGINES.get(config.engine).drawn_frames:
        return cands
    cands = with_given_joints(with_dashed_frames(cands, grey, dashed), config, getattr(stages, "calibration", None))
    return with_ground(cands, grey, config, getattr(stages, "ground_detector", None))


#: A drawing whose candidate joints all have a ground probability below this draws no ground
#: symbols (plotting-library renders, a frame drawn as a line): the search then leaves the ground
#: evidence out, and the lowest pivots or the dashed frame link decide (without this every pivot
#: would pay for a symbol that the drawing never draws; chosen on the training families:
#: ``bench/study_ground.py --whole``).
SYMBOLS_DRAWN = 0.5


def with_ground(cands: Candidates, grey: np.ndarray, config: "OptimizerConfig",
                detector: GroundDetector | None) -> Candidates:
    """The candidates with each joint's probability of being a ground pivot, read from the
    ground symbols drawn around it in ``grey`` (the candidates' pixels), where
    ``optimizer.ground_evidence`` asks for it and ``detector`` is given (else none)."""
    if detector is None or not config.ground_evidence or cands.num_joints == 0:
        return replace(cands, ground_probability=None)
    return replace(cands, ground_probability=drawn_ground(detector.probability(grey, cands.joints)))


def drawn_ground(probability) -> np.ndarray | None:
    """The joints' ground probabilities where the drawing has ground symbols (some joint at
    least :data:`SYMBOLS_DRAWN`), else None: the ground rules alone decide."""
    if probability is None or len(probability) == 0 or np.max(probability) < SYMBOLS_DRAWN:
        return None
    return np.asarray(probability, np.float64)


def with_given_joints(cands: Candidates, config: "OptimizerConfig", calibration: Calibration | None) -> Candidates:
    """The candidates with each edge's probability given its joints (``edge_given_joints``,
    the calibration's ``pairs_given_joints`` of g2's confidence; a pair drawn dashed at least
    :data:`DASHED_EDGE_PROBABILITY`) where ``optimizer.edge_evidence`` is ``conditional`` and
    the model has that map (else as they are: the marginal score). With ``optimizer.pair_support``
    above 0 and the model's map of both joints being true, also each edge's support for its
    joints (``edge_support``: the weight times :meth:`Calibration.joint_support`; 0 for a pair
    drawn dashed, whose g2 score says nothing of it)."""
    given = None if calibration is None else calibration.pairs_given_joints
    if config.edge_evidence != "conditional" or given is None or cands.edge_probability is None:
        return replace(cands, edge_given_joints=None, edge_support=None)
    q = given(cands.edge_confidence)
    support = calibration.joint_support(cands.edge_confidence) if config.pair_support > 0 else None
    if support is not None:
        support = config.pair_support * support
    if cands.edge_frame is not None:
        q = np.where(cands.edge_frame, np.maximum(q, DASHED_EDGE_PROBABILITY), q)
        support = None if support is None else np.where(cands.edge_frame, 0.0, support)
    return replace(cands, edge_given_joints=q, edge_support=support)


def optimize_candidates(cands: Candidates, config: Config, seed: int = 0):
    return optimize(cands, config.optimizer, seed=seed)


# --------------------------------------------------------------------------- one image


@dataclass(frozen=True, eq=False)
class Recognition:
    """What the recognizer finds on one image: every stage's output.

    - ``joints`` ``(K, 2)``, ``joint_confidence`` ``(K,)``: g1 + h1's detections.
    - ``pairs`` ``(P, 2)``, ``pair_confidence`` ``(P,)``: g2's score of every pair of them.
    - ``candidates``: what reaches the optimizer (g2's positive pairs, then h2).
    - ``result``: h3's result (``solutions``, best first, and ``runs[k].solutions``).
    - ``working_size``: ``(w, h)`` of the image the stages saw; ``seconds``: detection (g1-h2)
      and optimization time.

    Coordinates are in working pixels until :meth:`to_input` maps them.
    """

    joints: np.ndarray
    joint_confidence: np.ndarray
    pairs: np.ndarray
    pair_confidence: np.ndarray
    candidates: Candidates
    result: Any
    working_size: tuple[int, int]
    seconds: dict

    @property
    def solutions(self):
        return self.result.solutions

    def to_input(self, scale: tuple[float, float]) -> "Recognition":
        """Every coordinate in input pixels; ``scale``: ``(sx, sy)`` working pixels per input pixel
        (:attr:`PreparedImage.scale`). Pixel centres map onto pixel centres."""
        sx, sy = float(scale[0]), float(scale[1])

        def solution(s: Solution) -> Solution:
            lk = s.linkage
            return replace(s, linkage=Linkage(working_to_input(lk.joints, sx, sy), lk.edges, lk.ground),
                           extra_points=working_to_input(s.extra_points, sx, sy))

        result = replace(self.result, solutions=tuple(solution(s) for s in self.result.solutions),
                         runs=tuple(replace(r, solutions=tuple(solution(s) for s in r.solutions))
                                    for r in self.result.runs))
        return replace(self, joints=working_to_input(self.joints, sx, sy), result=result,
                       candidates=candidates_to_input(self.candidates, (sx, sy)))

    def to_json(self, image: str, width: int, height: int, max_solutions: int | None = None,
                runs: bool = False) -> dict:
        """SPEC section 2 (``image`` as given, ``width`` x ``height`` its pixels), with the
        extensions ``working_size`` and, where ``runs``, every run's solutions."""
        extra: dict = {"working_size": [int(v) for v in self.working_size]}
        if runs:
            extra["runs"] = [{"seed": int(getattr(r, "seed", 0)),
                              "solutions": [s.to_json(k) for k, s in enumerate(r.solutions, start=1)]}
                             for r in self.result.runs]
        return recognition_json(image, width, height, self.candidates, list(self.solutions[:max_solutions]), **extra)


def candidates_to_input(cands: Candidates, scale) -> Candidates:
    """Working-scale candidates in input pixels; ``scale``: ``(sx, sy)`` or a :class:`PreparedImage`."""
    sx, sy = scale.scale if isinstance(scale, PreparedImage) else scale
    return replace(cands, joints=working_to_input(cands.joints, sx, sy))


def with_drawn_frames(result, grey: np.ndarray, dashed=None):
    """h3's result with each solution's frame on its dashed link, where the drawing has one
    (:func:`~linknet.structure.optimize.drawn_frame`; the same edges and score, other pivots);
    ``dashed`` as :func:`with_dashed_frames` takes it."""
    dashed = dashed or dash_reader(grey)

    def solution(s: Solution) -> Solution:
        lk = s.linkage
        moved = drawn_frame(lk, lambda i, j: dashed(lk.joints[i], lk.joints[j]))
        return s if moved is lk else replace(s, linkage=moved)

    return replace(result, solutions=tuple(solution(s) for s in result.solutions),
                   runs=tuple(replace(r, solutions=tuple(solution(s) for s in r.solutions)) for r in result.runs))


def recognize(stages: Model | Stages, grey: np.ndarray, seed: int = 0) -> Recognition:
    """g1, h1, g2, h2 and h3 on one grey image at working scale.

    ``stages``: a trained :class:`Model` (its config's stages) or any :class:`Stages`-like
    object with ``detect``, ``score_pairs`` and ``optimize``.
    """
    if isinstance(stages, Model):
        stages = model_stages(stages)
    t0 = time.perf_counter()
    xy, conf, pairs, pconf = vision_stages(stages, grey)
    cands = candidates_from_pairs(xy, conf, pairs, pconf)
    calibrate = getattr(stages, "calibrate", None)
    if calibrate is not None:
        cands = calibrate(cands)
    dashed = dash_reader(grey)  # the dashes, read for the candidates and for the pivots
    cands = drawn_evidence(stages, cands, grey, dashed)
    t1 = time.perf_counter()
    result = with_drawn_frames(stages.optimize(cands, seed), grey, dashed)
    t2 = time.perf_counter()
    return Recognition(xy, conf, pairs, pconf, cands, result, (int(grey.shape[1]), int(grey.shape[0])),
                       {"detection": t1 - t0, "optimization": t2 - t1})


def recognize_image(model: Model | Stages, prepared: PreparedImage, seed: int = 0) -> Recognition:
    """:func:`recognize` on a prepared image, in the input's pixels."""
    return recognize(model, prepared.grey, seed).to_input(prepared.scale)


# --------------------------------------------------------------------------- corrections


#: NSGA-II runs of a re-solve where the exact search's budget runs out (the recognizer runs
#: ``optimizer.runs``, 5): one keeps a correction's answer near a second on dense candidates.
RESOLVE_RUNS = 1


def resolve(config: Config, cands: Candidates, held=None, seed: int = 0, near=None):
    """h3 again after a user's corrections (``linknet serve``): the exact search on the corrected
    candidates with ``held`` (a :class:`~linknet.structure.exact.Held`) honoured by every answer,
    whatever engine ``config`` names. Where its budget runs out, the exact search restricted to
    the joints ``near`` (those of the answers being corrected) and the held ones adds its answers;
    where neither finds a valid mechanism, :data:`RESOLVE_RUNS` NSGA-II runs answer, of whose
    answers those that honour ``held`` are kept."""
    from linknet.structure.exact import exact_optimize

    return exact_optimize(cands, replace(config.optimizer, runs=RESOLVE_RUNS), seed=seed, held=held, near=near)


def score_joint_pairs(model: Model, prepared: PreparedImage, joints: np.ndarray, confidence: np.ndarray,
                      joint: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """g2 on the pairs of joint ``joint`` with every other of ``joints`` ``(K, 2)`` (input pixels),
    as the recognizer scores them: ``(others (P,), confidence (P,), calibrated probability (P,)
    or None)`` of the positive pairs only (g2's decision)."""
    stages = model_stages(model)
    xy = prepared.to_working(np.asarray(joints, np.float64).reshape(-1, 2))
    pairs, pconf = stages.score_pairs(prepared.grey, xy, np.asarray(confidence, np.float64))
    pairs, pconf = np.asarray(pairs, np.int64).reshape(-1, 2), np.asarray(pconf, np.float64).reshape(-1)
    mine = ((pairs[:, 0] == joint) | (pairs[:, 1] == joint)) & (pconf > 0)
    others = np.where(pairs[mine, 0] == joint, pairs[mine, 1], pairs[mine, 0])
    prob = model.calibration.bodies(pconf[mine]) if model.calibration is not None else None
    return others, pconf[mine], prob


def ground_probabilities(model: Model, prepared: PreparedImage, joints: np.ndarray) -> np.ndarray | None:
    """Each of ``joints`` ``(K, 2)`` (input pixels)'s probability of being a ground pivot, read
    from the drawing as the recognizer reads it (:func:`with_ground`), or None where the model
    has no ground detector or its settings leave the ground evidence out."""
    if model.ground is None or not model.config.optimizer.ground_evidence:
        return None
    return model.ground.probability(prepared.grey, prepared.to_working(np.asarray(joints, np.float64).reshape(-1, 2)))


# --------------------------------------------------------------------------- training


def body_training_options(config: "BodyConfig") -> dict:
    """Keyword arguments of :func:`~linknet.vision.bodies.train_body_detector` from ``bodies``."""
    return {"method": config.method, "folds": config.folds, "svm_c": config.svm_c,
            "svm_iterations": config.svm_iterations,
            "balanced": config.balanced, "dg_threshold": config.dg_threshold,
            "tg_threshold": config.tg_threshold,
            "geodesic": {"scale": config.geodesic_scale, "intensity_floor": config.intensity_floor,
                         "paper_white": config.paper_white}}


def train_joints(images, labels, config: Config, seed: int | None = None, progress: bool = False) -> JointDetector:
    """g1 of ``config`` fitted on labelled images."""
    return train_joint_detector(images, labels, config.joints, config.features,
                                seed=config.train.seed if seed is None else seed, progress=progress)


def fold_config(config: Config) -> Config:
    """The config of the stacking's fold joint detectors: the final detector's, trained on the
    images as they are (``joints.scales`` only for the final detector, which triples its cost; the
    folds only give the body detector realistic detections)."""
    return replace(config, joints=replace(config.joints, scales=(1.0,)))


def at_working_scale(samples) -> tuple[list[np.ndarray], list]:
    """SPEC samples read as ``linknet recognize`` reads an image (the working scale), with their
    labels' points moved with them: ``(grey images, labels)``."""
    images, labels = [], []
    for sample in samples:
        prep = prepare_image(sample.image_path)
        lab = sample.label
        moved = Linkage(prep.to_working(lab.linkage.joints), lab.linkage.edges, lab.linkage.ground)
        extra = prep.to_working(lab.extra_points) if len(lab.extra_points) else lab.extra_points
        images.append(prep.grey)
        labels.append(replace(lab, linkage=moved, extra_points=extra, width=prep.grey.shape[1],
                              height=prep.grey.shape[0]))
    return images, labels


def randomized_training_set(config: Config, progress: bool = False, count: int | None = None
                            ) -> tuple[list[np.ndarray], list]:
    """The randomized family's images the learned pin detector learns from (``learned.images``
    of seed ``learned.seed``, cached under ``data.cache_dir``), at working scale (``count``: the
    first so many only)."""
    from linknet.data.datasets import cached_randomized
    from linknet.data.labels import load_dataset

    samples = load_dataset(cached_randomized(config, config.learned.images, config.learned.seed, progress))
    return at_working_scale(samples[:count] if count is not None else samples)


def train_pin_network(config: Config, progress: bool = False, log=None) -> LearnedJointDetector:
    """The learned pin detector of ``config.learned``, trained on the randomized family only (so
    one network serves every held-out subset of the split protocol as it serves the shipped
    models), its suppression radius the HOG detector's."""
    c = config.learned
    images, labels = randomized_training_set(config, progress)
    net = train_learned_detector(images, labels, epochs=c.epochs, crop=c.crop, width=c.width, seed=c.seed,
                                 progress=progress, log=log)
    net.nms_radius = config.joints.nms_radius
    return net


def fold_trainer(config: Config, seed: int):
    """``train(images, labels)``: a stacking fold's joint detector (:func:`fold_config`), each set
    of images trained once (the fusion's folds and the stacking's share them where they agree)."""
    folds, trained = fold_config(config), {}

    def train(ims, lbs):
        key = tuple(id(i) for i in ims)
        if key not in trained:
            trained[key] = train_joints(ims, lbs, folds, seed=seed)
        return trained[key]
    return train


def calibration_folds(config: Config, labels: list, seed: int) -> np.ndarray | None:
    """The calibration's own folds, of whole subsets, where ``bodies.calibrate_by_subset``
    (None: the stacking folds); random folds where the labels name fewer than two subsets."""
    if not config.bodies.calibrate_by_subset:
        return None
    return fold_assignment(len(labels), config.bodies.folds, seed, [lab.subset for lab in labels])


def stacking_groups(config: Config, labels: list) -> list | None:
    """The stacking folds' groups: each label's subset where ``bodies.folds_by_subset``."""
    return [lab.subset for lab in labels] if config.bodies.folds_by_subset else None


def fuse_joints(joints: JointDetector, net: LearnedJointDetector, images: list[np.ndarray], labels: list,
                config: Config, progress: bool = False, train_fold=None, seed: int | None = None
                ) -> FusedJointDetector:
    """``net`` fused with the HOG detector ``joints``: the fusion's logistic fitted on the
    training images' merged candidates, as the recognizer's stages see them (foreground filter
    included); where ``learned.fit_out_of_subset``, each image's candidates those of a fold
    detector (``train_fold``, default :func:`fold_trainer`; folds of ``seed``, default
    ``train.seed``) trained without its subset."""
    stages = build_stages(config, joints)

    def parts(fused, grey):
        mask = foreground_mask(grey, **stages.foreground) if stages.foreground is not None else None
        return fused.parts(grey, mask, stages.use_context, stages.proposal_threshold)

    hogs = joints
    if config.learned.fit_out_of_subset:
        seed = config.train.seed if seed is None else seed
        train_fold = train_fold or fold_trainer(config, seed)
        fold = fold_assignment(len(images), config.bodies.folds, seed, [lab.subset for lab in labels])
        hogs = out_of_fold_detectors(images, labels, train_fold, fold, progress)
    weights, stats = fit_fusion(hogs, net, images, labels, parts, config.evaluate.match_radius, progress,
                                config.learned.strokes)
    fused = FusedJointDetector(joints, net, weights, config.learned.floor)
    fused.training = {**stats, "net": dict(net.training)}
    return fused


def train_fused_joints(joints: JointDetector, images: list[np.ndarray], labels: list, config: Config,
                       progress: bool = False, log=None, train_fold=None) -> FusedJointDetector:
    """The learned pin detector of ``config.learned`` (:func:`train_pin_network`) fused with the
    HOG detector ``joints`` (:func:`fuse_joints`)."""
    net = train_pin_network(config, progress, log)
    net.nms_radius = joints.nms_radius
    return fuse_joints(joints, net, images, labels, config, progress, train_fold)


def train_verifier(joints, images: list[np.ndarray], labels: list, detections: list, fold: np.ndarray,
                   config: Config, progress: bool = False, log=None) -> tuple:
    """The learned pair verifier of ``svm8`` (:mod:`linknet.vision.pairnet`) on the pairs of the
    training images' out-of-fold detections and of ``joints``' detections on the first
    ``bodies.verifier_images`` randomized images (every true pair, a ``bodies.verifier_negatives``
    fraction of the false ones; of the training images' false pairs a
    ``bodies.verifier_train_negatives`` fraction); and its out-of-fold logits of every training
    image, from fold verifiers of ``bodies.verifier_fold_epochs`` epochs where not 0
    (:func:`~linknet.vision.bodies.train_pair_verifier_stacked`)."""
    b = config.bodies
    extra = None
    if b.verifier_images:
        more, more_labels = randomized_training_set(config, progress, b.verifier_images)
        found = [detect_joints(joints, grey, config) for grey in
                 tqdm(more, desc="detect randomized", unit="image", disable=not progress)]
        extra = pair_strip_samples(more, more_labels, found, b.verifier_negatives, config.train.seed)
    return train_pair_verifier_stacked(images, labels, detections, fold, extra, b.verifier_train_negatives,
                                       progress=progress, log=log, epochs=b.verifier_epochs,
                                       fold_epochs=b.verifier_fold_epochs or None,
                                       width=b.verifier_width, seed=config.train.seed)


@window_pooling()  # the shipped checkpoints' descriptors, to the bit
def train(images: list[np.ndarray], labels: list, config: Config, progress: bool = False, log=None) -> Model:
    """Fit g1 on every image (fused with the learned pin detector where ``learned.enabled``),
    and g2 by stacked k-fold learning on out-of-fold joint detections (with the learned pair
    verifier where the body method needs it). ``log(name, step, losses)``: the training losses of
    the learned networks (``learned``, ``verifier``), batch by batch."""
    log = log or (lambda name, step, losses: None)
    joints = train_joints(images, labels, config, progress=progress)
    train_fold = fold_trainer(config, config.train.seed)
    fused = (train_fused_joints(joints, images, labels, config, progress, lambda *a: log("learned", *a), train_fold)
             if config.learned.enabled else None)

    def with_net(det):  # a fold's HOG detector, fused as the final one is (one network, one fit)
        return det if fused is None else FusedJointDetector(det, fused.net, fused.weights, fused.floor)

    detections, fold = stacked_joint_detections(
        images, labels, train_fold, lambda det, grey: detect_joints(with_net(det), grey, config),
        config.bodies.folds, config.train.seed, progress, stacking_groups(config, labels))
    verifier = pair_net = None
    if BODY_METHODS[config.bodies.method].learned:
        verifier, pair_net = train_verifier(fused or joints, images, labels, detections, fold, config, progress,
                                            lambda *a: log("verifier", *a))
    bodies = train_body_detector(images, labels, detections=detections, fold=fold, verifier=verifier,
                                 pair_net=pair_net, seed=config.train.seed, progress=progress,
                                 calibration_fold=calibration_folds(config, labels, config.train.seed),
                                 **body_training_options(config.bodies))
    ground = train_ground_detector(images, labels, bodies.training["detections"], bodies.training["fold"])
    return Model(config, fused or joints, bodies, bodies.training.get("calibration"), ground)


@dataclass(eq=False)
class SubsetDetectors:
    """The detectors of one held-out test subset (section 6.2): a CSVM joint detector (its root
    classifier is the plain SVM) and a body detector per (joint method, body method) label pair,
    ``{("SVM+FG", "SVM4"): BodyDetector, ...}``, with the calibration of each pair (or None),
    the ground detector (None where none was trained) and, where the config's ``learned`` is
    enabled, the pin network fused with the CSVM (the learned methods ``NET+FG``, ``FUSED+FG``)."""

    joints: JointDetector
    bodies: dict
    calibrations: dict = field(default_factory=dict)
    ground: GroundDetector | None = None
    learned: FusedJointDetector | None = None

    @property
    def joint_labels(self) -> tuple[str, ...]:
        """The joint methods these detectors give: Table 1's, then the learned ones where trained."""
        return tuple(v.label for v in joint_variants() + (LEARNED_VARIANTS if self.learned else ()))

    def joint_detector(self, joint_method: str):
        """The detector of joint method ``joint_method`` (a label)."""
        if joint_method in (v.label for v in LEARNED_VARIANTS):
            if self.learned is None:
                raise LinknetError(f"joint method {joint_method} needs the pin network: these detectors were "
                                   "trained without it (learned.enabled: false)")
            return self.learned if joint_method == FUSED_VARIANT.label else self.learned.net
        return self.joints

    def stages(self, config: Config, joint_method: str, body_method: str | None = None,
               constraints: str | None = None, feature_cache: dict | None = None,
               engine: str | None = None) -> Stages:
        """The stages of joint method ``joint_method`` and body method ``body_method`` (labels)."""
        body = self.bodies.get((joint_method, body_method)) if body_method else None
        calibration = self.calibrations.get((joint_method, body_method)) if body_method else None
        return build_stages(config, self.joint_detector(joint_method), body, joint_variant(joint_method),
                            constraints, feature_cache, calibration, engine, self.ground)

    def to_state(self) -> dict:
        return {"joints": self.joints.to_state(),
                "bodies": {f"{jm}|{bm}": b.to_state() for (jm, bm), b in self.bodies.items()},
                "calibrations": {f"{jm}|{bm}": c.to_state() for (jm, bm), c in self.calibrations.items()
                                 if c is not None},
                "ground": None if self.ground is None else self.ground.to_state(),
                "learned": None if self.learned is None else self.learned.to_state()}

    @classmethod
    def from_state(cls, state: dict) -> "SubsetDetectors":
        joints = JointDetector.from_state(state["joints"])
        return cls(joints,
                   {tuple(k.split("|", 1)): BodyDetector.from_state(v) for k, v in state["bodies"].items()},
                   {tuple(k.split("|", 1)): Calibration.from_state(v)
                    for k, v in state["calibrations"].items()},
                   GroundDetector.from_state(state["ground"]) if state.get("ground") else None,
                   FusedJointDetector.from_state(joints, state["learned"]) if state.get("learned") else None)


@window_pooling()
def train_subset_detectors(images: list[np.ndarray], labels: list, config: Config, seed: int,
                           progress: bool = False, net: LearnedJointDetector | None = None) -> SubsetDetectors:
    """Every detector the split protocol compares, trained on one subset's training images.

    One CSVM joint detector serves all four joint methods of Table 1 (root only = SVM; with or
    without the foreground filter). The body detectors use k-fold stacking: the fold joint
    detectors are trained once (as :func:`train` trains them, :func:`fold_config`) and their
    out-of-fold detections of each foreground-filtered joint method are shared by every body
    method of :data:`~linknet.vision.bodies.BODY_METHODS`. The ground detector is fitted on the
    out-of-fold detections of the config's joint method (as :func:`train` fits it). With the pin
    network ``net`` (trained on the randomized family, :func:`train_pin_network`), the learned
    methods too: the network alone and fused with the CSVM (the fusion fitted on these images,
    each fold's CSVM fused with the same weights, as :func:`train` does).
    """
    context = next(name for name, m in JOINT_METHODS.items() if m.use_context)
    cfg = replace(config, joints=replace(config.joints, method=context))
    joints = train_joints(images, labels, cfg, seed=seed)
    memo_train = fold_trainer(cfg, seed)
    fused = None if net is None else fuse_joints(joints, net, images, labels, cfg, progress, memo_train, seed)

    def fold_detector(det, variant):  # a fold's CSVM as the variant detects with it
        if variant == FUSED_VARIANT:
            return FusedJointDetector(det, fused.net, fused.weights, fused.floor)
        return fused.net if variant == NET_VARIANT else det

    bodies, calibrations = {}, {}
    features: dict = {}
    ground = None
    calibration_fold = calibration_folds(config, labels, seed)
    for variant in (v for v in joint_variants() + (LEARNED_VARIANTS if fused else ()) if v.foreground):
        detect = lambda det, grey, v=variant: build_stages(cfg, fold_detector(det, v), variant=v).detect(grey)  # noqa: E731
        detections, fold = stacked_joint_detections(images, labels, memo_train, detect, config.bodies.folds,
                                                    seed, progress, stacking_groups(config, labels))
        for name, method in ((n, m) for n, m in BODY_METHODS.items() if not m.learned):
            options = body_training_options(replace(config.bodies, method=name))
            key = (variant.label, method.label)
            bodies[key] = train_body_detector(images, labels, detections=detections, seed=seed, cache=features,
                                              fold=fold, calibration_fold=calibration_fold, **options)
            calibrations[key] = bodies[key].training.get("calibration")
        if variant in joint_variants() and variant.use_context == JOINT_METHODS[config.joints.method].use_context:
            ground = train_ground_detector(images, labels, detections, fold)
    return SubsetDetectors(joints, bodies, calibrations, ground, fused)


# --------------------------------------------------------------------------- checkpoints


def _joint_states(joints) -> dict:
    """The checkpoint entries of g1: ``joints`` (the HOG detector) and, where it is fused with
    the learned pin detector, ``learned`` (the network, the fusion's weights)."""
    if isinstance(joints, FusedJointDetector):
        return {"joints": joints.hog.to_state(), "learned": joints.to_state()}
    return {"joints": joints.to_state()}


def save_model(model: Model, path: str | os.PathLike) -> Path:
    """One checkpoint: every detector's weights and the resolved config, written atomically."""
    state = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "linknet": __version__,
        "config": config_to_dict(model.config),
        **_joint_states(model.joints),
        "bodies": model.bodies.to_state(),
        "calibration": model.calibration.to_state() if model.calibration is not None else None,
        "ground": model.ground.to_state() if model.ground is not None else None,
    }
    return atomic_write(path, lambda f: torch.save(state, f))


def model_fingerprint(model: Model) -> str:
    """A SHA-256 of everything a model's answers depend on: its config, every weight and its
    calibration (two models with one fingerprint recognize every image alike)."""
    digest = hashlib.sha256(__version__.encode())

    def feed(value) -> None:
        if isinstance(value, torch.Tensor):
            value = value.detach().cpu().numpy()
        if isinstance(value, np.ndarray):
            digest.update(f"{value.dtype}{value.shape}".encode())
            digest.update(np.ascontiguousarray(value).tobytes())
        elif isinstance(value, dict):
            for key in sorted(value, key=str):
                digest.update(f"<{key}>".encode())
                feed(value[key])
        elif isinstance(value, (list, tuple)):
            digest.update(b"[")
            for item in value:
                feed(item)
            digest.update(b"]")
        else:
            digest.update(repr(value).encode())

    parts = {"config": config_to_dict(model.config), **_joint_states(model.joints),
             "bodies": model.bodies.to_state(),
             "calibration": model.calibration.to_state() if model.calibration is not None else None}
    if model.ground is not None:  # a model without one keeps the fingerprint it had before it
        parts["ground"] = model.ground.to_state()
    feed(parts)
    return digest.hexdigest()


def load_model(path: str | os.PathLike) -> Model:
    """Load a checkpoint; anything that is not one, or one from another version, is a clear error."""
    path = Path(path)
    if not path.is_file():
        raise LinknetError("no such checkpoint file", path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a file that is not a checkpoint
        raise LinknetError(f"not a linknet checkpoint ({type(e).__name__}: {' '.join(str(e).split())[:120]})", path) from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise LinknetError("not a linknet checkpoint (no 'format: linknet-model' entry)", path)
    if state.get("version") != CHECKPOINT_VERSION:
        raise LinknetError(f"checkpoint version {state.get('version')} does not match this linknet "
                           f"(expects {CHECKPOINT_VERSION}); retrain it with train.py", path)
    missing = [k for k in missing_keys(state.get("config")) if k not in ADDED_KEYS]
    if missing:
        shown = ", ".join(missing[:4]) + (f" and {len(missing) - 4} more" if len(missing) > 4 else "")
        raise LinknetError(f"checkpoint config lacks {shown}: it was trained by another version "
                           f"of linknet; retrain it with train.py", path)
    try:
        config = config_from_dict(state["config"], str(path))
    except LinknetError as e:
        raise LinknetError(f"checkpoint config does not match this code ({e})", path) from None
    try:
        joints = JointDetector.from_state(state["joints"])
        if state.get("learned"):
            joints = FusedJointDetector.from_state(joints, state["learned"])
        bodies = BodyDetector.from_state(state["bodies"])
        calibration = Calibration.from_state(state["calibration"]) if state.get("calibration") else None
        ground = GroundDetector.from_state(state["ground"]) if state.get("ground") else None
    except (KeyError, ValueError, RuntimeError, TypeError) as e:
        raise LinknetError(f"checkpoint weights do not match this code ({' '.join(str(e).split())[:160]})", path) from None
    return Model(config, joints, bodies, calibration, ground)
