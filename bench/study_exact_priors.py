"""Choose the exact search's priors on new images of the training subsets only.

    python bench/study_exact_priors.py textbook|sketch [--count 40] [--checkpoint MODEL.pt]
        [--body-priors ...] [--frame-priors ...] [--no-reference] [--max-nodes N] [--strongest K ...]
        [--evidence marginal|conditional] [--ground on|off] [--tracer-priors none 1.0 ...]
        [--joint-weights 1 0.5 ...] [--edge-weights 1 0.5 ...] [--ground-weights 1 ...]
        [--pair-threshold T]

Draws ``count`` new images of the split's *training* families (or sketchers) with a seed no
training run uses, recognizes them with the shipped model of the split (its vision stages once
per image, with its calibration), and runs the exact search under every pair of body prior and
frame prior of the grid, and NSGA-II (the paper's search, five runs) for reference. Prints, per
setting, top-1 and top-5 (of the answers written, best first) among the solvable images and the
user effort ratio over all of them, and the search's mean and longest seconds an image, how
often its node budget ran out and how often a fallback answered. ``--max-nodes`` and
``--strongest`` change the exact search's budget and its fallback searches on the most probable
joints (:data:`linknet.structure.exact.MAX_NODES`, :data:`~linknet.structure.exact.STRONGEST`;
``--strongest 0``: none, NSGA-II answers where the budget runs out). ``--ground off`` leaves the
ground detector's evidence out (``optimizer.ground_evidence``); ``--tracer-priors`` adds a grid of
``optimizer.tracer_prior`` (``none``: no tracers). ``--joint-weights``, ``--edge-weights`` and
``--ground-weights`` add a grid of weights of each kind of evidence (every calibrated probability
of the kind tempered, ``sigmoid(w * logit(p))``: the kind's log-odds scaled by ``w``; 1: as
calibrated; the evidence is not independent, so a kind may count for less). ``--pair-threshold``:
g2 keeps the pairs scored above this instead of above 0 (section 5.2.2's decision; more pairs
reach the search, each at its calibrated probability). The held-out subsets and the real
drawings take no part.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.config import Config  # noqa: E402
from linknet.data.datasets import make_sample, split_subsets  # noqa: E402
from linknet.data.labels import Label  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth  # noqa: E402
from linknet.evaluation.protocol import optimization_record  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.fileio import save_image  # noqa: E402
from linknet.pipeline import candidates, candidates_to_input, load_model  # noqa: E402
from linknet.structure import exact  # noqa: E402
from linknet.structure.optimize import optimize  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402

SELECTION_SEED = 777  # no training run or evaluation draws from it
BODY_PRIORS = (0.5, 1.0, 1.5, 2.0)
FRAME_PRIORS = (-3.0, -1.5, 0.0)


def selection_set(split: str, count: int):
    """``count`` new ``(grey, label)`` images of the split's training subsets, in turn."""
    config = Config()
    train, _ = split_subsets(split)
    out = []
    for k in range(count):
        rendering, mech = make_sample(split, k, train[k % len(train)], config, SELECTION_SEED)
        label = Label(image="", width=config.generator.width, height=config.generator.height,
                      linkage=rendering.linkage, extra_points=rendering.extra_points,
                      extra={"ground_ground_edges": [list(e) for e in rendering.ground_ground_edges]})
        out.append((rendering.image, label))
    return out


