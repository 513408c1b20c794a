"""Study: weigh the parts of the exact search's score anew, fitted on new images of the training
subsets, and judged on others.

    python bench/study_ranker.py collect DATA [DATA ...] --style S --out FILE.pkl [--k 30]
        [--tracer-prior NATS|none] [--checkpoint MODEL.pt] [--set optimizer.KEY=VALUE]
        [--workers 2]
    python bench/study_ranker.py fit FIT.pkl [FIT.pkl ...] --judge SEL.pkl [SEL.pkl ...]
        [--features joints edges ...] [--l2 5.0]
    python bench/study_ranker.py cross SET.pkl [SET.pkl ...] [--features ...] [--l2 5.0]
    python bench/study_ranker.py search IN.pkl OUT.pkl --checkpoint MODEL.pt [--budget NODES]
        [--strongest 6,8] [--k 30]

``collect`` runs the model's vision stages and the exact search (its ``k`` best answers) on every
image of the labelled folders ``DATA`` (new images of the training subsets: ``linknet generate
--seed N`` with the held-out subsets' images removed) and keeps, per image, the answers, each
with its score's parts (:meth:`linknet.structure.exact.ExactSearch.terms`), the truth and the
match radius.

``fit`` finds the weights of the parts that make the true answer most probable among each
image's answers (a conditional logit over the answers of every image whose answers hold the
truth, an L2 pull towards the score's own weights), then re-orders the answers of the ``--judge``
sets by it and prints solvable, first and top 5 (of the solvable) and the user effort ratio, the
score as it is beside the fitted one. ``cross`` judges each set by weights fitted on the others
and sums solvable, first and top 5 by split (the file name's ``tb`` or ``sk``: figures or
sketches). Besides the score's parts (:data:`~linknet.structure.exact.TERMS`), ``--features``
may name parts read from the candidates alone (:data:`EXTRA`).

``search`` runs the exact search again on a ``collect`` file's candidates, with a node budget
(``exact.MAX_NODES``) and fallback sizes (``exact.STRONGEST``) of its own, and writes the
answers as ``collect`` does (the model's search settings, its re-ranking set aside), with each
image's search seconds: what a search that finds more would change, without the vision stages.
The held-out subsets and the real drawings take no part.
"""
from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.data.datasets import split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct  # noqa: E402
from linknet.evaluation.protocol import optimization_record  # noqa: E402
from linknet.interface.cli import optimizer_settings  # noqa: E402
from linknet.interface.recognize import load_default_model, with_optimizer  # noqa: E402
from linknet.pipeline import candidates, candidates_to_input, load_model  # noqa: E402
from linknet.structure import exact  # noqa: E402
from linknet.structure.optimize import optimize  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402

_MODEL = {}


def _setup(style: str, checkpoint: str | None, k: int, tracer_prior: str | None, settings: dict):
    model = with_optimizer(load_model(checkpoint) if checkpoint else load_default_model(style), settings)
    config = replace(model.config.optimizer, engine="exact", k_best=k, rerank={})  # the score's own order
    if tracer_prior is not None:
        config = replace(config, tracer_prior=None if tracer_prior == "none" else float(tracer_prior))
    _MODEL["model"], _MODEL["config"] = model, config


def _one(job):
    path, label = job
    prep = prepare_image(path)
    cands = candidates_to_input(candidates(_MODEL["model"], prep.grey), prep)
    truth = scoring_truth(label)
    radius = match_radius(label.width, label.height)
    result = optimize(cands, _MODEL["config"])
    correct = [bool(solution_correct(s.linkage, truth, radius)) for s in result.solutions]
    c = _MODEL["config"]
    return {"cands": cands, "result": result, "truth": truth, "radius": radius, "correct": correct,
            "weights0": exact.score_weights(c.body_prior, c.frame_prior, c.tracer_prior)}


def collect(args) -> int:
    jobs = []
    for data in args.data:
        style_split = "sketch" if args.style == "sketch" else "textbook"
        held_out = split_subsets(style_split)[1]
        jobs += [(s.image_path, s.label) for s in load_dataset(data) if s.label.subset not in held_out]
    with ProcessPoolExecutor(args.workers, initializer=_setup,
                             initargs=(args.style, args.checkpoint, args.k, args.tracer_prior,
                                       optimizer_settings(args.set))) as pool:
        rows = list(tqdm(pool.map(_one, jobs, chunksize=2), total=len(jobs), desc="images", unit="image"))
    Path(args.out).write_bytes(pickle.dumps(rows))
    print(f"wrote {args.out}: {len(rows)} images, truth among the answers in {sum(any(r['correct']) for r in rows)}")
    return 0


