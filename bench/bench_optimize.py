"""Structure optimizer h3: speed of the batched NSGA-II against stock pymoo, and its accuracy.

``run(quick)`` (called by bench/run.py) times one NSGA-II run at the paper's parameters
(population 200 N, 20 generations) with N = 15 candidate joints, for the fast engine and for
stock pymoo NSGA2 with the same operators and objectives. Both are timed in one child process
with every BLAS/OpenMP pool at one thread and the process pinned to one core, because the target
is "on one core" and numpy's OpenBLAS otherwise spreads these small products over busy cores.
Seconds are the child's CPU time (``time.process_time``), which on one thread is its time on one
core and, unlike wall time, does not grow when other jobs share the machine.

``python bench/bench_optimize.py --study`` measures, on noisy candidates made from labelled random
mechanisms (:func:`noisy_candidates`), the solved / top-1 / top-5 rates of both engines on the
same candidate sets, the top-1 rate of every ordering rule of :func:`all_rules` (the library's
``ORDERING_RULES`` and the study's own; the ordering only re-sorts each run's distinct solutions,
so all rules are scored on the same runs), and the top-1 rate of the default rule for several
prior costs of a body (``optimizer.body_prior``; chosen on ``--seed 0``, checked on ``--seed
1000`` and ``--seed 2000``). Prints one JSON object. ``--sets`` and ``--runs`` shrink it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from pymoo.operators.survival.rank_and_crowding.metrics import get_crowding_function

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's linknet, not an installed one

from linknet.candidates import Candidates  # noqa: E402
from linknet.config import OptimizerConfig  # noqa: E402
from linknet.mechanics import generator  # noqa: E402
from linknet.mechanics.linkage import Linkage  # noqa: E402
from linknet.structure.optimize import (  # noqa: E402
    ORDERING_RULES,
    FrontEvidence,
    NSGA2Parameters,
    StructureProblem,
    candidate_edges,
    groundable,
    hypothesis_log_likelihood,
    hypothesis_log_posterior,
    normalised_confidence,
    optimize,
    order_by_keys,
    run_fast_nsga2,
    run_pymoo_nsga2,
)

ONE_THREAD = {k: "1" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}

# -------------------------------------------------------------------------------------
# Candidates made from labels and the ordering rules of the study


def noisy_candidates(linkage: Linkage, rng: np.random.Generator, false_joints: int | None = None,
                     false_edges: int | None = None, true_confidence=(1.0, 0.25),
                     false_confidence=(0.55, 0.25), min_distance: float = 20.0,
                     margin: float = 60.0) -> tuple[Candidates, np.ndarray]:
    """Candidates as the vision stages would give them for a labelled mechanism.

    True joints and true edges get confidences drawn from ``N(true_confidence)``, false ones from
    ``N(false_confidence)`` (the two overlap), all clipped to at least 0.02. False joints lie
    uniformly in the mechanism's bounding box grown by ``margin`` pixels, at least
    ``min_distance`` from every other joint; each has at least one false edge (the unused-joint
    filter h2 removes joints without one), and the other false edges join random pairs that are
    not true edges (true joints included, e.g. a four-bar's diagonal). Joint order is shuffled.

    Args:
        linkage: the labelled mechanism.
        rng: the random source.
        false_joints: how many; default half the true joints, rounded.
        false_edges: how many at least; default half the true edges, rounded.

    Returns: ``(candidates, true_index)``: ``true_index[i]`` is the candidate index of true joint
    i, so the true mechanism's candidate edges are ``true_index[linkage.edges]``.
    """
    n_true = linkage.num_joints
    n_false = int(round(0.5 * n_true)) if false_joints is None else int(false_joints)
    n_false_edges = int(round(0.5 * len(linkage.edges))) if false_edges is None else int(false_edges)
    pts = [p for p in linkage.joints]
    lo, hi = linkage.joints.min(axis=0) - margin, linkage.joints.max(axis=0) + margin
    for _ in range(1000 * max(n_false, 1)):
        if len(pts) == n_true + n_false:
            break
        p = rng.uniform(lo, hi)
        if np.min(np.linalg.norm(np.asarray(pts) - p, axis=1)) >= min_distance:
            pts.append(p)
    n = len(pts)
    true_edges = set(linkage.edges)
    pairs = set()
    for f in range(n_true, n):
        while True:
            o = int(rng.integers(n))
            pair = (min(f, o), max(f, o))
            if o != f and pair not in pairs:
                pairs.add(pair)
                break
    free = [(i, j) for i in range(n) for j in range(i + 1, n) if (i, j) not in true_edges and (i, j) not in pairs]
    extra = max(0, n_false_edges - len(pairs))
    for k in rng.permutation(len(free))[:extra]:
        pairs.add(free[k])

    def draw(mean_sd, size):
        return np.clip(rng.normal(mean_sd[0], mean_sd[1], size), 0.02, None)

    joint_conf = np.concatenate([draw(true_confidence, n_true), draw(false_confidence, n - n_true)])
    edges = list(true_edges) + sorted(pairs)
    edge_conf = np.concatenate([draw(true_confidence, len(true_edges)), draw(false_confidence, len(pairs))])
    perm = rng.permutation(n)  # perm[new] = old
    new_of = np.empty(n, np.int64)
    new_of[perm] = np.arange(n)
    e = np.sort(new_of[np.asarray(edges, np.int64)], axis=1)
    order = np.lexsort((e[:, 1], e[:, 0]))
    cands = Candidates(np.asarray(pts)[perm], joint_conf[perm], e[order], edge_conf[order])
    return cands, new_of[:n_true]


def evidence_of(candidates: Candidates, solutions, body_prior: float = 1.5) -> FrontEvidence:
    """:class:`FrontEvidence` of solutions of ``candidates`` (to re-order them by another rule)."""
    index = {(int(i), int(j)): k for k, (i, j) in enumerate(candidates.edges.tolist())}
    present = np.zeros((len(solutions), len(candidates.edges)), bool)
    for r, s in enumerate(solutions):
        present[r, [index[e] for e in candidate_edges(s)]] = True
    n = candidates.num_joints
    used = np.zeros((len(solutions), n), bool)
    for r, s in enumerate(solutions):
        used[r, list(s.candidate_joints)] = True
    ground_ok = np.array([groundable(s.linkage.num_joints, s.linkage.bodies) for s in solutions], bool)
    return FrontEvidence(used, present, normalised_confidence(candidates.joint_confidence),
                         normalised_confidence(candidates.edge_confidence), ground_ok,
                         np.array([len(s.linkage.bodies) for s in solutions], np.int64), body_prior)


def crowding_distance(F: np.ndarray) -> np.ndarray:
    """pymoo's NSGA-II crowding distance of a set of objective vectors (inf at the extremes)."""
    return get_crowding_function("cd").do(np.asarray(F, np.float64), n_remove=0)


def above_average_evidence(ev: FrontEvidence) -> np.ndarray:
    """``(S,)``: summed normalised confidence above the image's mean, over used joints and edges.

    A used candidate adds ``s - mean(s)`` of its family: a detection stronger than the average
    one speaks for the hypothesis, a weaker one against it. It is invariant to the scale and the
    offset of the detector's confidences.
    """
    js, es = ev.joint_score, ev.edge_score
    return (ev.joint_used @ (js - js.mean())) + (ev.edge_present @ (es - es.mean()))


def _normalised_sum(F):
    lo, hi = F.min(axis=0), F.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    return ((F - lo) / span)[:, :4].sum(axis=1)


# The ordering rules compared by the study: the library's (ORDERING_RULES) and these. Each maps
# the minimised objectives F (S, 5) of a front's distinct solutions (and their FrontEvidence) to
# sort keys, compared left to right, smallest first. All but "sum_all" put the solutions that
# satisfy the most constraints first (f5 is minus the satisfied fraction).
STUDY_RULES = {
    "feasibility_then_normalised_sum": lambda F, ev: [F[:, 4], _normalised_sum(F)],
    "feasibility_then_confidence": lambda F, ev: [F[:, 4], F[:, 0] + F[:, 1]],
    "feasibility_then_residual": lambda F, ev: [F[:, 4], F[:, 2] + F[:, 3]],
    "feasibility_then_crowding": lambda F, ev: [F[:, 4], -crowding_distance(F)],
    "feasibility_then_evidence": lambda F, ev: [F[:, 4], -above_average_evidence(ev)],
    "feasibility_groundable_then_evidence": lambda F, ev: [
        F[:, 4], ~ev.groundable, -above_average_evidence(ev)],
    "feasibility_then_likelihood": lambda F, ev: [F[:, 4], -hypothesis_log_likelihood(ev)],
    "feasibility_groundable_then_likelihood": lambda F, ev: [
        F[:, 4], ~ev.groundable, -hypothesis_log_likelihood(ev)],
    "feasibility_groundable_then_confidence": lambda F, ev: [
        F[:, 4], ~ev.groundable, F[:, 0] + F[:, 1]],
    "sum_all": lambda F, ev: [F.sum(axis=1)],
}


def all_rules() -> dict:
    """Every rule the study scores: the library's registered ones first, then the study's."""
    return {**dict(ORDERING_RULES.items()), **STUDY_RULES}


BODY_COSTS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)


