"""bench/study_ranker.py: answers re-ordered by fitted weights, the score's parts and the
parts read from the candidates alone."""
import numpy as np
from test_constraints import watt_six_bar
from test_exact import calibrated

from bench.study_ranker import EXTRA, extra_parts, features, reorder

from linknet.config import OptimizerConfig
from linknet.evaluation.metrics import Truth, solution_correct
from linknet.structure.exact import TERMS, exact_optimize, score_weights


def collected_row(seed: int = 0) -> dict:
    """One image's row as ``collect`` keeps it: the exact search's 10 best answers of label-made
    candidates of a Watt six-bar, with their parts."""
    lk = watt_six_bar()
    cands, _ = calibrated(lk, np.random.default_rng(seed), false_joints=3, true_p=0.95)
    config = OptimizerConfig(engine="exact", k_best=10)
    result = exact_optimize(cands, config)
    truth = Truth(lk, np.zeros((0, 2)), frozenset())
    return {"cands": cands, "result": result, "truth": truth, "radius": 5.0,
            "correct": [bool(solution_correct(s.linkage, truth, 5.0)) for s in result.solutions],
            "weights0": score_weights(config.body_prior, config.frame_prior, config.tracer_prior)}


def test_extra_parts_count_each_answer():
    row = collected_row()
    assert len(row["result"].solutions) >= 3
    for solution in row["result"].solutions:
        parts = extra_parts(row, solution)
        assert set(parts) == set(EXTRA)
        assert parts["n_joints"] == len(solution.candidate_joints)
        assert parts["n_edges"] == len(solution.linkage.edges)
        assert parts["weak_edges"] <= 0.0
        # the confident joints (the true ones, 0.95) the answer leaves out
        confident = set(np.flatnonzero(row["cands"].joint_probability > 0.9).tolist())
        assert parts["strong_unused"] == len(confident - set(solution.candidate_joints))
    truth = row["result"].solutions[row["correct"].index(True)]
    assert extra_parts(row, truth)["strong_unused"] == 0.0


def test_reorder_weighs_the_extra_parts():
    row = collected_row()
    names = list(TERMS)
    w = np.array([row["weights0"][n] for n in names])
    order, sums = reorder(row, names, w)
    assert sums == sorted(sums, reverse=True)
    assert order[0] == 0  # the score's own weights keep the score's order at the top
    # all weight on the number of joints: the answer using the most comes first (not the score's)
    order, _ = reorder(row, names + ["n_joints"], np.r_[np.zeros(len(names)), 1.0])
    counts = features(row, ["n_joints"])[:, 0]
    assert counts[order[0]] == counts.max()
    assert [counts[i] for i in order] == sorted(counts, reverse=True)
