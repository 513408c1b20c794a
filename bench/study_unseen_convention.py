"""How much of a subset's joint AP gap is its unseen drawing convention? A diagnostic, not a tuning.

    python bench/study_unseen_convention.py textbook|sketch SUBSET [TRAIN_IMAGES] [SEEN]

Trains two CSVM joint detectors of TRAIN_IMAGES images each (default 30, at one scale): one drawn
(seeded) from the split's training subsets only, one with SEEN (default 7) of those replaced by
the first SEEN images of SUBSET. Both detect the remaining images of SUBSET (with the foreground
filter) and the CSVM+FG AP of each is printed. When SUBSET is a test subset this trains on some of
its images, so nothing here may choose a setting: the held-out numbers of the README come from
evaluate.py, which never does. It tells a detector that cannot represent a convention from one
that has never seen it.
"""
import argparse
import sys
from dataclasses import replace

import numpy as np

from linknet.config import load_config
from linknet.data.datasets import cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import average_precision, match_joints, match_radius, scoring_truth
from linknet.fileio import load_grey
from linknet.pipeline import detect_joints
from linknet.vision.joints import train_joint_detector


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("subset")
    p.add_argument("n_train", type=int, nargs="?", default=30)
    p.add_argument("n_seen", type=int, nargs="?", default=7)
    args = p.parse_args(argv)
    split, subset, n_train, n_seen = args.split, args.subset, args.n_train, args.n_seen
    cfg = load_config(f"configs/{split}.yaml")
    cfg = replace(cfg, joints=replace(cfg.joints, method="csvm", foreground=True, scales=(1.0,)))
    samples = load_dataset(cached_split(split, cfg))
    train_subsets, _ = split_subsets(split)
    pool = [s for s in samples if s.label.subset in train_subsets and s.label.subset != subset]
    own = [s for s in samples if s.label.subset == subset]
    if len(own) <= n_seen:
        sys.exit(f"study_unseen_convention: subset {subset!r} has {len(own)} images, needs more than {n_seen}")
    test = own[n_seen:]
    chosen = sorted(np.random.default_rng(0).choice(len(pool), n_train, replace=False))
    for name, seen in (("unseen", 0), (f"seen {n_seen}", n_seen)):
        train = [pool[i] for i in chosen[: n_train - seen]] + own[:seen]
        detector = train_joint_detector([load_grey(s.image_path) for s in train], [s.label for s in train],
                                        cfg.joints, cfg.features, seed=0)
        confs, tps, num_true = [], [], 0
        for s in test:
            xy, conf = detect_joints(detector, load_grey(s.image_path), cfg, use_context=True)
            truth = scoring_truth(s.label)
            m = match_joints(xy, conf, truth.linkage.joints, match_radius(s.label.width, s.label.height), truth.ignore_xy)
            confs.append(np.asarray(conf)[m.scored]), tps.append(m.is_tp[m.scored])
            num_true += m.num_true
        ap = average_precision(np.concatenate(confs), np.concatenate(tps), num_true)
        print(f"{split} {subset} {name}: CSVM+FG AP on its last {len(test)} images {ap:.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
