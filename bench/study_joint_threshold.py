"""Joint proposal threshold on TRAINING families (never test, never real world): recall and detections.

    python bench/study_joint_threshold.py textbook|sketch
"""
import argparse
import sys

import torch

from linknet.config import load_config
from linknet.data.datasets import cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import match_joints, match_radius, scoring_truth
from linknet.fileio import load_grey
from linknet.interface.recognize import load_default_model
from linknet.vision.foreground import filter_by_mask, foreground_mask


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    args = p.parse_args(argv)
    split = args.split
    cfg = load_config(f"configs/{split}.yaml"); samples = load_dataset(cached_split(split, cfg)); train, _ = split_subsets(split)
    model = load_default_model(split); det = model.joints; fg = model.config.foreground
    pick = [s for sub in train for s in [x for x in samples if x.label.subset == sub][-2:]]
    for th in (0.0, -0.5, -1.0):
        tp = n = k = 0
        for s in pick:
            g = load_grey(s.image_path); t = scoring_truth(s.label)
            votes = det.votes(g); rows, cols, conf = det.peaks(votes, *g.shape, threshold=th)
            xy = torch.stack([cols, rows], 1).double().numpy() - 0.5
            xy, c = filter_by_mask(xy, conf.double().numpy(), foreground_mask(g, fg.saturate, fg.dilate, fg.fill_holes, fg.small_holes))
            m = match_joints(xy, c, t.linkage.joints, match_radius(800, 600), t.ignore_xy)
            tp += m.is_tp.sum(); n += len(t.linkage.joints); k += len(xy)
        print(split, th, f"recall {tp/n:.3f} detections/image {k/len(pick):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
