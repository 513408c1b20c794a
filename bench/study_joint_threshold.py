"""Joint proposal threshold on TRAINING families (never test, never real world): recall and detections.

    python bench/study_joint_threshold.py textbook|sketch
"""
import sys, numpy as np, torch
from linknet.config import load_config
from linknet.data import cached_split, split_subsets
from linknet.labels import load_dataset
from linknet.metrics import match_radius, match_joints, scoring_truth
from linknet.foreground import foreground_mask, filter_by_mask
from linknet.recognize import load_default_model
from linknet.fileio import load_grey
split=sys.argv[1]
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
