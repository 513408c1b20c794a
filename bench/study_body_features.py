"""Body methods on TRAINING families (never test, never real world): leave-one-subset-out pair AP.

    python bench/study_body_features.py textbook|sketch IMAGES_PER_SUBSET [METHODS]

The shipped model detects the joints of the first IMAGES_PER_SUBSET images of every training
subset; for each subset, a body detector of each method is fitted on the pairs of the other
subsets and scores this one's. Prints the pooled AP over all held-out pairs and the mean of the
per-subset APs (how SVM6 and SVM7 were chosen; see README).
"""
import argparse
import sys

import numpy as np

from linknet.config import load_config
from linknet.data.datasets import cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import average_precision
from linknet.fileio import load_grey
from linknet.interface.recognize import load_default_model
from linknet.pipeline import detect_joints
from linknet.vision.bodies import PairSamples, fit_body_detector, pair_samples


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("per", type=int, help="images per training subset")
    p.add_argument("methods", nargs="?", default="svm4,svm6,svm7")
    args = p.parse_args(argv)
    split, per = args.split, args.per
    methods = args.methods.split(",")
    cfg = load_config(f"configs/{split}.yaml")
    samples = load_dataset(cached_split(split, cfg))
    train, _ = split_subsets(split)
    model = load_default_model(split)
    pick = [s for sub in train for s in [x for x in samples if x.label.subset == sub][:per]]
    images = [load_grey(s.image_path) for s in pick]
    detections = [detect_joints(model.joints, g, model.config) for g in images]
    data = pair_samples(images, [s.label for s in pick], detections, model.bodies.geodesic, progress=True)
    subset = np.array([s.label.subset for s in pick])


    def part(keep: np.ndarray) -> PairSamples:
        idx = np.nonzero(keep)[0]
        return PairSamples(*[[getattr(data, f)[i] for i in idx] for f in PairSamples.__dataclass_fields__])


    for method in methods:
        confs, truths, per_subset = [], [], []
        for held in train:
            detector, _ = fit_body_detector(part(subset != held), method)
            x, y = part(subset == held).features(method)
            c = detector.confidence(x)
            confs.append(c), truths.append(y > 0)
            per_subset.append(average_precision(c, y > 0, int((y > 0).sum())))
        c, t = np.concatenate(confs), np.concatenate(truths)
        print(f"{split} {method}: pooled pair AP {average_precision(c, t, int(t.sum())):.3f}, "
              f"mean over subsets {np.nanmean(per_subset):.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
