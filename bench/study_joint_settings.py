"""Joint detector settings on TRAINING families (never test, never real world).

    python bench/study_joint_settings.py textbook|sketch TRAIN_IMAGES TEST_IMAGES [VARIANTS]

For each training subset, a CSVM joint detector is trained on TRAIN_IMAGES images drawn (seeded)
from the other training subsets and detects the first TEST_IMAGES images of this one (with the
foreground filter); prints the CSVM+FG AP per held-out subset and their mean, per variant.
Variants change the split's config (``base``: the config as it is; ``base1``: trained at one
scale, the paper's way; ``scales``: at 0.8x, 1x and 1.25x).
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

VARIANTS = {"base": {}, "rounds2": {"hard_negative_rounds": 2}, "hard120": {"hard_negatives_per_image": 120},
            "neg120": {"negatives_per_image": 120}, "ctx24": {"context_scales": (2.0, 4.0)},
            "ctx1525": {"context_scales": (1.5, 2.5)},
            "th075": {"proposal_threshold": -0.75}, "th1": {"proposal_threshold": -1.0},
            "th125": {"proposal_threshold": -1.25}, "scales": {"scales": (0.8, 1.0, 1.25)},
            "base1": {"scales": (1.0,)}}
# Every variant but "base" and "scales" trains at one scale (how the README's numbers were taken).
VARIANTS = {name: ({"scales": (1.0,)} | v if name not in ("base", "scales") else v) for name, v in VARIANTS.items()}
DETECTION_ONLY = {"proposal_threshold"}  # variants differing only in these share the trained detectors


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("n_train", type=int, help="training images per held-out subset")
    p.add_argument("n_test", type=int, help="test images per held-out subset")
    p.add_argument("names", nargs="?", default=",".join(VARIANTS), help="variants, comma-separated")
    args = p.parse_args(argv)
    split, n_train, n_test = args.split, args.n_train, args.n_test
    names = args.names.split(",")
    cfg = load_config(f"configs/{split}.yaml")
    samples = load_dataset(cached_split(split, cfg))
    train_subsets, _ = split_subsets(split)
    pool = [s for s in samples if s.label.subset in train_subsets]
    grey: dict = {}
    detectors: dict = {}


    def load(sample):
        if sample.name not in grey:
            grey[sample.name] = load_grey(sample.image_path)
        return grey[sample.name]


    for name in names:
        joints = replace(cfg.joints, method="csvm", foreground=True, **VARIANTS[name])
        config = replace(cfg, joints=joints)
        aps = []
        for held in train_subsets:
            others = [s for s in pool if s.label.subset != held]
            chosen = np.random.default_rng(0).choice(len(others), n_train, replace=False)
            train = [others[i] for i in sorted(chosen)]
            test = [s for s in pool if s.label.subset == held][:n_test]
            trained = tuple(sorted((k, v) for k, v in VARIANTS[name].items() if k not in DETECTION_ONLY))
            if (held, trained) not in detectors:
                detectors[held, trained] = train_joint_detector([load(s) for s in train], [s.label for s in train],
                                                                joints, cfg.features, seed=0)
            detector = detectors[held, trained]
            confs, tps, num_true = [], [], 0
            for s in test:
                xy, conf = detect_joints(detector, load(s), config, use_context=True)
                truth = scoring_truth(s.label)
                m = match_joints(xy, conf, truth.linkage.joints, match_radius(s.label.width, s.label.height), truth.ignore_xy)
                confs.append(np.asarray(conf)[m.scored]), tps.append(m.is_tp[m.scored])
                num_true += m.num_true
            aps.append(average_precision(np.concatenate(confs), np.concatenate(tps), num_true))
        print(f"{split} {name}: CSVM+FG AP per held-out subset {np.round(aps, 2).tolist()}, mean {np.mean(aps):.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