def tempered(cands, joint: float, edge: float, ground: float):
    """The candidates with each kind's calibrated probabilities tempered: log-odds times the weight."""
    def temper(p, w):
        if p is None or w == 1.0:
            return p
        p = np.asarray(p, np.float64)
        return np.clip(1.0 / (1.0 + np.exp(-w * (np.log(p) - np.log1p(-p)))), 1e-9, 1 - 1e-9)

    return replace(cands, joint_probability=temper(cands.joint_probability, joint),
                   edge_probability=temper(cands.edge_probability, edge),
                   edge_given_joints=temper(cands.edge_given_joints, edge),
                   ground_probability=temper(cands.ground_probability, ground))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("--count", type=int, default=40)
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--body-priors", type=float, nargs="+", default=BODY_PRIORS, help="the grid's body priors")
    p.add_argument("--frame-priors", type=float, nargs="+", default=FRAME_PRIORS, help="the grid's frame priors")
    p.add_argument("--no-reference", action="store_true", help="leave NSGA-II's reference row out")
    p.add_argument("--evidence", choices=["marginal", "conditional"], default=None,
                   help="the exact search's edge evidence (optimizer.edge_evidence; default: the model's)")
    p.add_argument("--ground", choices=["on", "off"], default=None,
                   help="the ground symbols' evidence (optimizer.ground_evidence; default: the model's)")
    p.add_argument("--tracer-priors", nargs="+", default=None,
                   help="the grid's tracer priors in nats ('none': no tracers; default: the model's)")
    for kind in ("joint", "edge", "ground"):
        p.add_argument(f"--{kind}-weights", type=float, nargs="+", default=[1.0],
                       help=f"the grid's weights of the {kind}s' evidence")
    p.add_argument("--pair-threshold", type=float, default=0.0, help="g2 keeps the pairs scored above this")
    p.add_argument("--max-nodes", type=int, default=exact.MAX_NODES, help="the exact search's node budget")
    p.add_argument("--strongest", type=int, nargs="+", default=list(exact.STRONGEST),
                   help="joint counts of the fallback searches (0: none)")
    args = p.parse_args(argv)
    exact.MAX_NODES = args.max_nodes
    if args.pair_threshold != 0.0:  # every image's candidates, as the pipeline makes them, with more pairs
        from linknet import pipeline
        from linknet.vision.bodies import positive_connections

        def kept(xy, conf, pairs, pair_conf, t=args.pair_threshold):
            c = positive_connections(xy, conf, pairs, np.asarray(pair_conf, np.float64).reshape(-1) - t)
            return replace(c, edge_confidence=c.edge_confidence + t)

        pipeline.positive_connections = kept
    exact.STRONGEST = tuple(k for k in args.strongest if k > 0)
    model = load_model(args.checkpoint) if args.checkpoint else load_default_model(args.split)
    if args.evidence:
        model = replace(model, config=replace(model.config, optimizer=replace(model.config.optimizer,
                                                                            edge_evidence=args.evidence)))
    if args.ground:
        model = replace(model, config=replace(model.config, optimizer=replace(model.config.optimizer,
                                                                            ground_evidence=args.ground == "on")))
    items = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (image, label) in enumerate(tqdm(selection_set(args.split, args.count), desc="vision stages",
                                                unit="image")):
            path = Path(tmp) / f"{k:03d}.png"
            save_image(path, image)
            prep = prepare_image(path)  # as `linknet recognize` reads a file
            cands = candidates_to_input(candidates(model, prep.grey), prep)
            items.append((cands, scoring_truth(label), match_radius(label.width, label.height)))
    rows = []
    tracers = ([None if t == "none" else float(t) for t in args.tracer_priors] if args.tracer_priors
               else [model.config.optimizer.tracer_prior])
    settings = [(None, None, None, (1.0, 1.0, 1.0))] if not args.no_reference else []
    settings += [(b, f, t, (wj, we, wg)) for t in tracers for f in args.frame_priors for b in args.body_priors
                 for wj in args.joint_weights for we in args.edge_weights for wg in args.ground_weights]
    for body_prior, frame_prior, tracer_prior, weights in settings:
        if body_prior is None:  # the reference: NSGA-II (fast, five runs) and its default ordering
            config = replace(model.config.optimizer, engine="fast")
        else:
            config = replace(model.config.optimizer, engine="exact", body_prior=body_prior, frame_prior=frame_prior,
                             tracer_prior=tracer_prior)
        recs, seconds, spent, fallbacks = [], [], 0, 0
        for c, truth, radius in items:
            c = tempered(c, *weights)
            t0 = time.perf_counter()
            result = optimize(c, config)
            seconds.append(time.perf_counter() - t0)
            spent += bool(result.extra.get("exhausted"))
            fallbacks += "fallback" in result.extra
            recs.append(optimization_record(c, result, truth, radius))
        solvable = [r for r in recs if r["solvable"]]
        row = {"engine": config.engine, "body_prior": body_prior, "frame_prior": frame_prior, "images": len(recs),
               "solvable": len(solvable),
               "top1_solvable": float(np.mean([r["merged_rank"] == 1 for r in solvable])) if solvable else None,
               "top5_solvable": float(np.mean([r["merged_rank"] is not None and r["merged_rank"] <= 5
                                               for r in solvable])) if solvable else None,
               "user_effort_ratio": float(np.mean([r["user_effort_ratio"] for r in recs])),
               "mean_seconds": float(np.mean(seconds)), "max_seconds": float(np.max(seconds)),
               "budget_spent": spent, "fallbacks": fallbacks}
        if body_prior is not None:
            row.update(joint_weight=weights[0], edge_weight=weights[1], ground_weight=weights[2],
                       tracer_prior=tracer_prior, max_nodes=exact.MAX_NODES, strongest=list(exact.STRONGEST), evidence=config.edge_evidence,
                       ground=config.ground_evidence and model.ground is not None)
        rows.append(row)
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
