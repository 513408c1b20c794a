"""Benchmarks of the mechanism generator and the loop-closure solver (issue 2's speed target).

- ``mechanism_generation``: the 135 mechanisms of a textbook split (random families, partial
  mechanisms at the default rate), against the same count of plain crank-rocker four-bars as a
  floor; the target is well under 10 ms per mechanism.
- ``loop_closure_solve``: assembling perturbed poses of generated six- and eight-bars with
  ``LoopClosure.solve`` against ``scipy.optimize.least_squares`` (same residuals and Jacobian).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from scipy.optimize import least_squares

from linknet.mechanics.generator import random_mechanism
from linknet.mechanics.kinematics import LoopClosure


def _generation(count: int) -> dict:
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(count):
        random_mechanism(rng)
    seconds = time.perf_counter() - start
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(count):
        random_mechanism(rng, family="fourbar-crank-rocker", partial_prob=0.0)
    floor = time.perf_counter() - start
    return {"seconds": seconds, "reference_seconds": floor, "count": count,
            "ms_per_mechanism": 1000 * seconds / count}


def _problems(count: int):
    rng = np.random.default_rng(1)
    out = []
    for k in range(count):
        family = ("watt1", "stephenson3", "eightbar-triad", "jansen")[k % 4]
        mech = random_mechanism(rng, family=family, partial_prob=0.0)
        lk = mech.linkage
        fixed = [*lk.ground, mech.crank[1]]  # the crank angle given: a unique assembly
        system = LoopClosure(lk.num_joints, lk.edges, lk.link_lengths(), fixed)
        guess = lk.joints.copy()
        guess[system.free] += rng.normal(0.0, 0.03 * system.scale, (len(system.free), 2))
        out.append((system, guess))
    return out


def _solve(count: int) -> dict:
    problems = _problems(count)
    start = time.perf_counter()
    ours = [system.solve(guess)[2] for system, guess in problems]
    seconds = time.perf_counter() - start
    start = time.perf_counter()
    theirs = []
    for system, guess in problems:
        def pose(x, system=system, guess=guess):
            p = guess.copy()
            p[system.free] = x.reshape(-1, 2)
            return p
        res = least_squares(lambda x: system.residual(pose(x)), guess[system.free].ravel(),
                            jac=lambda x: system.jacobian(pose(x)), method="lm",
                            xtol=1e-15, ftol=1e-15, gtol=1e-15)
        theirs.append(system.length_error(pose(res.x)))
    reference = time.perf_counter() - start
    return {"seconds": seconds, "reference_seconds": reference, "count": count,
            "max_residual": float(max(ours)), "reference_max_residual": float(max(theirs))}


def run(quick: bool = False) -> dict:
    return {
        "mechanism_generation": _generation(40 if quick else 135),
        "loop_closure_solve": _solve(40 if quick else 200),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--full", action="store_true", help="the full counts (default: the quick ones)")
    args = p.parse_args(argv)
    print(json.dumps(run(quick=not args.full)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
