"""Where body AP is lost on an evaluation's test subsets: missed joints, false joints, or pairs.

    python bench/study_body_ceiling.py EVAL_OUT [METHODS]

EVAL_OUT is the ``--out`` folder of a finished ``python evaluate.py --split S`` (its
``cache/SUBSET/detectors.pt`` hold the detectors trained without each test subset); METHODS are
body methods of its CSVM+FG combinations (default ``SVM4,SVM7``). Per test subset it prints:

* ``AP``: the body AP of the evaluation (every pair of the CSVM+FG detections);
* ``reachable``: the true edges both of whose joints were detected, of all true edges;
* ``AP true pairs``: the AP over the pairs of two detections that both match true joints,
  against the reachable edges (what is left with the false joints taken away);
* ``AP truth``: the body detector scoring every pair of the labelled joints themselves, each
  given the median confidence of the image's positive detections (perfect joint detection).

Evaluation only: it trains nothing and chooses nothing.
"""
import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from linknet.config import config_from_dict
from linknet.data.datasets import cached_split
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import average_precision, match_radius, pair_truth, scoring_truth
from linknet.evaluation.protocol import cached_detectors, joint_record
from linknet.fileio import load_grey


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("eval_out", type=Path, help="the --out folder of a finished evaluate.py --split run")
    p.add_argument("methods", nargs="?", default="SVM4,SVM7", help="body methods of its CSVM+FG combinations")
    args = p.parse_args(argv)
    out = args.eval_out
    methods = args.methods.split(",")
    cfg = config_from_dict(yaml.safe_load((out / "config.yaml").read_text()), str(out / "config.yaml"))
    samples = load_dataset(cached_split(cfg.data.split, cfg))
    for subset in sorted(p.name for p in (out / "cache").iterdir() if (p / "detectors.pt").is_file()):
        detectors = cached_detectors(out / "cache" / subset / "detectors.pt", [], cfg, log=print, subset=subset)
        images = [(load_grey(s.image_path), s.label) for s in samples if s.label.subset == subset]
        for method in methods:
            stages = detectors.stages(cfg, "CSVM+FG", method)
            rows = {"all": [[], [], 0], "true pairs": [[], [], 0], "truth": [[], [], 0]}
            reachable = total = 0
            for grey, label in images:
                truth = scoring_truth(label)
                edges = list(truth.required_edges)
                xy, conf = stages.detect(grey)
                _, p2t = joint_record(xy, conf, truth, match_radius(label.width, label.height))
                pairs, pc = stages.score_pairs(grey, xy, conf)
                pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
                tp, scored = pair_truth(pairs, p2t, edges, confidence=pc)  # scored: not on extra points
                found = set(p2t[p2t >= 0].tolist())
                hit = sum(1 for i, j in edges if i in found and j in found)
                reachable, total = reachable + hit, total + len(edges)
                both = (p2t[pairs[:, 0]] >= 0) & (p2t[pairs[:, 1]] >= 0) if len(pairs) else np.zeros(0, bool)
                for key, keep, n in (("all", scored, len(edges)), ("true pairs", both, hit)):
                    rows[key][0].append(pc[keep]), rows[key][1].append(tp[keep])
                    rows[key][2] += n
                joints = np.asarray(truth.linkage.joints, np.float64)
                level = float(np.median(conf[conf > 0])) if (conf > 0).any() else 1.0
                gpairs, gpc = stages.score_pairs(grey, joints, np.full(len(joints), level))
                gtp, _ = pair_truth(gpairs, np.arange(len(joints)), edges, confidence=gpc)
                rows["truth"][0].append(gpc), rows["truth"][1].append(gtp)
                rows["truth"][2] += len(edges)
            ap = {k: average_precision(np.concatenate(c), np.concatenate(t), n) for k, (c, t, n) in rows.items()}
            print(f"{subset:16s} {method}: AP {ap['all']:.2f}  reachable {reachable}/{total}  "
                  f"AP true pairs {ap['true pairs']:.2f}  AP truth {ap['truth']:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
