"""Choose the ground detector's windows and penalty on the training subsets only.

    python bench/study_ground.py textbook|sketch [--images 200] [--scales 2,3 2] [--l2 0.01 0.03 0.1]
    python bench/study_ground.py textbook --whole [--count 24] [--drawn 0 0.5]

Reads the split's cached training images (families or sketchers; the held-out ones and the real
drawings take no part), detects their joints with the shipped model of the split, and for each
setting fits the ground detector (:mod:`linknet.vision.ground`) leaving one training family (or
sketcher) out at a time: the ground AP and the calibration error of the out-of-family scores,
over every detection and every true joint no detection found. One JSON row a setting.

``--whole``: the whole mechanism with the shipped textbook model on new images of the training
families (seed 777, as ``bench/study_drawn_frame.py`` draws them), each drawn three ways: the
frame dashed and no ground symbols, the frame solid and no ground symbols, and the family's own
look (with its symbols). Per look: top-1 (edges right) and top-1 with the pivots right, without
the ground evidence and with it for each threshold of ``--drawn``
(:data:`linknet.pipeline.SYMBOLS_DRAWN`: below it everywhere, a drawing has no ground symbols
and the evidence is left out; 0: always used).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from linknet.calibration import Platt, expected_calibration_error  # noqa: E402
from linknet.config import load_config  # noqa: E402
from linknet.data.datasets import cached_split, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import average_precision  # noqa: E402
from linknet.fileio import load_grey  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import detect_joints  # noqa: E402
from linknet.vision.ground import GroundDetector, ground_points, ground_samples  # noqa: E402
from linknet.vision.joints import fit_logistic  # noqa: E402
from linknet import pipeline  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("--images", type=int, default=200, help="at most this many training images")
    p.add_argument("--scales", nargs="+", default=["2,3", "2"], help="context windows, in joint windows")
    p.add_argument("--l2", type=float, nargs="+", default=[0.01, 0.03, 0.1])
    p.add_argument("--net", action="store_true",
                   help="also each setting with the pin network's ground logit at the point as a feature")
    p.add_argument("--whole", action="store_true", help="the whole mechanism on the three looks")
    p.add_argument("--count", type=int, default=24, help="--whole: new images of each look")
    p.add_argument("--drawn", type=float, nargs="+", default=[0.0, 0.5], help="--whole: SYMBOLS_DRAWN values")
    args = p.parse_args(argv)
    if args.whole:
        return whole(args)
    config = load_config(ROOT / "configs" / f"{args.split}.yaml")
    model = load_default_model(args.split)
    families, _ = split_subsets(args.split)
    samples = [s for s in load_dataset(cached_split(args.split, config)) if s.label.subset in families]
    samples = [samples[i] for i in np.random.default_rng(0).permutation(len(samples))[:args.images]]
    greys = [load_grey(s.image_path) for s in tqdm(samples, desc="images", unit="image")]
    labels = [s.label for s in samples]
    detections = [detect_joints(model.joints, g, model.config) for g in tqdm(greys, desc="joints", unit="image")]
    family = np.array([families.index(s.label.subset) for s in samples])
    net_logits = None
    if args.net:
        net = model.joints.net
        net_logits = torch.as_tensor(np.concatenate([
            ground_logits(net.maps(g)[3], ground_points(lab, xy)[0])
            for g, lab, (xy, _) in zip(tqdm(greys, desc="pin network", unit="image"), labels, detections)]))
    for scales, with_net in ((s, n) for s in args.scales for n in ((False, True) if args.net else (False,))):
        t0 = time.perf_counter()
        detector = GroundDetector(scales=tuple(float(v) for v in scales.split(",")))
        xs, ys = ground_samples(detector, greys, labels, detections)
        x, y = torch.cat(xs).float(), np.concatenate(ys)
        if with_net:
            x = torch.cat([x, net_logits.float()[:, None]], 1)
        which = np.concatenate([np.full(len(v), f) for v, f in zip(ys, family)])
        target = torch.as_tensor(y, dtype=torch.float32)
        for l2 in args.l2:
            scores = np.zeros(len(y))
            for f in np.unique(which):
                inside = torch.as_tensor(which == f)
                w, b = fit_logistic(x[~inside], target[~inside], l2, 200)
                scores[which == f] = (x[inside] @ w + b).double().numpy()
            platt = Platt.fit(scores, y)
            print(json.dumps({"split": args.split, "images": len(samples), "scales": scales, "l2": l2,
                              "net": with_net,
                              "samples": len(y), "ground": int(y.sum()),
                              "leave_family_out_ap": round(average_precision(scores, y, int(y.sum())), 4),
                              "ece": round(expected_calibration_error(platt(scores), y), 4),
                              "seconds": round(time.perf_counter() - t0, 1)}), flush=True)
    return 0


def ground_logits(ground_map: torch.Tensor, xy: np.ndarray) -> np.ndarray:
    """The pin network's ground logit at the cell of each point ``(K, 2)``."""
    from linknet.vision.learned import STRIDE

    h, w = ground_map.shape
    cells = np.rint((np.asarray(xy, np.float64).reshape(-1, 2) + 0.5) / STRIDE).astype(int)
    return ground_map[np.clip(cells[:, 1], 0, h - 1), np.clip(cells[:, 0], 0, w - 1)].double().numpy()


def whole(args) -> int:
    from dataclasses import replace

    from study_drawn_frame import LOOKS, MECHANISMS, drawn, pivots_right

    from linknet.data.labels import Label
    from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct
    from linknet.fileio import save_image
    from linknet.vision.prepare import prepare_image

    model = load_default_model(args.split)
    off = replace(model, config=replace(model.config, optimizer=replace(model.config.optimizer, ground_evidence=False)))
    families, _ = split_subsets(args.split)
    variants = [("without", off, None)] + [(f"drawn {t}", model, t) for t in args.drawn]
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for look in LOOKS:
            row = {"split": args.split, "look": look, "images": 0}
            for k in tqdm(range(args.count), desc=look, unit="image"):
                rgb, linkage, frames = drawn(families[k % len(families)], MECHANISMS[k % len(MECHANISMS)], look, k)
                path = Path(tmp) / f"{look}_{k}.png"
                save_image(path, rgb)
                prep = prepare_image(path)
                label = Label(image=path.name, width=rgb.shape[1], height=rgb.shape[0], linkage=linkage,
                              extra={"ground_ground_edges": [list(e) for e in frames]})
                truth, radius = scoring_truth(label), match_radius(rgb.shape[1], rgb.shape[0])
                row["images"] += 1
                for name, m, threshold in variants:
                    if threshold is not None:
                        pipeline.SYMBOLS_DRAWN = threshold
                    top = pipeline.recognize_image(m, prep).solutions[0]
                    right = solution_correct(top.linkage, truth, radius)
                    row[f"top1 {name}"] = row.get(f"top1 {name}", 0) + int(right)
                    row[f"pivots {name}"] = row.get(f"pivots {name}", 0) + int(right and pivots_right(top, truth, radius))
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
