"""Study: weigh the parts of the exact search's score anew, fitted on new images of the training
subsets, and judged on others.

    python bench/study_ranker.py collect DATA [DATA ...] --style S --out FILE.pkl [--k 30]
        [--tracer-prior NATS|none] [--checkpoint MODEL.pt] [--set optimizer.KEY=VALUE]
        [--workers 2]
    python bench/study_ranker.py fit FIT.pkl [FIT.pkl ...] --judge SEL.pkl [SEL.pkl ...]
        [--features joints edges ...] [--l2 5.0]

``collect`` runs the model's vision stages and the exact search (its ``k`` best answers) on every
image of the labelled folders ``DATA`` (new images of the training subsets: ``linknet generate
--seed N`` with the held-out subsets' images removed) and keeps, per image, the answers, each
with its score's parts (:meth:`linknet.structure.exact.ExactSearch.terms`), the truth and the
match radius.

``fit`` finds the weights of the parts that make the true answer most probable among each
image's answers (a conditional logit over the answers of every image whose answers hold the
truth, an L2 pull towards the score's own weights), then re-orders the answers of the ``--judge``
sets by it and prints solvable, first and top 5 (of the solvable) and the user effort ratio, the
score as it is beside the fitted one. The held-out subsets and the real drawings take no part.
"""
from __future__ import annotations

import argparse
import json
import pickle
import sys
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


def features(row, names) -> np.ndarray:
    terms = row["result"].extra.get("terms") or []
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


def judge(rows, names, w) -> dict:
    recs = []
    for r in rows:
        result = r["result"]
        terms = result.extra.get("terms") or []
        if len(terms) == len(result.solutions) and terms:  # as the engine re-ranks (optimizer.rerank)
            order, sums = exact.rerank_order(terms, dict(zip(names, w)))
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
    w0 = np.array([fit_rows[0]["weights0"][n] for n in names])
    w = fit(fit_rows, names, w0, args.l2)
    print(json.dumps({"weights": dict(zip(names, np.round(w, 3).tolist()))}))
    print("optimizer:\n  rerank: {" + ", ".join(f"{n}: {v:.3f}" for n, v in zip(names, w)) + "}")
    for f, rows in {"fit": fit_rows, **judged}.items():
        print(json.dumps({"set": f, "score": "as it is", **judge(rows, names, w0)}))
        print(json.dumps({"set": f, "score": "fitted", **judge(rows, names, w)}))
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
    args = p.parse_args(argv)
    return collect(args) if args.cmd == "collect" else fit_main(args)


if __name__ == "__main__":
    raise SystemExit(main())
