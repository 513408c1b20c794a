"""False joints and the body detector, on TRAINING families (never test, never real world).

    python bench/study_body_false_joints.py textbook|sketch CACHE [VARIANTS]

Out-of-fold joint detections of every training image, as the stacked training makes them
(5 folds, the split config's fold detectors, CSVM+FG; computed once and kept in the file CACHE),
then leave-one-subset-out: for each training subset a body SVM is fitted on the other subsets'
pairs and scores this one's; prints the CSVM+FG joint AP per subset and, per variant, the body AP
per subset and their mean. Variants (``svm4`` or ``svm7``, then a suffix):

* none: the method as shipped;
* ``-truejoints``: an oracle, only the pairs of two detections that match true joints are
  scored (what a perfect false-joint filter would leave);
* ``-factored``: the pair SVM learns only from pairs of two true detections, on the features
  without the joint confidences, and its Platt-calibrated probability is multiplied by both
  joints' probabilities (a logistic fit of the joint confidences on the training detections):
  P(edge) = P(connected | both joints) P(joint i) P(joint j);
* ``-pairnms``: a pair is pushed to the bottom when a pair sharing one of its joints, whose other
  joint lies within 1.5 match radii of its other joint, scores higher (one bar, one pair);
* ``-drop-1`` / ``-drop0``: detections of confidence below -1 / 0 take part in no pair.
"""
import argparse
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch

from linknet.config import load_config
from linknet.data.datasets import cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import IGNORED, average_precision, match_joints, match_radius, pair_truth, scoring_truth
from linknet.fileio import load_grey
from linknet.pipeline import detect_joints, fold_config, train_joints
from linknet.vision.bodies import (
    BODY_METHODS,
    all_pairs,
    fit_pair_svm,
    pair_features,
    pair_samples,
    quadratic_map,
    stacked_joint_detections,
)
from linknet.vision.joints import fit_logistic

VARIANTS = ("svm4", "svm4-truejoints", "svm4-factored", "svm4-pairnms", "svm7", "svm7-truejoints", "svm7-factored",
            "svm7-pairnms", "svm7-drop-1", "svm7-drop0")
# Feature columns of a pair that do not come from its own joints' confidences.
CONDITIONAL = {"svm4": [0, 1], "svm7": [0, 1, 4, 5, 6]}




def load_study(split: str, cache: Path) -> SimpleNamespace:
    """The training images' out-of-fold detections (cached in ``cache``), their pair samples and
    their matches to the labelled joints."""
    cfg = load_config(f"configs/{split}.yaml")
    samples = load_dataset(cached_split(split, cfg))
    train_subsets, _ = split_subsets(split)
    pick = [s for s in samples if s.label.subset in train_subsets]
    images = [load_grey(s.image_path) for s in pick]
    labels = [s.label for s in pick]
    if cache.is_file():
        detections = torch.load(cache, weights_only=False)
    else:
        folds = fold_config(cfg)
        detections, _ = stacked_joint_detections(images, labels, lambda ims, lbs: train_joints(ims, lbs, folds),
                                                 lambda det, grey: detect_joints(det, grey, cfg), 5, cfg.train.seed, True)
        torch.save(detections, cache)
    geodesic = {"scale": cfg.bodies.geodesic_scale, "intensity_floor": cfg.bodies.intensity_floor,
                "paper_white": cfg.bodies.paper_white}
    data = pair_samples(images, labels, detections, geodesic, progress=True)
    subset = np.array([lb.subset for lb in labels])
    truths = [scoring_truth(lb) for lb in labels]
    matched = [match_joints(xy, c, t.linkage.joints, match_radius(lb.width, lb.height), t.ignore_xy).pred_to_true
               for (xy, c), t, lb in zip(detections, truths, labels)]
    pairs = [all_pairs(len(c)) for _, c in detections]
    return SimpleNamespace(data=data, subset=subset, truths=truths, matched=matched, pairs=pairs, labels=labels,
                           detections=detections)


def features(st, n: int, method: str) -> np.ndarray:
    return pair_features(st.data.time[n], st.data.distance[n], st.data.joint_confidence[n], method,
                         st.data.through[n], st.data.segment[n])


def fit(x: np.ndarray, y: np.ndarray, quadratic: bool):
    """The body SVM of linknet.vision.bodies (balanced, standardised, C = 1): a scoring function."""
    w, b, mean, std, _ = fit_pair_svm(x, y, quadratic)

    def design(v):
        z = torch.from_numpy((v - mean) / std)
        return quadratic_map(z) if quadratic else z

    return lambda v: (design(v) @ w + b).numpy()


def both_true(st, n: int) -> np.ndarray:
    p = st.pairs[n]
    return (st.matched[n][p[:, 0]] >= 0) & (st.matched[n][p[:, 1]] >= 0) if len(p) else np.zeros(0, bool)


