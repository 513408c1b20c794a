"""How the fusion of the HOG and learned pin detectors should be fitted (issue 15).

    python bench/study_fusion_fit.py [--split textbook|sketch] [--images 42] [--floors -2 -4 -6 -inf]

``train.py`` fits the fusion's logistic with the final HOG detector's scores on its own
training images, which are higher there than on new images, so the fit trusts the HOG score
too much and a candidate only the network sees falls under the floor. Here the same fit is made
two ways on ``--images`` images of the split's training subsets: in sample (as train.py does)
and out of fold (5 HOG detectors, each trained on the other folds, as the body detector's
stacking trains them). Each weight set is then scored, with each floor, on the training images
out of fold (where a floor may be chosen) and on the held-out subsets (the judges) with the
shipped model's HOG detector and network: joint AP, recall and candidates an image. One JSON row
per (fit, floor).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.data.datasets import cached_split, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import match_joints, match_radius  # noqa: E402
from linknet.evaluation.protocol import detection_record, detection_summary  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import at_working_scale, build_stages, fold_config, train_joints  # noqa: E402
from linknet.vision.foreground import foreground_mask  # noqa: E402
from linknet.vision.learned import FusedJointDetector, fit_fusion  # noqa: E402


def score(fused: FusedJointDetector, floor: float, greys, labels, merged) -> dict:
    """Joint AP, recall and candidates an image of the merged candidates kept by ``floor``."""
    records, found, total, count = [], 0, 0, 0
    for grey, lab, (xy, h, n, proposed) in zip(greys, labels, merged):
        conf = fused.score(h, n)
        keep = proposed | (conf > floor)
        m = match_joints(xy[keep], conf[keep], lab.linkage.joints, match_radius(*grey.shape[::-1]),
                         np.asarray(lab.extra_points, np.float64).reshape(-1, 2))
        records.append((lab.subset or "all", detection_record(conf[keep], m.is_tp, m.scored, m.num_true)))
        found += len({int(t) for t in m.pred_to_true if t >= 0})
        total += m.num_true
        count += int(keep.sum())
    return {"ap": detection_summary(records)["ap"], "recall": found / max(total, 1),
            "candidates_per_image": count / max(len(greys), 1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--split", choices=["textbook", "sketch"], default="textbook")
    p.add_argument("--images", type=int, default=42)
    p.add_argument("--folds", type=int, default=5)
    p.add_argument("--floors", type=float, nargs="+", default=[-2.0, -4.0, -6.0, -np.inf])
    p.add_argument("--out", default=str(ROOT / "docs" / "results" / "learned" / "fusion_fit.jsonl"))
    args = p.parse_args(argv)
    model = load_default_model(args.split)
    if not isinstance(model.joints, FusedJointDetector):
        raise SystemExit("the shipped model has no pin network")
    hog, net, config = model.joints.hog, model.joints.net, model.config
    stages = build_stages(config, hog)

    def parts(fused, grey):
        mask = foreground_mask(grey, **stages.foreground) if stages.foreground is not None else None
        return fused.parts(grey, mask, stages.use_context, stages.proposal_threshold)

    samples = load_dataset(cached_split(args.split, config, progress=True))
    _, held_out = split_subsets(args.split)
    train = [s for s in samples if s.label.subset not in held_out]
    train = [train[k] for k in np.random.default_rng(0).permutation(len(train))[:args.images]]
    greys, labels = at_working_scale(train)
    fits = {"in_sample": fit_fusion(hog, net, greys, labels, parts, config.evaluate.match_radius)[0]}
    fold = np.arange(len(greys)) % args.folds
    oof_greys, oof_labels, oof_hogs = [], [], []
    for k in range(args.folds):
        rest = [i for i in range(len(greys)) if fold[i] != k]
        det = train_joints([greys[i] for i in rest], [labels[i] for i in rest], fold_config(config))
        for i in np.flatnonzero(fold == k):
            oof_greys.append(greys[i])
            oof_labels.append(labels[i])
            oof_hogs.append(det)
    # each image's parts with its own fold's HOG detector: fit_fusion calls parts(fused, grey)
    by_image = {id(g): h for g, h in zip(oof_greys, oof_hogs)}

    def oof_parts(fused, grey):
        return parts(FusedJointDetector(by_image[id(grey)], fused.net), grey)

    fits["out_of_fold"] = fit_fusion(hog, net, oof_greys, oof_labels, oof_parts, config.evaluate.match_radius)[0]
    test_greys, test_labels = at_working_scale([s for s in samples if s.label.subset in held_out])
    sets = {"held_out": (test_greys, test_labels, [parts(FusedJointDetector(hog, net), g) for g in test_greys]),
            # the training images out of fold: where a floor may be chosen
            "train_out_of_fold": (oof_greys, oof_labels,
                                  [oof_parts(FusedJointDetector(hog, net), g) for g in oof_greys])}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for name, weights in fits.items():
        fused = FusedJointDetector(hog, net, weights)
        for floor in args.floors:
            row = {"split": args.split, "fit": name, "weights": list(weights), "floor": floor,
                   "fit_images": len(greys)}
            for set_name, (gs, labs, merged) in sets.items():
                row[set_name] = score(fused, floor, gs, labs, merged)
            print(json.dumps(row), flush=True)
            with open(out, "a") as f:
                f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