def _log_odds(p) -> np.ndarray:
    p = np.clip(np.asarray(p, np.float64), 1e-4, 1 - 1e-4)
    return np.log(p) - np.log1p(-p)


def extra_parts(row, solution) -> dict[str, float]:
    """Parts of an answer read from the candidates alone, beside the score's (:data:`EXTRA`):
    its joints and edges counted, its edges' negative log-odds, its weakest edge and joint, and
    the confident joints (probability above 0.9) it leaves out."""
    cands = row["cands"]
    joints, edges = _log_odds(cands.joint_probability), _log_odds(cands.edge_probability)
    index = {tuple(map(int, e)): k for k, e in enumerate(cands.edges)}
    used = [int(v) for v in solution.candidate_joints]
    taken = [index[e] for e in (tuple(sorted((used[i], used[j]))) for i, j in solution.linkage.edges) if e in index]
    return {"n_joints": float(len(used)), "n_edges": float(len(taken)),
            "weak_edges": float(np.minimum(0.0, edges[taken]).sum()),
            "edge_min": float(edges[taken].min()) if taken else 0.0,
            "joint_min": float(joints[used].min()) if used else 0.0,
            "strong_unused": float(np.sum(joints > np.log(9.0)) - np.sum(joints[used] > np.log(9.0)))}


EXTRA = ("n_joints", "n_edges", "weak_edges", "edge_min", "joint_min", "strong_unused")


def features(row, names) -> np.ndarray:
    terms = row["result"].extra.get("terms") or []
    if any(n in EXTRA for n in names):
        terms = [{**t, **extra_parts(row, s)} for t, s in zip(terms, row["result"].solutions)]
    return np.array([[t[n] for n in names] for t in terms], np.float64).reshape(-1, len(names))


def fit(rows, names, w0, l2: float) -> np.ndarray:
    data = [(features(r, names), np.asarray(r["correct"], bool)) for r in rows]
    data = [(X, y) for X, y in data if len(X) >= 2 and y.any() and not y.all()]

    def loss(w):
        total, grad = l2 * float((w - w0) @ (w - w0)), 2 * l2 * (w - w0)
        for X, y in data:
            s = X @ w
            m = s.max()
            p = np.exp(s - m)
            z = p.sum()
            p /= z
            pc = p[y].sum()
            total -= np.log(pc)
            grad -= (p[y] @ X[y]) / pc - p @ X
        return total, grad

    res = minimize(loss, w0, jac=True, method="L-BFGS-B")
    return res.x


def reorder(row, names, w) -> tuple[list[int], list[float]]:
    """``row``'s answers ordered by the weights ``w`` of the parts ``names`` (the score's and
    :data:`EXTRA`; ties keep the score's order), as ``optimizer.rerank`` orders them: the order
    and each one's sum, in that order."""
    sums = features(row, names) @ np.asarray(w, np.float64)
    order = sorted(range(len(sums)), key=lambda i: -sums[i])
    return order, [float(sums[i]) for i in order]


def judge(rows, names, w) -> dict:
    recs = []
    for r in rows:
        result = r["result"]
        terms = result.extra.get("terms") or []
        if len(terms) == len(result.solutions) and terms:  # as the engine re-ranks (optimizer.rerank)
            order, sums = reorder(r, names, w)
            result = replace(result, solutions=tuple(result.solutions[i] for i in order[:5]),
                             extra={**result.extra, "log_posterior": sums[:5]})
        else:
            result = replace(result, solutions=result.solutions[:5])
        recs.append(optimization_record(r["cands"], result, r["truth"], r["radius"]))
    solvable = [x for x in recs if x["solvable"]]
    return {"images": len(recs), "solvable": len(solvable),
            "first": sum(x["merged_rank"] == 1 for x in solvable),
            "top5": sum(x["merged_rank"] is not None and x["merged_rank"] <= 5 for x in solvable),
            "user_effort_ratio": round(float(np.mean([x["user_effort_ratio"] for x in recs])), 4)}


