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
from linknet.errors import LinknetError
from linknet.fileio import load_grey


def load_training_data(config: Config, progress: bool = False):
    """(train samples, validation samples) of the configured split or user dataset."""
    from linknet.data import cached_split, split_subsets
    from linknet.labels import load_dataset

    if config.data.dataset:
        samples = load_dataset(config.data.dataset)
        subsets = sorted({s.label.subset or "all" for s in samples})
        test = set(config.data.test_subsets)
        if not test and len(subsets) > 1:
            test = {subsets[-1]}
    else:
        samples = load_dataset(cached_split(config.data.split, config, progress=progress))
        _, default_test = split_subsets(config.data.split)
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
    """Joint and body PR curves and APs on held-out samples, logged to TensorBoard."""
    from linknet.metrics import average_precision, match_edges, match_joints, match_radius
    from linknet.pipeline import candidates

    j_conf, j_tp, b_conf, b_tp = [], [], [], []
    n_joints = n_edges = 0
    for s in samples:
        grey = load_grey(s.image_path)
        c = candidates(model, grey)
        radius = match_radius(s.label.width, s.label.height)
        m = match_joints(c.joints, c.joint_confidence, s.label.joints, radius, s.label.extra_points)
        keep = m.pred_to_true != -2
        j_conf.append(c.joint_confidence[keep]); j_tp.append(m.is_tp[keep])
        b_conf.append(c.edge_confidence)
        b_tp.append(match_edges(c.edges, c.edge_confidence, m.pred_to_true, s.label.edges))
        n_joints += len(s.label.joints); n_edges += len(s.label.edges)
    out = {}
    for name, conf, tp, n in (("joints", j_conf, j_tp, n_joints), ("bodies", b_conf, b_tp, n_edges)):
        conf = np.concatenate(conf) if conf else np.zeros(0)
        tp = np.concatenate(tp).astype(bool) if tp else np.zeros(0, bool)
        out[f"{name}_ap"] = float(average_precision(conf, tp, n))
        if writer is not None and len(conf):
            order = np.argsort(-conf)
            # add_pr_curve thresholds probabilities; a monotone map keeps the ranking
            prob = 1.0 / (1.0 + np.exp(-conf[order]))
            writer.add_pr_curve(f"val/{name}", tp[order].astype(np.int64), prob, step)
            writer.add_scalar(f"val/{name}_ap", out[f"{name}_ap"], step)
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
    from torch.utils.tensorboard import SummaryWriter

    from linknet.pipeline import save_model, train

    if config.train.threads:
        torch.set_num_threads(config.train.threads)
    out = Path(config.train.out)
    out.mkdir(parents=True, exist_ok=True)
    save_config(out / "config.yaml", config)
    train_samples, val_samples = load_training_data(config, progress=progress)
    images = [load_grey(s.image_path) for s in train_samples]
    labels = [s.label for s in train_samples]
    t0 = time.time()
    model = train(images, labels, config, progress=progress)
    seconds = time.time() - t0
    writer = SummaryWriter(log_dir=str(out))
    for name, det in (("joints", model.joints), ("bodies", model.bodies)):
        for tag, values in _scalar_series(f"train/{name}", getattr(det, "training_stats", None) or {}):
            for step, v in enumerate(values):
                writer.add_scalar(tag, v, step)
    summary = {"train_images": len(train_samples), "train_seconds": round(seconds, 1)}
    if config.train.validate and val_samples:
        summary.update({f"val_{k}": round(v, 4) for k, v in validation_curves(model, val_samples, writer).items()})
    writer.close()
    ckpt = Path(config.train.checkpoint) if config.train.checkpoint else out / "model.pt"
    save_model(model, ckpt)
    summary["checkpoint"] = str(ckpt)
    return summary
