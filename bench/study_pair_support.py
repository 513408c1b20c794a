"""Choose the weight of each pair's evidence about its joints (``optimizer.pair_support``) on new
images of the training subsets only.

    python bench/study_pair_support.py sketch [--checkpoint MODEL.pt] [--seeds 777 779]
        [--count 75] [--weights 0 1 2 3] [--fit-seed 888] [--tracer-prior NATS]

The conditional score (``optimizer.edge_evidence: conditional``) counts a pair of two used joints
by its probability given that both are true, so a weakly seen true joint brings only its own
log-odds, and its confident pairs nothing: answers leave it out (the six-bars that become the
four-bar inside them). ``optimizer.pair_support`` adds, for every such pair, the weight times the
log-likelihood ratio of its score between "both joints true" and "not both"
(:meth:`linknet.calibration.Calibration.joint_support`).

For each seed this draws ``count`` new images of the split (``linknet generate --seed S``, the
held-out subsets' images removed), runs the model's vision stages once per image, and the exact
search at every weight: prints solvable, first and top 5 (of the solvable) and the user effort
ratio over all images, per seed and pooled. A model trained before the map (the shipped sketch
model of 2026-12-23) takes one fitted here on ``--fit-seed``'s new images of the training
subsets (70), its out-of-fold map's stand-in. ``--tracer-prior``: the search's
``optimizer.tracer_prior`` instead of the model's (``none``: no tracers). The held-out subsets and the real drawings take no
part.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.calibration import Platt  # noqa: E402
from linknet.config import Config  # noqa: E402
from linknet.data.datasets import generate_split, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth  # noqa: E402
from linknet.evaluation.protocol import optimization_record  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import candidates, candidates_to_input, load_model, with_given_joints  # noqa: E402
from linknet.structure.optimize import optimize  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402

sys.path.insert(0, str(ROOT / "bench"))
from study_fresh_calibration import samples  # noqa: E402


def with_fresh_support(model, split: str, seed: int, count: int = 70):
    """The model with a map of both joints being true fitted on new images of the training subsets."""
    _, held_out = split_subsets(split)
    with tempfile.TemporaryDirectory() as tmp:
        folder = generate_split(split, Path(tmp) / "fit", Config(), count, seed, progress=False)
        _, _, scores, _, both = samples(model, folder, held_out)
    calibration = replace(model.calibration, pairs_both_true=Platt.fit(scores, both), both_true_rate=float(both.mean()))
    print(f"fitted on {len(scores)} pairs of seed {seed}: {calibration.pairs_both_true}, "
          f"rate {calibration.both_true_rate:.3f}", flush=True)
    return replace(model, calibration=calibration)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--seeds", type=int, nargs="+", default=[777, 779])
    p.add_argument("--count", type=int, default=75)
    p.add_argument("--weights", type=float, nargs="+", default=[0.0, 1.0, 2.0, 3.0])
    p.add_argument("--fit-seed", type=int, default=888, help="where the model has no map of its own")
    p.add_argument("--tracer-prior", default=None, help="optimizer.tracer_prior in nats, or 'none'")
    args = p.parse_args(argv)
    model = load_model(args.checkpoint) if args.checkpoint else load_default_model(args.split)
    base = replace(model.config.optimizer, engine="exact", edge_evidence="conditional")
    if args.tracer_prior is not None:
        base = replace(base, tracer_prior=None if args.tracer_prior == "none" else float(args.tracer_prior))
    model = replace(model, config=replace(model.config, optimizer=base))
    if model.calibration is None:
        raise SystemExit("the model has no calibration")
    if model.calibration.pairs_both_true is None:
        model = with_fresh_support(model, args.split, args.fit_seed)
    _, held_out = split_subsets(args.split)
    items = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            folder = generate_split(args.split, Path(tmp) / str(seed), Config(), args.count, seed, progress=False)
            items[seed] = []
            for sample in tqdm(load_dataset(folder), desc=f"seed {seed}", unit="image"):
                if sample.name.rsplit("_", 1)[0] in held_out:
                    continue
                prep = prepare_image(sample.image_path)
                items[seed].append((candidates_to_input(candidates(model, prep.grey), prep), scoring_truth(sample.label),
                                    match_radius(sample.label.width, sample.label.height)))
    for weight in args.weights:
        config = replace(base, pair_support=weight)
        pooled = []
        for seed, rows in items.items():
            recs = []
            for cands, truth, radius in rows:
                cands = with_given_joints(cands, config, model.calibration)
                recs.append(optimization_record(cands, optimize(cands, config), truth, radius))
            pooled += recs
            print(json.dumps({"weight": weight, "seed": seed, **summary(recs)}), flush=True)
        print(json.dumps({"weight": weight, "seed": "pooled", **summary(pooled)}), flush=True)
    return 0


def summary(recs: list[dict]) -> dict:
    solvable = [r for r in recs if r["solvable"]]
    return {"images": len(recs), "solvable": len(solvable),
            "first": sum(r["merged_rank"] == 1 for r in solvable),
            "top5": sum(r["merged_rank"] is not None and r["merged_rank"] <= 5 for r in solvable),
            "user_effort_ratio": round(float(np.mean([r["user_effort_ratio"] for r in recs])), 4)}


if __name__ == "__main__":
    raise SystemExit(main())
