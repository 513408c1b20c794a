"""The recognizer, top to bottom, as the stages of the paper's Figure 2.

    image -> features -> joint detector (g1) -> foreground filter (h1)
          -> body detector (g2) -> unused-joint filter (h2) -> NSGA-II (h3) -> solutions

A :class:`Model` holds the trained detectors and the config they were trained with; it is saved
as one checkpoint. ``train`` fits every detector from labelled images (the body detector with
stacked k-fold learning, section 5.2.1); ``candidates`` runs g1-h2 on one grey image;
``recognize`` adds the optimizer.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from linknet import __version__
from linknet.candidates import Candidates
from linknet.config import Config, config_from_dict, config_to_dict, missing_keys
from linknet.errors import LinknetError
from linknet.fileio import atomic_write

CHECKPOINT_FORMAT = "linknet-model"
CHECKPOINT_VERSION = 2


@dataclass(eq=False)
class Model:
    """Trained joint and body detectors and the resolved config that made them."""

    config: Config
    joints: "object"   # linknet.vision.joints.JointDetector
    bodies: "object"   # linknet.vision.bodies.BodyDetector


@dataclass(eq=False)
class Recognition:
    """What the recognizer concludes for one image (in working-scale pixels)."""

    candidates: Candidates
    result: "object"   # linknet.structure.optimize.OptimizationResult

    @property
    def solutions(self):
        return self.result.solutions


def detect_joints(detector, grey: np.ndarray, config: Config, use_context: bool | None = None):
    """g1 then h1: joint candidates ``(K, 2)`` and confidences ``(K,)``."""
    from linknet.vision.foreground import filter_by_mask, foreground_mask

    if use_context is None:
        use_context = config.joints.method == "csvm"
    xy, conf = detector.detect(grey, use_context=use_context, threshold=config.joints.proposal_threshold)
    if config.joints.foreground:
        fg = config.foreground
        mask = foreground_mask(grey, saturate=fg.saturate, dilate=fg.dilate, fill_holes=fg.fill_holes,
                               small_holes=fg.small_holes, rules=fg.rules)
        xy, conf = filter_by_mask(xy, conf, mask)
    return xy, conf


def train_joints(images, labels, config: Config, seed: int | None = None, progress: bool = False):
    from linknet.vision.joints import train_joint_detector

    return train_joint_detector(images, labels, config.joints, config.features,
                                seed=config.train.seed if seed is None else seed, progress=progress)


def fold_config(config: Config) -> Config:
    """The config of the stacking's fold joint detectors: the final detector's, trained on the
    images as they are (``joints.scales`` only for the final detector, which triples its cost; the
    folds only give the body detector realistic detections)."""
    return replace(config, joints=replace(config.joints, scales=(1.0,)))


def train(images: list[np.ndarray], labels: list, config: Config, progress: bool = False) -> Model:
    """Fit g1 on every image, and g2 by stacked k-fold learning on out-of-fold joint detections."""
    from linknet.vision.bodies import body_training_options, train_body_detector

    joints = train_joints(images, labels, config, progress=progress)
    folds = fold_config(config)
    bodies = train_body_detector(
        images, labels,
        train_joints=lambda ims, lbs: train_joints(ims, lbs, folds),
        detect=lambda det, grey: detect_joints(det, grey, config),
        seed=config.train.seed, progress=progress, **body_training_options(config.bodies))
    return Model(config, joints, bodies)


def candidates(model: Model, grey: np.ndarray) -> Candidates:
    """g1, h1, g2, h2 on one grey working-scale image."""
    from linknet.vision.bodies import filter_unused_joints

    xy, conf = detect_joints(model.joints, grey, model.config)
    scored = model.bodies.score(grey, xy, conf)
    return filter_unused_joints(scored)


def optimize_candidates(cands: Candidates, config: Config, seed: int = 0):
    from linknet.structure.optimize import optimize

    return optimize(cands, config.optimizer, seed=seed)


def recognize(model: Model, grey: np.ndarray, seed: int = 0) -> Recognition:
    cands = candidates(model, grey)
    return Recognition(cands, optimize_candidates(cands, model.config, seed=seed))


def save_model(model: Model, path: str | os.PathLike) -> Path:
    """One checkpoint: every detector's weights and the resolved config, written atomically."""
    state = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "linknet": __version__,
        "config": config_to_dict(model.config),
        "joints": model.joints.to_state(),
        "bodies": model.bodies.to_state(),
    }
    return atomic_write(path, lambda f: torch.save(state, f))


def load_model(path: str | os.PathLike) -> Model:
    """Load a checkpoint; anything that is not one, or one from another version, is a clear error."""
    from linknet.vision.bodies import BodyDetector
    from linknet.vision.joints import JointDetector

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
    missing = missing_keys(state.get("config"))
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
        bodies = BodyDetector.from_state(state["bodies"])
    except (KeyError, ValueError, RuntimeError, TypeError) as e:
        raise LinknetError(f"checkpoint weights do not match this code ({' '.join(str(e).split())[:160]})", path) from None
    return Model(config, joints, bodies)
