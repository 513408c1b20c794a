"""A learned pair verifier on the ink along each pair's segment, against SVM7, on TRAINING subsets.

    python bench/study_pair_strips.py textbook|sketch IMAGES_PER_SUBSET [--epochs 8] [--variants fused,strip]
        [--out FILE.jsonl]

Issue 15's pair verifier, measured before it is built: the image sampled on a strip along the
straight segment between two candidate joints (line-of-interest pooling, as L-CNN pools its
features along a line, here on the grey image itself), ``STRIP_LENGTH`` samples from a pin
marker's outside to the other's and ``STRIP_WIDTH`` samples across, one pixel apart, read by a
small convolutional network whose features along the line are pooled by mean, max and min (a
gap anywhere, or a joint passed, is the min's or the max's), then a two-layer head. ``fused``
also gives the head SVM7's seven features (the geodesic time and distance, the joints'
confidences, the passed joint and the segment's ink); ``strip`` only the strip and the pair's
length.

The data are those of ``bench/study_body_features.py``: the shipped model of the split detects
the joints of the first IMAGES_PER_SUBSET images of every training subset, and every scored pair
of detections is a sample (true where both match joints that share a true edge). For each
training subset in turn, SVM7 and each network variant are fitted on the pairs of the other
subsets and score this one's; printed: the pooled pair AP over all held-out pairs and the mean of
the per-subset APs. The held-out subsets and the real drawings take no part.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.config import load_config  # noqa: E402
from linknet.data.datasets import cached_split, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import average_precision  # noqa: E402
from linknet.fileio import load_grey  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import detect_joints  # noqa: E402
from linknet.vision.bodies import PairSamples, all_pairs, fit_body_detector, pair_samples  # noqa: E402

STRIP_LENGTH = 96   # samples along the segment, end to end
STRIP_WIDTH = 25    # samples across it, one pixel apart
STRIP_MARGIN = 6.0  # pixels past each joint along the line (the pin marker's far side)


def strips(grey: np.ndarray, xy: np.ndarray, pairs: np.ndarray) -> torch.Tensor:
    """``(P, 1, STRIP_WIDTH, STRIP_LENGTH)`` ink (1 - grey) sampled along each pair's segment."""
    if not len(pairs):
        return torch.zeros((0, 1, STRIP_WIDTH, STRIP_LENGTH))
    a, b = xy[pairs[:, 0]], xy[pairs[:, 1]]
    length = np.maximum(np.linalg.norm(b - a, axis=1), 1e-6)
    u = (b - a) / length[:, None]
    n = np.stack([-u[:, 1], u[:, 0]], 1)
    s = np.linspace(0.0, 1.0, STRIP_LENGTH)[None, :] * (length + 2 * STRIP_MARGIN)[:, None] - STRIP_MARGIN  # (P, L)
    o = np.arange(STRIP_WIDTH) - (STRIP_WIDTH - 1) / 2  # (W,)
    pts = a[:, None, None, :] + s[:, None, :, None] * u[:, None, None, :] + o[None, :, None, None] * n[:, None, None, :]
    h, w = grey.shape
    grid = np.stack([pts[..., 0] / (w - 1) * 2 - 1, pts[..., 1] / (h - 1) * 2 - 1], -1)  # (P, W, L, 2)
    image = torch.from_numpy(1.0 - np.asarray(grey, np.float32))[None, None]
    g = torch.from_numpy(grid.astype(np.float32)).reshape(1, -1, STRIP_LENGTH, 2)
    out = torch.nn.functional.grid_sample(image, g, mode="bilinear", padding_mode="zeros", align_corners=True)
    return out.reshape(len(pairs), 1, STRIP_WIDTH, STRIP_LENGTH)