def pair_nms(st, n: int, score: np.ndarray, reach: float = 1.5) -> np.ndarray:
    xy, p, k = st.data.joints[n], st.pairs[n], len(st.data.joints[n])
    radius = reach * match_radius(st.labels[n].width, st.labels[n].height)
    table = np.full((k, k), -np.inf)
    table[p[:, 0], p[:, 1]] = table[p[:, 1], p[:, 0]] = score
    near = (np.linalg.norm(xy[:, None] - xy[None], axis=2) < radius) & ~np.eye(k, dtype=bool)
    out = score.copy()
    for e, (a, b) in enumerate(p):
        rival = max(table[a][near[b]].max(initial=-np.inf), table[b][near[a]].max(initial=-np.inf))
        if rival > score[e]:
            out[e] = score[e] - 1e3
    return out


def scorer(st, variant: str, train: np.ndarray):
    method, _, option = variant.partition("-")
    quadratic = BODY_METHODS[method].quadratic
    floor = {"drop-1": -1.0, "drop0": 0.0}.get(option, -np.inf)
    xs, ys, bs = [], [], []
    for n in train:
        conf, p = st.data.joint_confidence[n], st.pairs[n]
        keep = st.data.scored[n] & (np.minimum(conf[p[:, 0]], conf[p[:, 1]]) >= floor if len(p) else True)
        xs.append(features(st, n, method)[keep]), ys.append(np.where(st.data.is_true[n][keep], 1.0, -1.0))
        bs.append(both_true(st, n)[keep])
    x, y, b = np.concatenate(xs), np.concatenate(ys), np.concatenate(bs)
    if option != "factored":
        svm = fit(x, y, quadratic)
        return lambda n: svm(features(st, n, method))
    cols = CONDITIONAL[method]
    svm = fit(x[b][:, cols], y[b], quadratic)
    pa, pb = fit_logistic(torch.from_numpy(svm(x[b][:, cols]))[:, None].float(), torch.from_numpy(y[b] > 0).float())
    conf = np.concatenate([st.data.joint_confidence[n] for n in train])
    truth = np.concatenate([st.matched[n] for n in train])
    ja, jb = fit_logistic(torch.from_numpy(conf[truth != IGNORED])[:, None].float(),
                          torch.from_numpy(truth[truth != IGNORED] >= 0).float())
    log_sigmoid = torch.nn.functional.logsigmoid

    def score(n):
        p = st.pairs[n]
        connected = log_sigmoid(torch.from_numpy(svm(features(st, n, method)[:, cols])).float() * pa[0] + pb)
        joint = log_sigmoid(torch.from_numpy(st.data.joint_confidence[n]).float() * ja[0] + jb)
        return (connected + joint[p[:, 0]] + joint[p[:, 1]]).numpy()
    return score


def body_ap(st, variant: str, train: np.ndarray, test: np.ndarray) -> float:
    score = scorer(st, variant, train)
    option = variant.partition("-")[2]
    floor = {"drop-1": -1.0, "drop0": 0.0}.get(option, -np.inf)
    confs, tps, num_true = [], [], 0
    for n in test:
        p, conf = st.pairs[n], st.data.joint_confidence[n]
        num_true += len(st.truths[n].linkage.edges)
        if not len(p):
            continue
        s = score(n)
        if option == "pairnms":
            s = pair_nms(st, n, s)
        _, scored = pair_truth(p, st.matched[n], st.truths[n].linkage.edges)  # not on extra points
        keep = scored & (np.minimum(conf[p[:, 0]], conf[p[:, 1]]) >= floor)
        if option == "truejoints":
            keep &= both_true(st, n)
        tp, _ = pair_truth(p[keep], st.matched[n], st.truths[n].linkage.edges, confidence=s[keep])
        confs.append(s[keep]), tps.append(tp)
    return average_precision(np.concatenate(confs), np.concatenate(tps), num_true)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("cache", type=Path, help="file of the out-of-fold detections (made once)")
    p.add_argument("variants", nargs="?", default=",".join(VARIANTS), help="comma-separated")
    args = p.parse_args(argv)
    split, variants = args.split, args.variants.split(",")
    st = load_study(split, args.cache)
    held_out = list(dict.fromkeys(st.subset))
    joint_aps = []
    for held in held_out:
        confs, tps, num_true = [], [], 0
        for n in np.nonzero(st.subset == held)[0]:
            xy, conf = st.detections[n]
            m = match_joints(xy, conf, st.truths[n].linkage.joints, match_radius(st.labels[n].width, st.labels[n].height),
                             st.truths[n].ignore_xy)
            confs.append(np.asarray(conf)[m.scored]), tps.append(m.is_tp[m.scored])
            num_true += m.num_true
        joint_aps.append(average_precision(np.concatenate(confs), np.concatenate(tps), num_true))
    print(f"{split} subsets {held_out}")
    print(f"{split} out-of-fold CSVM+FG joint AP {np.round(joint_aps, 2).tolist()}, mean {np.mean(joint_aps):.3f}")
    for variant in variants:
        aps = [body_ap(st, variant, np.nonzero(st.subset != h)[0], np.nonzero(st.subset == h)[0]) for h in held_out]
        print(f"{split} {variant}: body AP {np.round(aps, 2).tolist()}, mean {np.mean(aps):.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