def fit_main(args) -> int:
    fit_rows = [r for f in args.fit for r in pickle.loads(Path(f).read_bytes())]
    judged = {f: pickle.loads(Path(f).read_bytes()) for f in args.judge}
    names = list(args.features)
    w0 = initial_weights(fit_rows[0], names)
    w = fit(fit_rows, names, w0, args.l2)
    print(json.dumps({"weights": dict(zip(names, np.round(w, 3).tolist()))}))
    print("optimizer:\n  rerank: {" + ", ".join(f"{n}: {v:.3f}" for n, v in zip(names, w)) + "}")
    for f, rows in {"fit": fit_rows, **judged}.items():
        print(json.dumps({"set": f, "score": "as it is", **judge(rows, names, w0)}))
        print(json.dumps({"set": f, "score": "fitted", **judge(rows, names, w)}))
    return 0


def initial_weights(row, names) -> np.ndarray:
    """The score's own weight of each part (0 for the parts it does not weigh)."""
    return np.array([row["weights0"].get(n, 0.0) for n in names])


def cross_main(args) -> int:
    sets = {f: pickle.loads(Path(f).read_bytes()) for f in args.sets}
    names = list(args.features)
    w0 = initial_weights(next(iter(sets.values()))[0], names)
    totals: dict = {}
    for f, rows in sets.items():
        w = fit([r for g, other in sets.items() if g != f for r in other], names, w0, args.l2)
        judged = judge(rows, names, w)
        split = "sketches" if "sk" in Path(f).stem else "figures"
        t = totals.setdefault(split, {"solvable": 0, "first": 0, "top5": 0})
        for key in t:
            t[key] += judged[key]
        print(json.dumps({"set": f, **judged}))
    print(json.dumps({"cross-fitted": totals, "features": names}))
    return 0


_SEARCH = {}


def _search_setup(checkpoint: str, k: int, budget: int, strongest: tuple[int, ...]):
    exact.MAX_NODES, exact.STRONGEST = budget, strongest
    config = load_model(checkpoint).config.optimizer
    _SEARCH["config"] = replace(config, engine="exact", k_best=k, rerank={})


def _search_one(row):
    t0 = time.perf_counter()
    result = optimize(row["cands"], _SEARCH["config"])
    seconds = time.perf_counter() - t0
    correct = [bool(solution_correct(s.linkage, row["truth"], row["radius"])) for s in result.solutions]
    return {**row, "result": result, "correct": correct, "seconds": seconds}


def search_main(args) -> int:
    rows = pickle.loads(Path(args.input).read_bytes())
    strongest = tuple(int(v) for v in args.strongest.split(",") if v)
    with ProcessPoolExecutor(args.workers, initializer=_search_setup,
                             initargs=(args.checkpoint, args.k, args.budget, strongest)) as pool:
        out = list(tqdm(pool.map(_search_one, rows, chunksize=2), total=len(rows), desc="images", unit="image"))
    Path(args.out).write_bytes(pickle.dumps(out))
    seconds = [r["seconds"] for r in out]
    print(json.dumps({"out": args.out, "images": len(out), "truth among the answers": sum(any(r["correct"]) for r in out),
                      "exhausted": sum(bool(r["result"].extra.get("exhausted")) for r in out),
                      "mean_s": round(float(np.mean(seconds)), 3), "max_s": round(float(np.max(seconds)), 2)}))
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect")
    c.add_argument("data", nargs="+")
    c.add_argument("--style", choices=["textbook", "sketch"], required=True)
    c.add_argument("--out", required=True)
    c.add_argument("--k", type=int, default=30)
    c.add_argument("--tracer-prior", default=None)
    c.add_argument("--checkpoint", default=None)
    c.add_argument("--workers", type=int, default=2)
    c.add_argument("--set", action="append", default=[], metavar="optimizer.KEY=VALUE",
                   help="change a search setting of the model, as evaluate.py --set does")
    f = sub.add_parser("fit")
    f.add_argument("fit", nargs="+")
    f.add_argument("--judge", nargs="+", default=[])
    f.add_argument("--features", nargs="+", default=list(exact.TERMS))
    f.add_argument("--l2", type=float, default=5.0)
    x = sub.add_parser("cross")
    x.add_argument("sets", nargs="+")
    x.add_argument("--features", nargs="+", default=list(exact.TERMS))
    x.add_argument("--l2", type=float, default=5.0)
    s = sub.add_parser("search")
    s.add_argument("input")
    s.add_argument("out")
    s.add_argument("--checkpoint", required=True)
    s.add_argument("--budget", type=int, default=exact.MAX_NODES)
    s.add_argument("--strongest", default=",".join(map(str, exact.STRONGEST)))
    s.add_argument("--k", type=int, default=30)
    s.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    return {"collect": collect, "fit": fit_main, "cross": cross_main, "search": search_main}[args.cmd](args)


if __name__ == "__main__":
    raise SystemExit(main())