def labelled_mechanisms(count: int, seed: int):
    """``count`` labelled linkages: the data engine's families in turn."""
    rng = np.random.default_rng(seed)
    families = generator.FAMILIES
    return [generator.random_mechanism(rng, family=families[k % len(families)]).linkage
            for k in range(count)]


def candidate_sets(count: int, seed: int, **noise):
    """``[(candidates, true candidate edges)]`` made from labelled random mechanisms."""
    rng = np.random.default_rng(seed + 1)
    out = []
    for lk in labelled_mechanisms(count, seed):
        cands, index = noisy_candidates(lk, rng, **noise)
        out.append((cands, [(int(index[i]), int(index[j])) for i, j in lk.edges]))
    return out


def n15_candidates(seed: int = 0):
    """15 candidates: an eight-bar (or any mechanism) plus false joints up to 15."""
    rng = np.random.default_rng(seed)
    lk = generator.random_mechanism(rng, family="eightbar-triad").linkage
    return noisy_candidates(lk, rng, false_joints=15 - lk.num_joints)[0]


def _objective_matrix(solutions) -> np.ndarray:
    o = [[-s.objectives["joint_likelihood"], -s.objectives["connection_likelihood"],
          s.objectives["residual_joints"], s.objectives["residual_connections"],
          -s.objectives["feasibility"]] for s in solutions]
    return np.asarray(o, np.float64).reshape(-1, 5)


