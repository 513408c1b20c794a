"""Training runs: data, detectors, TensorBoard logging, the checkpoint.

``run_training(config)`` is what ``train.py`` does: load (or generate and cache) the split, fit
the model on its training subsets (see :func:`linknet.pipeline.train`), write validation PR curves
of joints and bodies on the held-out subsets, and save the checkpoint and the resolved config.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from linknet.config import Config, save_config
from linknet.data.datasets import SPLITS, cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.errors import LinknetError
from linknet.evaluation.metrics import match_radius, scoring_truth
from linknet.evaluation.protocol import (
    body_record,
    calibration_record,
    calibration_summary,
    detection_summary,
    joint_record,
)
from linknet.evaluation.report import add_pr_curve, reliability_image
from linknet.fileio import ensure_dir, load_grey
from linknet.vision.learned import FusedJointDetector
from linknet.pipeline import candidates, save_model, train


def load_training_data(config: Config, progress: bool = False):
    """(train samples, validation samples) of the configured split or user dataset."""

    if config.data.dataset:
        samples = load_dataset(config.data.dataset)
        subsets = sorted({s.label.subset or "all" for s in samples})
        test = set(config.data.test_subsets)
        if not test and len(subsets) > 1:
            test = {subsets[-1]}
    else:
        splits = SPLITS if config.data.split == "both" else (config.data.split,)
        samples = [s for split in splits for s in load_dataset(cached_split(split, config, progress=progress))]
        default_test = [t for split in splits for t in split_subsets(split)[1]]
        test = set(config.data.test_subsets or default_test)
    unknown = test - {s.label.subset for s in samples}
    if unknown:
        raise LinknetError(f"test subset(s) {sorted(unknown)} are not in the data", config.data.dataset or config.data.split)
    train = [s for s in samples if s.label.subset not in test]
    val = [s for s in samples if s.label.subset in test]
    if not train:
        raise LinknetError("no training images left after holding out the test subsets",
                           config.data.dataset or config.data.split)
    return train, val


def validation_curves(model, samples, writer, step: int = 0) -> dict:
    """Joint and body APs on held-out samples, with their exact PR curves in TensorBoard.

    Scored as the evaluation scores (:mod:`linknet.evaluation.protocol`): detections on extra points are
    ignored, and missed true joints and edges count in the recall.
    """

    joints, bodies, calibrations = [], [], []
    for s in samples:
        c = candidates(model, load_grey(s.image_path))
        truth = scoring_truth(s.label)
        radius = match_radius(s.label.width, s.label.height)
        record, pred_to_true = joint_record(c.joints, c.joint_confidence, truth, radius)
        joints.append((s.label.subset, record))
        bodies.append((s.label.subset, body_record(c.edges, c.edge_confidence, pred_to_true, truth)))
        if c.joint_probability is not None:
            calibrations.append({"calibration": calibration_record(c, truth, radius)})
    out = {}
    calibration = calibration_summary(calibrations)
    if calibration is not None:
        out["joint_ece"], out["edge_ece"] = calibration["joints"]["ece"], calibration["edges"]["ece"]
        if writer is not None:
            writer.add_scalar("val/joint_ece", out["joint_ece"], step)
            writer.add_scalar("val/edge_ece", out["edge_ece"], step)
            writer.add_image("val/reliability", reliability_image(calibration), step, dataformats="HWC")
    for name, per_image in (("joints", joints), ("bodies", bodies)):
        summary = detection_summary(per_image)
        out[f"{name}_ap"] = summary["ap"] or 0.0
        out[f"{name}_map"] = summary["map"] or 0.0
        if writer is not None:
            add_pr_curve(writer, f"val/{name}", [r for _, r in per_image], step)
            writer.add_scalar(f"val/{name}_ap", out[f"{name}_ap"], step)
            writer.add_scalar(f"val/{name}_map", out[f"{name}_map"], step)
    return out


def _scalar_series(prefix: str, stats: dict):
    """``(tag, [floats])`` of every numeric series in a (nested) training-stats dict."""
    for key, values in stats.items():
        if isinstance(values, dict):
            yield from _scalar_series(f"{prefix}/{key}", values)
            continue
        a = np.atleast_1d(np.asarray(values, dtype=object)).ravel()
        if all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in a):
            yield f"{prefix}/{key}", [float(v) for v in a]


def run_training(config: Config, progress: bool = False) -> dict:
    # imported here: tensorboard takes seconds to import, and only a training run writes logs
    from torch.utils.tensorboard import SummaryWriter

    if config.train.threads:
        torch.set_num_threads(config.train.threads)
    out = ensure_dir(config.train.out)
    save_config(out / "config.yaml", config)
    train_samples, val_samples = load_training_data(config, progress=progress)
    images = [load_grey(s.image_path) for s in train_samples]
    labels = [s.label for s in train_samples]
    t0 = time.time()
    net_losses: dict[str, list[dict]] = {}  # the learned networks', batch by batch (learned, verifier)
    model = train(images, labels, config, progress=progress,
                  log=lambda name, step, losses: net_losses.setdefault(name, []).append(losses))
    seconds = time.time() - t0
    writer = SummaryWriter(log_dir=str(out))
    for name, series in net_losses.items():
        for step, losses in enumerate(series):
            for key, value in losses.items():
                writer.add_scalar(f"train/{name}/{key}", value, step)
    body_stats = {k: v for k, v in (getattr(model.bodies, "training", None) or {}).items()
                  if k in ("losses", "train_ap")}
    if model.calibration is not None:  # the out-of-fold fit of the Platt maps
        body_stats["calibration"] = dict(model.calibration.stats)
    ground_stats = dict(model.ground.training) if model.ground is not None else {}
    for name, stats in (("joints", getattr(model.joints, "training_stats", None) or {}), ("bodies", body_stats),
                        ("ground", ground_stats)):
        for tag, values in _scalar_series(f"train/{name}", stats):
            for step, v in enumerate(values):
                writer.add_scalar(tag, v, step)
    summary = {"train_images": len(train_samples), "train_seconds": round(seconds, 1)}
    summary.update({f"ground_{k}": round(float(v), 4) for k, v in ground_stats.items() if k in ("oof_ap", "oof_ece")})
    if isinstance(model.joints, FusedJointDetector):
        summary["learned_seconds"] = round(model.joints.net.training.get("seconds", 0.0), 1)
        summary["learned_final_loss"] = round(model.joints.net.training.get("final_loss") or 0.0, 4)
        summary["fusion_weights"] = [round(w, 4) for w in model.joints.weights]
    if getattr(model.bodies, "verifier", None) is not None:
        summary["verifier_seconds"] = round(model.bodies.verifier.training.get("seconds", 0.0), 1)
        summary["verifier_final_loss"] = round(model.bodies.verifier.training.get("final_loss") or 0.0, 4)
    if config.train.validate and val_samples:
        summary.update({f"val_{k}": round(v, 4) for k, v in validation_curves(model, val_samples, writer).items()})
    writer.close()
    ckpt = Path(config.train.checkpoint) if config.train.checkpoint else out / "model.pt"
    save_model(model, ckpt)
    summary["checkpoint"] = str(ckpt)
    return summary
