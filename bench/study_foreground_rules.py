"""Rule-line removal in the foreground filter (axes, frames, grid lines): joint AP and true joints
dropped, per family, with the shipped models (CSVM joints; the textbook model never saw the test
families, the sketch model never saw the test sketchers).

    python bench/study_foreground_rules.py textbook|sketch [length ...]

``length`` is ``foreground.rules`` (0 = the paper's filter); default 0 0.5.
"""
import argparse
import sys
from collections import defaultdict

import numpy as np

from linknet.config import load_config
from linknet.data.datasets import cached_split
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import average_precision, match_joints, match_radius, scoring_truth
from linknet.fileio import load_grey
from linknet.interface.recognize import load_default_model
from linknet.vision.foreground import filter_by_mask, foreground_mask


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("lengths", nargs="*", type=float, default=[0.0, 0.5], help="foreground.rules values")
    args = p.parse_args(argv)
    split, lengths = args.split, args.lengths
    cfg = load_config(f"configs/{split}.yaml")
    samples = load_dataset(cached_split(split, cfg))
    model = load_default_model(split)
    fg = model.config.foreground
    found = {r: defaultdict(lambda: [[], [], 0, 0]) for r in lengths}  # conf, tp, num_true, dropped
    for s in samples:
        g = load_grey(s.image_path)
        t = scoring_truth(s.label)
        radius = match_radius(s.label.width, s.label.height)
        xy, conf = model.joints.detect(g, use_context=True, threshold=model.config.joints.proposal_threshold)
        before = match_joints(xy, conf, t.linkage.joints, radius, t.ignore_xy).is_tp.sum()
        for r in lengths:
            mask = foreground_mask(g, fg.saturate, fg.dilate, fg.fill_holes, fg.small_holes, rules=r)
            kxy, kc = filter_by_mask(xy, conf, mask)
            m = match_joints(kxy, kc, t.linkage.joints, radius, t.ignore_xy)
            rec = found[r][s.label.subset]
            rec[0] += list(kc[m.scored]); rec[1] += list(m.is_tp[m.scored]); rec[2] += m.num_true
            rec[3] += int(before - m.is_tp.sum())
    for r in lengths:
        aps = {sub: average_precision(np.array(c), np.array(tp, bool), n) for sub, (c, tp, n, _) in found[r].items()}
        dropped = sum(v[3] for v in found[r].values())
        print(f"rules {r}: dropped true joints {dropped}; " +
              " ".join(f"{sub} {ap:.3f}" for sub, ap in sorted(aps.items())) + f"; mean {np.mean(list(aps.values())):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