def rates(sets, config, seed: int = 0, rules=None):
    """Solved, top-1 and top-5 rates over candidate sets, and top-1 under every ordering rule.

    solved: fraction of sets whose true mechanism is in the final front of at least one run;
    top-N: fraction of runs whose true mechanism is among the first N ordered solutions;
    merged_top-N: fraction of sets whose true mechanism is among the first N of the result's
    merged solutions (the non-dominated union of the runs, what the recognizer writes).
    """
    rules = all_rules() if rules is None else {r: all_rules()[r] for r in rules}
    solved, top1, top5, runs, seconds, merged1, merged5 = 0, 0, 0, 0, 0.0, 0, 0
    rule_top1 = {r: 0 for r in rules}
    costs = BODY_COSTS if rules else ()
    cost_top1 = {c: 0 for c in costs}
    for k, (cands, truth) in enumerate(sets):
        want = frozenset(tuple(sorted(e)) for e in truth)
        res = optimize(cands, config, seed=seed + k)
        hit_any = False
        for run in res.runs:
            runs += 1
            seconds += run.seconds
            flags = np.array([candidate_edges(s) == want for s in run.solutions], bool)
            hit_any |= bool(flags.any())
            top1 += bool(flags[:1].any())
            top5 += bool(flags[:5].any())
            F = _objective_matrix(run.solutions)
            ev = evidence_of(cands, run.solutions, config.body_prior) if rules else None
            for r, rule in rules.items():
                order = order_by_keys(rule(F, ev)) if len(F) else []
                rule_top1[r] += bool(len(order) and flags[order[0]])
            for c in costs:
                key = [F[:, 4], ~ev.groundable, -hypothesis_log_posterior(ev, c)]
                order = order_by_keys(key) if len(F) else []
                cost_top1[c] += bool(len(order) and flags[order[0]])
        solved += hit_any
        merged = [candidate_edges(s) == want for s in res.solutions]
        merged1 += any(merged[:1])
        merged5 += any(merged[:5])
    n = len(sets)
    return {"sets": n, "runs": runs, "solved": solved / n, "top1": top1 / runs, "top5": top5 / runs,
            "merged_top1": merged1 / n, "merged_top5": merged5 / n, "seconds_per_run": seconds / runs,
            "top1_by_ordering": {r: v / runs for r, v in rule_top1.items()},
            "top1_by_body_cost": {str(c): v / runs for c, v in cost_top1.items()}}