class StripNet(nn.Module):
    """Convolutions on the strip, pooled across it by max and along it by mean, max and min,
    then a head on those and ``extra`` per-pair features."""

    def __init__(self, extra: int):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(1, 16, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
            nn.Conv2d(16, 32, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
            nn.Conv2d(32, 64, 3, padding=1), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(3 * 64 + extra, 64), nn.ReLU(), nn.Linear(64, 1))

    def forward(self, strip: torch.Tensor, extra: torch.Tensor) -> torch.Tensor:
        f = self.conv(strip).amax(dim=2)  # (N, 64, L'): across the strip, the strongest
        pooled = torch.cat([f.mean(dim=2), f.amax(dim=2), f.amin(dim=2)], 1)
        return self.head(torch.cat([pooled, extra], 1)).squeeze(1)


def fit_strip_net(x: torch.Tensor, e: torch.Tensor, y: np.ndarray, epochs: int, seed: int = 0) -> StripNet:
    """Adam on the class-balanced logistic loss, batches of 256."""
    torch.manual_seed(seed)
    net = StripNet(e.shape[1])
    t = torch.from_numpy((y > 0).astype(np.float32))
    pos_weight = torch.tensor(float((t == 0).sum()) / max(float(t.sum()), 1.0))
    loss_fn = nn.BCEWithLogitsLoss(pos_weight=pos_weight)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        order = torch.randperm(len(t), generator=g)
        for k in range(0, len(t), 256):
            idx = order[k:k + 256]
            opt.zero_grad()
            loss = loss_fn(net(x[idx], e[idx]), t[idx])
            loss.backward()
            opt.step()
    return net.eval()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("per", type=int, help="images per training subset")
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--variants", default="fused,strip", help="network variants: fused (with SVM7's features), strip")
    p.add_argument("--out", default=None, help="append the rows to this JSONL file")
    args = p.parse_args(argv)
    cfg = load_config(ROOT / "configs" / f"{args.split}.yaml")
    samples = load_dataset(cached_split(args.split, cfg))
    train, _ = split_subsets(args.split)
    model = load_default_model(args.split)
    pick = [s for sub in train for s in [x for x in samples if x.label.subset == sub][:args.per]]
    images = [load_grey(s.image_path) for s in pick]
    detections = [detect_joints(model.joints, g, model.config) for g in tqdm(images, desc="joints", unit="image")]
    data = pair_samples(images, [s.label for s in pick], detections, model.bodies.geodesic, progress=True)
    x7, y = data.features("svm7")
    strip = torch.cat([strips(g, xy, all_pairs(len(xy))[s]) for g, xy, s in
                       zip(images, data.joints, data.scored)])
    lengths = np.concatenate([np.linalg.norm(xy[pr[s, 1]] - xy[pr[s, 0]], axis=1) / math.hypot(*g.shape)
                              for g, xy, s, pr in ((g, xy, s, all_pairs(len(xy))) for g, xy, s in
                                                   zip(images, data.joints, data.scored))])
    pair_subset = np.concatenate([[s.label.subset] * int(sc.sum()) for s, sc in zip(pick, data.scored)])
    image_subset = np.array([s.label.subset for s in pick])
    print(f"{args.split}: {len(pick)} images, {len(y)} pairs, {int((y > 0).sum())} true", flush=True)

    def part(keep: np.ndarray) -> PairSamples:
        idx = np.nonzero(keep)[0]
        return PairSamples(*[[getattr(data, f)[i] for i in idx] for f in PairSamples.__dataclass_fields__])

    variants = ["svm7"] + args.variants.split(",")
    scores = {v: np.zeros(len(y)) for v in variants}
    seconds = {v: 0.0 for v in variants}
    for held in tqdm(train, desc="held-out subsets", unit="subset"):
        test, fit = pair_subset == held, pair_subset != held
        t0 = time.perf_counter()
        detector, _ = fit_body_detector(part(image_subset != held), "svm7")
        scores["svm7"][test] = detector.confidence(x7[test])
        seconds["svm7"] += time.perf_counter() - t0
        mean, std = x7[fit].mean(0), np.where(x7[fit].std(0) > 1e-12, x7[fit].std(0), 1.0)
        for v in variants[1:]:
            extra = lengths[:, None] if v == "strip" else np.concatenate([(x7 - mean) / std, lengths[:, None]], 1)
            e = torch.from_numpy(extra.astype(np.float32))
            t0 = time.perf_counter()
            net = fit_strip_net(strip[fit], e[fit], y[fit], args.epochs)
            with torch.no_grad():
                scores[v][test] = net(strip[test], e[test]).numpy()
            seconds[v] += time.perf_counter() - t0
    rows = []
    for v in variants:
        per = [average_precision(scores[v][pair_subset == s], y[pair_subset == s] > 0,
                                 int((y[pair_subset == s] > 0).sum())) for s in train]
        row = {"split": args.split, "per": args.per, "method": v, "epochs": args.epochs if v != "svm7" else None,
               "pairs": int(len(y)), "true_pairs": int((y > 0).sum()),
               "pooled_ap": round(average_precision(scores[v], y > 0, int((y > 0).sum())), 4),
               "mean_subset_ap": round(float(np.nanmean(per)), 4),
               "subset_ap": {s: round(float(a), 4) for s, a in zip(train, per)},
               "fit_seconds": round(seconds[v], 1)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.out:
        with open(args.out, "a") as f:
            for row in rows:
                f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
