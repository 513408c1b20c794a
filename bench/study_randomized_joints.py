"""Does the randomized family teach the joint detector anything the held-out drawings need?

    python bench/study_randomized_joints.py [--split textbook|sketch] [--train 42] [--randomized 0 42 126]
        [--config configs/SPLIT.yaml]

Trains the config's joint detector (g1, with its foreground filter h1) on ``--train`` images of
the split's *training* families or sketchers, alone and with each number of randomized images added
(:mod:`linknet.data.render.randomized`, drawn as files and read at working scale as ``linknet
recognize`` reads them), and scores each detector's joints on the held-out subsets of the split
(the judge), on the plotting-library probe and on ``../shared/realworld`` (reported, never used
to choose): joint AP and the recall of true joints by any candidate, as ``evaluate.py`` scores
them. One JSON row per detector.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.config import load_config  # noqa: E402
from linknet.data.datasets import cached_split, generate_randomized, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth  # noqa: E402
from linknet.evaluation.protocol import detection_summary, joint_record  # noqa: E402
from linknet.pipeline import at_working_scale as working_scale  # noqa: E402
from linknet.pipeline import detect_joints, train_joints  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402

REALWORLD = ROOT.parent / "shared" / "realworld"
PROBE = ROOT / "data" / "probe-plot_dashed_frame"


def at_working_scale(samples):
    """``(grey, label)`` of each sample as recognition sees it (:func:`linknet.pipeline.at_working_scale`)."""
    return list(zip(*working_scale(samples))) if samples else []


def score(detector, config, samples) -> dict:
    """Joint AP (pooled) and the share of true joints with a candidate in the match radius."""
    records, found, total = [], 0, 0
    for s in samples:
        prep = prepare_image(s.image_path)
        xy, conf = detect_joints(detector, prep.grey, config)
        xy = prep.to_input(xy)
        truth = scoring_truth(s.label)
        radius = match_radius(s.label.width, s.label.height)
        rec, pred_to_true = joint_record(xy, conf, truth, radius)
        records.append((s.label.subset or "all", rec))
        found += len({int(t) for t in pred_to_true if t >= 0})
        total += truth.linkage.num_joints
    summary = detection_summary(records)
    return {"ap": summary["ap"], "recall": found / max(total, 1), "images": len(samples)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--split", choices=["textbook", "sketch"], default="textbook")
    p.add_argument("--config", default=None, help="default: configs/SPLIT.yaml")
    p.add_argument("--train", type=int, default=42, help="images of the training families")
    p.add_argument("--randomized", type=int, nargs="+", default=[0, 42, 126], help="randomized images added")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    config = load_config(args.config or str(ROOT / "configs" / f"{args.split}.yaml"))
    samples = load_dataset(cached_split(args.split, config, progress=True))
    _, held_out = split_subsets(args.split)
    train = [s for s in samples if s.label.subset not in held_out]
    train = [train[k] for k in np.random.default_rng(args.seed).permutation(len(train))[:args.train]]
    tests = {"held_out_subsets": [s for s in samples if s.label.subset in held_out],
             "probe_plot_dashed_frame": load_dataset(PROBE) if PROBE.is_dir() else [],
             "realworld (report only)": load_dataset(REALWORLD)}
    base = at_working_scale(train)
    with tempfile.TemporaryDirectory() as tmp:
        extra_all = at_working_scale(load_dataset(generate_randomized(Path(tmp) / "r", config, max(args.randomized),
                                                                      seed=1000 + args.seed, progress=True)))
        for count in args.randomized:
            data = base + extra_all[:count]
            t0 = time.perf_counter()
            detector = train_joints([g for g, _ in data], [lab for _, lab in data], config)
            row = {"split": args.split, "train": len(base), "randomized": count,
                   "train_seconds": time.perf_counter() - t0}
            for name, test in tests.items():
                if test:
                    row[name] = score(detector, config, test)
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
