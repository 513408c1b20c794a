"""Structure optimizer h3: speed of the batched NSGA-II against stock pymoo, and its accuracy.

``run(quick)`` (called by bench/run.py) times one NSGA-II run at the paper's parameters
(population 200 N, 20 generations) with N = 15 candidate joints, for the fast engine and for
stock pymoo NSGA2 with the same operators and objectives. Both are timed in one child process
with every BLAS/OpenMP pool at one thread and the process pinned to one core, because the target
is "on one core" and numpy's OpenBLAS otherwise spreads these small products over busy cores.
Seconds are the child's CPU time (``time.process_time``), which on one thread is its time on one
core and, unlike wall time, does not grow when other jobs share the machine.

``python bench/bench_optimize.py --study`` measures, on noisy candidates made from labelled random
mechanisms (``linknet.structure.optimize.noisy_candidates``), the solved / top-1 / top-5 rates of both
engines on the same candidate sets, the top-1 rate of every ordering rule of
``linknet.structure.optimize.ORDERING_RULES`` (the ordering only re-sorts each run's distinct solutions,
so all rules are scored on the same runs), and the top-1 rate of the default rule for several
prior costs of a body (``BODY_LOG_PRIOR``; chosen on ``--seed 0``, checked on ``--seed 1000`` and
``--seed 2000``). Prints one JSON object.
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

ROOT = Path(__file__).resolve().parent.parent
ONE_THREAD = {k: "1" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}


BODY_COSTS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)


def labelled_mechanisms(count: int, seed: int):
    """``count`` labelled linkages: the data engine's families in turn."""
    from linknet import mechanisms

    rng = np.random.default_rng(seed)
    families = mechanisms.FAMILIES
    return [mechanisms.random_mechanism(rng, family=families[k % len(families)]).linkage
            for k in range(count)]


def candidate_sets(count: int, seed: int, **noise):
    """``[(candidates, true candidate edges)]`` made from labelled random mechanisms."""
    from linknet.structure.optimize import noisy_candidates

    rng = np.random.default_rng(seed + 1)
    out = []
    for lk in labelled_mechanisms(count, seed):
        cands, index = noisy_candidates(lk, rng, **noise)
        out.append((cands, [(int(index[i]), int(index[j])) for i, j in lk.edges]))
    return out


def n15_candidates(seed: int = 0):
    """15 candidates: an eight-bar (or any mechanism) plus false joints up to 15."""
    from linknet import mechanisms
    from linknet.structure.optimize import noisy_candidates

    rng = np.random.default_rng(seed)
    lk = mechanisms.random_mechanism(rng, family="eightbar-triad").linkage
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
    from linknet.structure.optimize import (
        ORDERING_RULES,
        candidate_edges,
        evidence_of,
        hypothesis_log_posterior,
        optimize,
        order_solutions,
    )

    rules = list(ORDERING_RULES) if rules is None else rules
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
            ev = evidence_of(cands, run.solutions) if rules else None
            for r in rules:
                order = order_solutions(F, r, ev)
                rule_top1[r] += bool(len(order) and flags[order[0]])
            for c in costs:
                key = [F[:, 4], ~ev.groundable, -hypothesis_log_posterior(ev, c)]
                order = np.lexsort([np.round(np.asarray(k, np.float64), 12) for k in key][::-1])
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
    from linknet.config import OptimizerConfig
    from linknet.structure.optimize import NSGA2Parameters, StructureProblem, run_fast_nsga2, run_pymoo_nsga2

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
    sys.path.insert(0, str(ROOT))
    if args.time_child is not None:
        print(json.dumps(_time_child(args.time_child)))
        return 0
    if not args.study:
        print(json.dumps(run(quick=False)))
        return 0
    from linknet.config import OptimizerConfig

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
