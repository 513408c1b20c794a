"""Is a pair's evidence counted twice? The exact search's answers re-ranked by a posterior whose
edges are conditional on their joints, on new images of the TRAINING subsets.

    python bench/study_conditional_evidence.py textbook|sketch [--count 40] [--pool 30]
        [--body-priors 0.5 1.0 1.5 2.0] [--out FILE.jsonl]

The exact search scores a hypothesis by every used candidate's log-odds (joints and edges) and a
prior per body. A pair's calibrated probability is P(true edge | its score), fitted on all the
pairs of out-of-fold detections, false joints included; and the body SVMs read both joints'
confidences. So a weakly detected true joint is paid for twice: by its own log-odds, and again
by every edge it takes, whose probability already holds the chance that the joint is false.
Where the joints of a hypothesis are taken as true, the evidence of a pair is rather
``q = P(true edge | its score, both joints true)``, and a hypothesis that uses both joints of a
pair and leaves the pair out must explain that pair's ink: its score is ``sum over used joints
of their log-odds + sum over the candidate pairs of two used joints of log q (in a body) or
log(1 - q) (not) - prior x bodies``.

Measured without retraining: per image of ``count`` new images (seed 777, the training families
or sketchers, as ``bench/study_exact_priors.py`` draws them), the shipped model's candidates as
``linknet recognize`` makes them (calibrated, with the dashed pairs), the exact search's ``pool``
most probable hypotheses under today's score; ``q`` is a Platt map of g2's confidence fitted on
the candidate pairs of two true detections of the *other* half of the images (two folds); the
top answer under today's score and under the conditional one at each body prior. Printed: top-1
among the solvable images, and how often the truth is in the pool at all (the re-ranking can only
pick among those). Also the conditional ``q`` on the present edges alone (its log-odds, no term
for the pairs left out), and the exact search itself under the conditional score
(:class:`~linknet.structure.exact.ExactSearch`'s ``pair_given_joints``): its top answer and its
five best. The held-out subsets and the real drawings take no part.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from study_drawn_frame import _png  # noqa: E402
from study_exact_priors import selection_set  # noqa: E402

from linknet.calibration import Platt  # noqa: E402
from linknet.evaluation.metrics import match_joints, match_radius, scoring_truth, solution_correct, solvable  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import candidates_from_pairs, drawn_evidence, model_stages, vision_stages  # noqa: E402
from linknet.structure.exact import MAX_NODES, ExactSearch, candidate_log_odds, hypothesis_solution  # noqa: E402
from linknet.structure.optimize import StructureProblem  # noqa: E402
from linknet.vision.geodesic import dash_reader  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402


def pooled(split: str, count: int, pool: int) -> list[dict]:
    """Per image: candidates, the search's ``pool`` best hypotheses, which of them is the truth,
    and per candidate pair whether both joints are true detections and whether it is a true edge."""
    model = load_default_model(split)
    stages, cfg = model_stages(model), model.config.optimizer
    items = []
    for image, label in tqdm(selection_set(split, count), desc="candidates and pools", unit="image"):
        grey = prepare_image("x.png", data=_png(image)).grey
        truth, radius = scoring_truth(label), match_radius(grey.shape[1], grey.shape[0])
        c = stages.calibrate(candidates_from_pairs(*vision_stages(stages, grey)))
        c = drawn_evidence(stages, c, grey, dash_reader(grey))
        search = ExactSearch(c, cfg.body_prior, cfg.frame_prior, cfg.dof, cfg.max_body_joints, cfg.constraints,
                             max_nodes=MAX_NODES)
        hyps = search.solve(pool) if c.num_joints >= 2 and len(c.edges) else []
        problem = StructureProblem(c, cfg.constraints, cfg.min_joint_distance)
        to_true = match_joints(c.joints, c.joint_confidence, truth.linkage.joints, radius, truth.ignore_xy).pred_to_true
        true_edges = set(truth.linkage.edges)
        a, b = (to_true[c.edges[:, 0]], to_true[c.edges[:, 1]]) if len(c.edges) else (np.zeros(0), np.zeros(0))
        both = (a >= 0) & (b >= 0)
        items.append({"candidates": c, "hypotheses": hyps, "body_prior": cfg.body_prior, "config": cfg,
                      "truth": truth, "radius": radius,
                      "correct": [solution_correct(hypothesis_solution(problem, h).linkage, truth, radius) for h in hyps],
                      "solvable": bool(solvable(c, truth, radius)), "both_true": both,
                      "true_edge": both & np.array([(min(i, j), max(i, j)) in true_edges for i, j in zip(a, b)], bool)})
    return items


def scores(item: dict, q: np.ndarray | None, body_prior: float, absent: bool = True) -> np.ndarray:
    """Each pooled hypothesis's log posterior: today's (``q`` None) or the conditional one
    (``absent``: with the pairs of two used joints left out of every body, else only the
    present edges' log-odds of ``q``)."""
    c = item["candidates"]
    joint_odds, edge_odds = candidate_log_odds(c)
    q = None if q is None else np.clip(q, 1e-3, 1 - 1e-3)
    out = []
    for h in item["hypotheses"]:
        used = np.zeros(c.num_joints, bool)
        used[sorted({j for body in h.bodies for j in body})] = True
        s = joint_odds[used].sum() - body_prior * sum(body != h.frame for body in h.bodies)
        if q is None:
            s += edge_odds[h.edge_present].sum()
        else:
            both = used[c.edges[:, 0]] & used[c.edges[:, 1]]
            if absent:
                s += np.log(q[h.edge_present & both]).sum() + np.log1p(-q[~h.edge_present & both]).sum()
            else:
                s += (np.log(q) - np.log1p(-q))[h.edge_present].sum()
        out.append(s)
    return np.asarray(out)


def conditional_map(items: list[dict]) -> Platt:
    """``q``: a Platt map of g2's confidence on the candidate pairs of two true detections."""
    s = np.concatenate([it["candidates"].edge_confidence[it["both_true"]] for it in items])
    y = np.concatenate([it["true_edge"][it["both_true"]] for it in items])
    return Platt.fit(s, y)


def searched(item: dict, q: np.ndarray, body_prior: float, k: int = 5) -> list[bool]:
    """Whether each of the exact search's ``k`` best answers under the conditional score is the truth."""
    c, cfg = item["candidates"], item["config"]
    if c.num_joints < 2 or not len(c.edges):
        return []
    search = ExactSearch(c, body_prior, cfg.frame_prior, cfg.dof, cfg.max_body_joints, cfg.constraints,
                         max_nodes=MAX_NODES, pair_given_joints=q)
    problem = StructureProblem(c, cfg.constraints, cfg.min_joint_distance)
    return [solution_correct(hypothesis_solution(problem, h).linkage, item["truth"], item["radius"])
            for h in search.solve(k)]


def conditional(platt: Platt, c) -> np.ndarray:
    """``q`` of every candidate edge; a pair read dashed that g2 left out (confidence 0, a frame
    link) keeps its probability (:data:`linknet.pipeline.DASHED_EDGE_PROBABILITY`)."""
    q = platt(c.edge_confidence)
    if c.edge_frame is not None:
        q = np.where(c.edge_frame & (c.edge_confidence == 0), c.edge_probability, q)
    return q


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("--count", type=int, default=40)
    p.add_argument("--pool", type=int, default=30, help="hypotheses of the exact search re-ranked per image")
    p.add_argument("--body-priors", type=float, nargs="+", default=[0.5, 1.0, 1.5, 2.0])
    p.add_argument("--out", default=None, help="append the rows to this JSONL file")
    args = p.parse_args(argv)
    items = pooled(args.split, args.count, args.pool)
    fold = np.arange(len(items)) % 2
    solv = [it for it in items if it["solvable"]]
    base = {"split": args.split, "images": len(items), "solvable": len(solv), "pool": args.pool,
            "truth_in_pool": int(sum(any(it["correct"]) for it in solv))}

    def top1(q_of, body_prior, absent: bool = True) -> int:
        right = 0
        for k, it in enumerate(items):
            if it["solvable"] and it["hypotheses"]:
                right += bool(it["correct"][int(np.argmax(scores(it, q_of(k, it), body_prior, absent)))])
        return right

    maps = [conditional_map([it for it, f in zip(items, fold) if f != held]) for held in (0, 1)]
    rows = [dict(base, score="today", body_prior=items[0]["body_prior"] if items else None,
                 top1=top1(lambda k, it: None, items[0]["body_prior"] if items else 1.5))]
    for score, absent in (("conditional", True), ("conditional, present edges only", False)):
        for prior in args.body_priors:
            rows.append(dict(base, score=score, body_prior=prior,
                             top1=top1(lambda k, it: conditional(maps[fold[k]], it["candidates"]), prior, absent)))
    for prior in args.body_priors:  # the exact search itself under the conditional score
        first = top5 = 0
        for k, it in enumerate(items):
            if not it["solvable"]:
                continue
            right = searched(it, conditional(maps[fold[k]], it["candidates"]), prior)
            first += bool(right[:1] and right[0])
            top5 += any(right)
        rows.append(dict(base, score="conditional, searched", body_prior=prior, top1=first, top5=top5))
    for row in rows:
        row["top1_solvable"] = round(row["top1"] / row["solvable"], 3) if row["solvable"] else None
        print(json.dumps(row), flush=True)
    if args.out:
        with open(args.out, "a") as f:
            for row in rows:
                f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
