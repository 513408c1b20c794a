"""The learned pair verifier (linknet.vision.pairnet) beside SVM7 on the shipped model's detections.

The verifier learns from the pairs of the shipped model's joint detections on the split's
training images; the pairs of a fifth of those images (never learned from) fit the logistic that
joins its logit to SVM7's confidence. Body AP (every required true edge in the denominator, as
evaluate.py counts it) on the held-out subsets, the judges.

    python bench/study_pair_verifier.py --split textbook --out docs/results/pairnet
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.data.datasets import cached_split, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import (average_precision, match_joints, match_radius, pair_truth,  # noqa: E402
                                        scoring_truth)
from linknet.interface.recognize import shipped_checkpoint  # noqa: E402
from linknet.pipeline import at_working_scale, load_model, model_stages  # noqa: E402
from linknet.vision.bodies import all_pairs, pair_strip_samples, sampled_pairs  # noqa: E402
from linknet.vision.joints import fit_logistic  # noqa: E402
from linknet.vision.pairnet import training_pairs, train_pair_verifier  # noqa: E402


def detections(model, images, labels, radius_fraction):
    stages = model_stages(model)
    out = []
    for grey, lab in zip(images, labels):
        xy, conf = stages.detect(grey)
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        pairs, svm = stages.score_pairs(grey, xy, np.asarray(conf))
        truth = scoring_truth(lab)
        m = match_joints(xy, conf, truth.linkage.joints, match_radius(lab.width, lab.height, radius_fraction),
                         truth.ignore_xy)
        pairs = np.asarray(pairs, np.int64).reshape(-1, 2) if len(xy) > 1 else all_pairs(len(xy))
        svm = np.asarray(svm, np.float64).reshape(-1) if len(xy) > 1 else np.zeros(0)
        tp, scored = pair_truth(pairs, m.pred_to_true, truth.required_edges, truth.optional_edges, svm)
        out.append({"xy": xy, "svm": svm, "tp": np.asarray(tp, bool), "scored": np.asarray(scored, bool),
                    "num_true": len(truth.required_edges)})
    return out


def pooled_ap(dets, scores):
    conf = np.concatenate([s[d["scored"]] for d, s in zip(dets, scores)])
    tp = np.concatenate([d["tp"][d["scored"]] for d in dets])
    return average_precision(conf, tp, sum(d["num_true"] for d in dets))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--split", default="textbook")
    p.add_argument("--out", default="docs/results/pairnet")
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--width", type=int, default=16)
    p.add_argument("--max-train", type=int, default=0)
    p.add_argument("--randomized", type=int, default=0,
                   help="also learn from the pairs of the model's detections on this many randomized images")
    p.add_argument("--negatives", type=float, default=1.0, help="of the randomized images' false pairs")
    p.add_argument("--train-negatives", type=float, default=1.0,
                   help="of the training images' false pairs (bodies.verifier_train_negatives)")
    args = p.parse_args(argv)
    model = load_model(shipped_checkpoint(args.split))
    samples = load_dataset(cached_split(args.split, model.config))
    held = split_subsets(args.split)[1]
    train = [s for s in samples if s.label.subset not in held]
    test = [s for s in samples if s.label.subset in held]
    if args.max_train:
        train = train[: args.max_train]
    frac = model.config.evaluate.match_radius
    t0 = time.perf_counter()
    tr_img, tr_lab = at_working_scale(train)
    te_img, te_lab = at_working_scale(test)
    tr = detections(model, tr_img, tr_lab, frac)
    te = detections(model, te_img, te_lab, frac)
    print(f"detections: {time.perf_counter() - t0:.0f} s, {len(tr)} training, {len(te)} held-out images", flush=True)
    rng = np.random.default_rng(0)
    fit_part = rng.random(len(tr)) < 0.8
    learn = [i for i in range(len(tr)) if fit_part[i]]
    keep = sampled_pairs([(tr[i]["tp"], tr[i]["scored"]) for i in learn], args.train_negatives, seed=0)
    strips, lengths, truth = training_pairs([tr_img[i] for i in learn], [tr[i]["xy"] for i in learn],
                                            [tr[i]["tp"] for i in learn], keep)
    if args.randomized:
        from linknet.pipeline import randomized_training_set
        r_img, r_lab = randomized_training_set(model.config)
        r_img, r_lab = r_img[: args.randomized], r_lab[: args.randomized]
        stages = model_stages(model)
        found = [stages.detect(g) for g in r_img]
        more = pair_strip_samples(r_img, r_lab, found, args.negatives, match_fraction=frac)
        strips, lengths, truth = (torch.cat([a, b]) for a, b in zip((strips, lengths, truth), more))
        del r_img
    print(f"pairs: {len(truth)} ({int(truth.sum())} true)", flush=True)
    t0 = time.perf_counter()
    verifier = train_pair_verifier(strips, lengths, truth, epochs=args.epochs, width=args.width, progress=True)
    train_s = time.perf_counter() - t0
    del strips

    def net_scores(images, dets):
        return [verifier.logits(g, d["xy"], all_pairs(len(d["xy"]))) for g, d in zip(images, dets)]

    t0 = time.perf_counter()
    te_net = net_scores(te_img, te)
    infer_s = (time.perf_counter() - t0) / len(te)
    tr_net = net_scores(tr_img, tr)
    hold = [i for i in range(len(tr)) if not fit_part[i]]
    x = torch.as_tensor(np.concatenate([np.column_stack([tr[i]["svm"], tr_net[i]])[tr[i]["scored"]] for i in hold]))
    y = torch.as_tensor(np.concatenate([tr[i]["tp"][tr[i]["scored"]] for i in hold]), dtype=x.dtype)
    w, b = fit_logistic(x, y, l2=1e-3)
    fused = [w[0].item() * d["svm"] + w[1].item() * n + b.item() for d, n in zip(te, te_net)]
    row = {"split": args.split, "held_out_images": len(te), "training_pairs": int(len(truth)),
           "epochs": args.epochs, "randomized": args.randomized, "negatives": args.negatives,
           "train_negatives": args.train_negatives, "width": args.width, "train_seconds": round(train_s, 1),
           "net_seconds_per_image": round(infer_s, 3),
           "svm7_ap": round(pooled_ap(te, [d["svm"] for d in te]), 4),
           "net_ap": round(pooled_ap(te, te_net), 4),
           "fused_ap": round(pooled_ap(te, fused), 4),
           "fusion_weights": [round(float(w[0]), 4), round(float(w[1]), 4), round(float(b), 4)],
           "held_in_svm7_ap": round(pooled_ap([tr[i] for i in hold], [tr[i]["svm"] for i in hold]), 4),
           "held_in_net_ap": round(pooled_ap([tr[i] for i in hold], [tr_net[i] for i in hold]), 4)}
    print(json.dumps(row), flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "pairs.jsonl", "a") as f:
        f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
