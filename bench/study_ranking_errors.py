"""Study: where the true mechanism loses the exact search's ranking, on solvable images.

    python bench/study_ranking_errors.py DATA --style textbook|sketch [--checkpoint MODEL.pt]
        [--json OUT.jsonl]

For every solvable image of the labelled folder ``DATA`` (new images of the training subsets:
``linknet generate --seed 777``; the held-out subsets' images are left out) whose top answer is
wrong, the truth's own log posterior is found by the same search held to the truth (the
candidates restricted to the true joints' matches, every true edge held present and the true
pivots held ground; the best correct answer of its 20) and set beside the top answer's: where
the truth scores higher the search missed it ("search"), else the score prefers the wrong answer
("score"). Each wrong top answer is told apart from the truth by what it adds or leaves out:
false joints used, true joints left out, false edges taken, true edges left out, each with its
calibrated probability, and the two answers' terms in nats. The held-out subsets and the real
drawings take no part. A model's re-ranking (``optimizer.rerank``) is set aside: the answers are
in the score's own order.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.data.datasets import split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct, solvable  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import candidates, candidates_to_input, load_model  # noqa: E402
from linknet.structure import exact  # noqa: E402
from linknet.structure.optimize import optimize  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402


def truth_matches(cands, truth, radius: float) -> list[int] | None:
    """The candidate matching each true joint (nearest within ``radius``, one each), or None."""
    out = []
    for xy in truth.linkage.joints:
        d = np.hypot(*(cands.joints - xy).T)
        order = [int(k) for k in np.argsort(d) if d[k] <= radius and int(k) not in out]
        if not order:
            return None
        out.append(order[0])
    return out


def held_truth(cands, truth, match, config, radius: float):
    """``(log posterior, solution)`` of the truth in the search held to it, or None."""
    held = exact.Held(joints=frozenset(match),
                      edges=frozenset(tuple(sorted((match[i], match[j]))) for i, j in truth.linkage.edges),
                      ground=frozenset(match[g] for g in truth.linkage.ground))
    result = exact.exact_optimize(cands, replace(config, k_best=20), held=held, near=match)
    for lp, sol in zip(result.extra["log_posterior"], result.solutions):
        if solution_correct(sol.linkage, truth, radius):
            return lp, sol
    return None


def used_sets(sol):
    joints = set(int(c) for c in sol.candidate_joints)
    edges = {tuple(sorted((sol.candidate_joints[i], sol.candidate_joints[j]))) for i, j in sol.linkage.edges}
    return joints, edges


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("data")
    p.add_argument("--style", choices=["textbook", "sketch"], required=True)
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--json", default=None, help="one JSON line per wrong top answer")
    args = p.parse_args(argv)
    model = load_model(args.checkpoint) if args.checkpoint else load_default_model(args.style)
    # the score's own order: where the score loses (a model's optimizer.rerank set aside)
    config = replace(model.config.optimizer, engine="exact", rerank={})
    rows, kinds = [], Counter()
    counts = Counter()
    _, held_out = split_subsets(args.style)  # never the held-out subsets' images
    samples = [s for s in load_dataset(args.data) if s.label.subset not in held_out]
    for sample in tqdm(samples, desc="images", unit="image"):
        label = sample.label
        prep = prepare_image(sample.image_path)
        cands = candidates_to_input(candidates(model, prep.grey), prep)
        truth = scoring_truth(label)
        radius = match_radius(label.width, label.height)
        if not solvable(cands, truth, radius):
            continue
        counts["solvable"] += 1
        result = optimize(cands, config)
        top = result.solutions[0]
        if solution_correct(top.linkage, truth, radius):
            counts["first"] += 1
            continue
        match = truth_matches(cands, truth, radius)
        found = held_truth(cands, truth, match, config, radius) if match else None
        top_lp = result.extra["log_posterior"][0] if result.extra.get("log_posterior") else None
        jp = cands.joint_probability
        eidx = {tuple(map(int, e)): k for k, e in enumerate(cands.edges)}
        ep = cands.edge_probability
        tj, te = used_sets(top)
        true_j = set(match or [])
        true_e = {tuple(sorted((match[i], match[j]))) for i, j in truth.linkage.edges} if match else set()
        row = {"name": sample.name, "top_log_posterior": top_lp,
               "truth_log_posterior": None if found is None else round(found[0], 3),
               "false_joints": sorted(round(float(jp[j]), 3) for j in tj - true_j),
               "missed_joints": sorted(round(float(jp[j]), 3) for j in true_j - tj),
               "false_edges": sorted(round(float(ep[eidx[e]]), 3) for e in te - true_e if e in eidx),
               "missed_edges": sorted(round(float(ep[eidx[e]]), 3) for e in true_e - te if e in eidx),
               "ground_differs": sorted(top.linkage.ground) != sorted(
                   top.candidate_joints.index(match[g]) if match[g] in top.candidate_joints else -1
                   for g in truth.linkage.ground) if match else None,
               "joints": int(truth.linkage.num_joints)}
        if found is None:
            row["cause"] = "unreachable"
        else:
            row["cause"] = "search" if found[0] > top_lp + 1e-6 else "score"
            row["gap"] = round(top_lp - found[0], 3)
        kind = ("+joints " if row["false_joints"] else "") + ("-joints " if row["missed_joints"] else "") + \
               ("+edges " if row["false_edges"] else "") + ("-edges " if row["missed_edges"] else "")
        row["kind"] = kind.strip() or "ground only"
        kinds[(row["cause"], row["kind"])] += 1
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(f"solvable {counts['solvable']}, first {counts['first']}, wrong {len(rows)}")
    for (cause, kind), n in kinds.most_common():
        print(f"  {n:3d}  {cause:12s} {kind}")
    if args.json:
        Path(args.json).write_text("".join(json.dumps(r) + "\n" for r in rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