def _time_child(repeats: int) -> dict:
    """Runs inside the single-threaded child: one run per engine on the same 15 candidates."""
    cands = n15_candidates(0)
    params = NSGA2Parameters.from_config(OptimizerConfig(), cands.num_joints)
    fast = []
    for r in range(repeats):
        problem = StructureProblem(cands)
        t0 = time.process_time()
        run_fast_nsga2(problem, params, seed=r)
        fast.append(time.process_time() - t0)
    problem = StructureProblem(cands)
    t0 = time.process_time()
    run_pymoo_nsga2(problem, params, seed=0)
    ref = time.process_time() - t0
    return {"seconds": float(np.median(fast)), "reference_seconds": ref,
            "n_candidates": int(cands.num_joints), "n_candidate_edges": int(len(cands.edges)),
            "population": params.population, "generations": params.generations,
            "fast_runs": repeats}


def run(quick: bool = False) -> dict:
    env = dict(os.environ, **ONE_THREAD, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--time-child", str(2 if quick else 5)]
    if hasattr(os, "sched_getaffinity") and len(os.sched_getaffinity(0)) > 1:
        cmd = ["taskset", "-c", str(min(os.sched_getaffinity(0))), *cmd]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    return {"optimize_n15": json.loads(out.stdout.strip().splitlines()[-1])}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--time-child", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--study", action="store_true", help="accuracy of both engines and orderings")
    p.add_argument("--sets", type=int, default=42)
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--reference-sets", type=int, default=14, help="sets also run by stock pymoo")
    p.add_argument("--reference-runs", type=int, default=2)
    p.add_argument("--constraints", default="graph")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.time_child is not None:
        print(json.dumps(_time_child(args.time_child)))
        return 0
    if not args.study:
        print(json.dumps(run(quick=False)))
        return 0
    sets = candidate_sets(args.sets, args.seed)
    base = OptimizerConfig(constraints=args.constraints)
    out = {"noise": "noisy_candidates defaults", "constraints": args.constraints,
           "fast": rates(sets, dataclasses.replace(base, runs=args.runs), args.seed)}
    print(json.dumps(out), file=sys.stderr, flush=True)
    if args.reference_sets:
        same = sets[:args.reference_sets]
        cfg = dataclasses.replace(base, runs=args.reference_runs)
        out["fast_on_reference_sets"] = rates(same, cfg, args.seed, rules=[])
        out["pymoo_on_reference_sets"] = rates(same, dataclasses.replace(cfg, engine="pymoo"),
                                               args.seed, rules=[])
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
