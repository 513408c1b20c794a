import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from linknet.candidates import Candidates
from linknet.data.labels import parse_label
from linknet.evaluation.metrics import (
    IGNORED,
    Truth,
    average_precision,
    correction_steps,
    ignored_edges,
    manual_steps,
    match_edges,
    match_joints,
    match_radius,
    mean_average_precision,
    pr_curve,
    scoring_truth,
    solution_correct,
    solvable,
    user_effort_ratio,
)
from linknet.mechanics.linkage import Linkage

R = 20.0

# Figure 13 (a): a four-bar, ground pivots 0 and 3.
FOURBAR = Linkage([[100, 400], [150, 200], [400, 180], [450, 400]], [(0, 1), (1, 2), (2, 3)], [0, 3])


def test_match_radius_is_two_percent_of_diagonal():
    assert match_radius(800, 600) == pytest.approx(20.0)
    assert match_radius(800, 600, 0.05) == pytest.approx(50.0)


def test_match_joints_greedy_by_confidence_nearest_unmatched():
    true = [[0, 0], [30, 0]]
    # Detection 1 is most confident and nearest to true 1 (dist 5 vs 25 to true 0) -> true 1;
    # detection 0 is then nearest the remaining true 0; detection 2 duplicates true 0 -> FP.
    pred = [[2, 0], [25, 0], [1, 1], [200, 200]]
    conf = [0.8, 0.9, 0.5, 0.95]
    m = match_joints(pred, conf, true, R)
    assert m.pred_to_true.tolist() == [0, 1, -1, -1]
    assert m.is_tp.tolist() == [True, True, False, False]
    assert m.num_true == 2


def test_match_joints_duplicate_is_false_positive_not_a_farther_joint():
    # PASCAL VOC: the second detection's nearest true joint (0, 3 px away) is taken, so it is a
    # duplicate and a false positive, though true joint 1 (12 px away) is unmatched and in reach.
    m = match_joints([[1, 0], [3, 0]], [0.9, 0.8], [[0, 0], [15, 0]], R)
    assert m.pred_to_true.tolist() == [0, -1]
    assert m.is_tp.tolist() == [True, False]


def test_match_joints_confidence_order_decides_contested_joint():
    # Both detections reach only true 0; the more confident one takes it.
    m = match_joints([[5, 0], [-3, 0]], [0.2, 0.7], [[0, 0]], R)
    assert m.pred_to_true.tolist() == [-1, 0]


def test_match_joints_radius_is_inclusive_and_strict_beyond():
    m = match_joints([[20, 0], [0, 20.01]], [1, 1], [[0, 0], [0, 0]], R)
    assert m.pred_to_true.tolist() == [0, -1]


def test_match_joints_ignores_extra_points_only_when_unmatched():
    true = [[0, 0]]
    extra = [[100, 0], [5, 0]]
    m = match_joints([[102, 0], [300, 0], [3, 0]], [0.9, 0.8, 0.7], true, R, ignore_xy=extra)
    assert m.pred_to_true.tolist() == [IGNORED, -1, 0]
    assert m.scored.tolist() == [False, True, True]


def test_match_joints_empty_inputs():
    m = match_joints(np.zeros((0, 2)), [], [[1, 1]], R)
    assert m.pred_to_true.shape == (0,) and m.num_true == 1
    m = match_joints([[1, 1]], [1.0], np.zeros((0, 2)), R)
    assert m.pred_to_true.tolist() == [-1]


def test_match_edges_each_true_edge_once_by_confidence():
    pred_to_true = np.array([0, 1, 2, 1, -1])
    pred_edges = [[0, 1], [0, 3], [1, 2], [0, 2], [2, 4]]
    conf = [0.5, 0.9, 0.8, 0.7, 0.6]
    tp = match_edges(pred_edges, conf, pred_to_true, [(0, 1), (1, 2)])
    # (0,3) maps to (0,1) first (conf 0.9), so (0,1) at 0.5 is a duplicate; (0,2) is no true
    # edge; (2,4) touches a false positive joint.
    assert tp.tolist() == [False, True, True, False, False]


def test_ignored_edges_extra_points_and_optional():
    p2t = np.array([0, 1, IGNORED, 2])
    e = [[0, 1], [1, 2], [0, 3], [1, 3]]
    out = ignored_edges(e, p2t, optional_edges=[(0, 2)])
    assert out.tolist() == [False, True, True, False]


def test_pr_curve_known_values_and_ties():
    conf = [0.9, 0.8, 0.8, 0.3]
    tp = [True, False, True, False]
    p, r, thr = pr_curve(conf, tp, num_true=4)
    assert thr.tolist() == [0.9, 0.8, 0.3]
    np.testing.assert_allclose(p, [1.0, 2 / 3, 0.5])
    np.testing.assert_allclose(r, [0.25, 0.5, 0.5])


def test_average_precision_all_point_interpolation():
    # Ranked: TP, FP, TP, FP, TP with 4 true objects.
    conf = [5, 4, 3, 2, 1]
    tp = [True, False, True, False, True]
    # Recall steps 0.25 @ P 1, 0.5 @ P 2/3, 0.75 @ P 3/5; the last quarter is never reached.
    expected = 0.25 * 1 + 0.25 * (2 / 3) + 0.25 * 0.6
    assert average_precision(conf, tp, 4) == pytest.approx(expected)
    # Interpolation: a later higher precision lifts earlier points.
    conf = [4, 3, 2, 1]
    tp = [False, True, True, True]   # P = 0, .5, .667, .75 at R = 0, 1/3, 2/3, 1
    assert average_precision(conf, tp, 3) == pytest.approx(0.75)
    assert average_precision([1, 2], [True, True], 2) == pytest.approx(1.0)
    assert average_precision([], [], 3) == 0.0
    assert math.isnan(average_precision([1.0], [False], 0))


def test_average_precision_matches_sklearn_style_reference():
    rng = np.random.default_rng(0)
    conf = rng.random(50)
    tp = rng.random(50) < 0.4
    num_true = int(tp.sum()) + 5
    # Reference: VOC's loop over sorted detections with precision envelope.
    order = np.argsort(-conf)
    ctp = np.cumsum(tp[order]); cfp = np.cumsum(~tp[order])
    rec = ctp / num_true; prec = ctp / (ctp + cfp)
    mrec = np.r_[0, rec, 1]; mpre = np.r_[0, prec, 0]
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    ref = sum((mrec[i] - mrec[i - 1]) * mpre[i] for i in range(1, len(mrec)) if mrec[i] != mrec[i - 1])
    assert average_precision(conf, tp, num_true) == pytest.approx(ref)


def test_mean_average_precision_skips_nan():
    assert mean_average_precision({"a": 0.5, "b": 1.0, "c": float("nan")}) == pytest.approx(0.75)


def test_solvable_needs_every_true_joint_and_edge():
    jitter = FOURBAR.joints + [[3, -2], [0, 5], [-4, 0], [2, 2]]
    extra_joint = np.vstack([jitter, [[700, 500]]])
    cands = Candidates(extra_joint, np.ones(5), [[0, 1], [1, 2], [2, 3], [0, 4], [1, 3]], np.ones(5))
    assert solvable(cands, FOURBAR, R)
    missing_edge = Candidates(extra_joint, np.ones(5), [[0, 1], [2, 3], [0, 4]], np.ones(3))
    assert not solvable(missing_edge, FOURBAR, R)
    missing_joint = Candidates(jitter[:3], np.ones(3), [[0, 1], [1, 2]], np.ones(2))
    assert not solvable(missing_joint, FOURBAR, R)


def test_solvable_one_to_one_search_resolves_ambiguity():
    # Two true joints 30 px apart; candidate 0 is near both, candidate 1 only near true 1.
    truth = Linkage([[0, 0], [30, 0], [0, 200]], [(0, 2), (1, 2)])
    cands = Candidates([[15, 0], [40, 0], [0, 200]], np.ones(3), [[0, 2], [1, 2]], np.ones(2))
    assert solvable(cands, truth, R)
    cands = Candidates([[15, 0], [0, 200]], np.ones(2), [[0, 1]], np.ones(1))
    assert not solvable(cands, truth, R)


def test_solution_correct():
    moved = Linkage(FOURBAR.joints + 5, FOURBAR.edges)
    assert solution_correct(moved, FOURBAR, R)
    perm = [2, 0, 3, 1]
    inv = np.argsort(perm)
    permuted = Linkage(FOURBAR.joints[perm], [(inv[i], inv[j]) for i, j in FOURBAR.edges])
    assert solution_correct(permuted, FOURBAR, R)
    assert not solution_correct(Linkage(FOURBAR.joints, FOURBAR.edges + ((0, 2),)), FOURBAR, R)
    assert not solution_correct(Linkage(FOURBAR.joints, FOURBAR.edges[:2]), FOURBAR, R)
    far = FOURBAR.joints.copy(); far[2] += [0, 30]
    assert not solution_correct(Linkage(far, FOURBAR.edges), FOURBAR, R)


def test_solution_correct_ignores_joints_on_extra_points():
    tracer = [275, 120]
    pred = Linkage(np.vstack([FOURBAR.joints, [tracer]]), FOURBAR.edges + ((1, 4), (2, 4)))
    assert not solution_correct(pred, FOURBAR, R)
    assert solution_correct(pred, FOURBAR, R, ignore_xy=[tracer])
    assert correction_steps(pred, Truth(FOURBAR, np.array([tracer])), R) == 0


# --- user effort: the five step kinds of Figure 13, one by one -------------------------------


def test_steps_correct_solution_is_zero():
    assert correction_steps(FOURBAR, FOURBAR, R) == 0


def test_step_b_remove_joint_with_its_edges():
    pred = Linkage(np.vstack([FOURBAR.joints, [[300, 500]]]), FOURBAR.edges + ((0, 4), (3, 4)))
    assert correction_steps(pred, FOURBAR, R) == 1


def test_step_c_remove_edge():
    pred = Linkage(FOURBAR.joints, FOURBAR.edges + ((0, 2),))
    assert correction_steps(pred, FOURBAR, R) == 1


def test_step_d_add_joint():
    # A true joint with no edges of its own isolates the step: one add (its edges would be
    # further add-edge steps).
    truth = Linkage(np.vstack([FOURBAR.joints, [[300, 500]]]), FOURBAR.edges)
    assert correction_steps(FOURBAR, truth, R) == 1


def test_step_e_add_edge():
    pred = Linkage(FOURBAR.joints, FOURBAR.edges[1:])
    assert correction_steps(pred, FOURBAR, R) == 1


def test_step_f_move_joint_keeping_edges():
    far = FOURBAR.joints.copy()
    far[1] += [60, -10]
    assert correction_steps(Linkage(far, FOURBAR.edges), FOURBAR, R) == 1


def test_steps_combinations():
    # A path 2-0-1-3 read against the true path 0-1-2-3: the reversed assignment (pred 2 -> 3,
    # 1 -> 1, 0 -> 2, 3 -> 0) needs two moves and no edge step.
    j = FOURBAR.joints.copy()
    j[0] += [50, 0]
    pred = Linkage(np.vstack([j[[0, 1, 3]], [[600, 100]]]), [(0, 1), (0, 2), (1, 3)])
    assert correction_steps(pred, FOURBAR, R) == 2
    # A star around displaced joint 0 plus a far spurious joint. Best: move pred 0 to true 2
    # (its edges then give (1, 2) and (2, 3)), move the spurious joint to true 0, remove its wrong
    # edge (0, 2) and add (0, 1): 4. Keeping pred 0 at true 0 would cost 6 (move, remove edge,
    # remove spurious joint, add joint 2 and its two edges).
    star = Linkage(np.vstack([j[[0, 1, 3]], [[700, 550]]]), [(0, 1), (0, 2), (0, 3)])
    assert correction_steps(star, FOURBAR, R) == 4
    assert user_effort_ratio(4, FOURBAR) == pytest.approx(4 / 7)


def test_steps_assignment_beats_nearest_neighbour():
    # Pred joint A sits within radius of true 0 but has the edges of true 1 (60 px away); moving
    # it to true 1 (1 step) and adding joint 0 with its edge (2) is cheaper than keeping it at 0
    # (remove the wrong edge A-(60, 200), add the 2 missing ones, add joint 1: 4).
    truth = Linkage([[0, 0], [60, 0], [60, 200], [200, 0]], [(0, 3), (1, 2), (1, 3)])
    pred = Linkage([[5, 0], [60, 200], [200, 0]], [(0, 1), (0, 2)])
    assert correction_steps(pred, truth, R) == 3
    assert _assignment_steps(pred, truth, R, [1, 2, 3]) == 3
    # Nearest-neighbour baseline for contrast: A -> true 0 costs more.
    nearest = [int(np.argmin(np.linalg.norm(truth.joints - p, axis=1))) for p in pred.joints]
    assert nearest == [0, 2, 3]
    assert _assignment_steps(pred, truth, R, nearest) == 4
    assert not solution_correct(pred, truth, R)


def test_user_effort_ratio_cap_and_empty_solution():
    assert user_effort_ratio(0, FOURBAR) == 0.0
    assert manual_steps(FOURBAR) == 7
    assert user_effort_ratio(6, FOURBAR) == pytest.approx(6 / 7)
    # capped at 1: a solution worse than none costs what building the model by hand costs
    assert user_effort_ratio(7, FOURBAR) == user_effort_ratio(8, FOURBAR) == user_effort_ratio(100, FOURBAR) == 1.0
    # five far joints, all joined (K5): 4 moves, 1 removal and 3 wrong edges of the kept K4
    much_wrong = Linkage([[400.0 + 50 * k, 50 + 10 * k] for k in range(5)], list(itertools.combinations(range(5), 2)))
    steps = correction_steps(much_wrong, FOURBAR, R)
    assert steps == 8 > manual_steps(FOURBAR) and user_effort_ratio(steps, FOURBAR) == 1.0
    empty = Linkage(np.zeros((0, 2)), [])
    assert correction_steps(empty, FOURBAR, R) == manual_steps(FOURBAR) == 7


def _assignment_steps(pred: Linkage, truth: Linkage, radius: float, assign) -> int:
    """The steps of one final assignment (``assign[i]``: the true joint pred joint ``i`` ends at,
    -1 removed), counted term by term as in :func:`correction_steps`'s docstring."""
    te = set(truth.edges)
    used = [s for s in assign if s >= 0]
    assert len(used) == len(set(used))
    cost = 0
    for i, s in enumerate(assign):
        if s < 0:
            cost += 1
        elif np.linalg.norm(pred.joints[i] - truth.joints[s]) > radius:
            cost += 1
    cost += truth.num_joints - len(used)
    mapped = set()
    for i, j in pred.edges:
        if assign[i] >= 0 and assign[j] >= 0:
            e = (min(assign[i], assign[j]), max(assign[i], assign[j]))
            mapped.add(e)
            cost += e not in te
    cost += len(te - mapped)
    return cost


def _brute_force_steps(pred: Linkage, truth: Linkage, radius: float) -> int:
    n, t = pred.num_joints, truth.num_joints
    return min(_assignment_steps(pred, truth, radius, assign)
               for assign in itertools.product(range(-1, t), repeat=n)
               if len({s for s in assign if s >= 0}) == sum(s >= 0 for s in assign))


@st.composite
def _linkage(draw, max_joints):
    n = draw(st.integers(0, max_joints))
    pts = draw(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=n, max_size=n))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    edges = draw(st.lists(st.sampled_from(pairs), unique=True)) if pairs else []
    # Grid of 30 px: neighbours are out of reach, exact positions and +-10 px jitter are within.
    jitter = draw(st.lists(st.tuples(st.integers(-10, 10), st.integers(-10, 10)), min_size=n, max_size=n))
    xy = np.array(pts, float).reshape(-1, 2) * 30 + np.array(jitter, float).reshape(-1, 2)
    return Linkage(xy, edges)


@settings(max_examples=150, deadline=None)
@given(_linkage(5), _linkage(4))
def test_correction_steps_is_the_exact_minimum(pred, truth):
    steps = correction_steps(pred, truth, R)
    assert steps == _brute_force_steps(pred, truth, R)
    assert (steps == 0) == solution_correct(pred, truth, R)


def test_correction_steps_larger_case():
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 800, (12, 2))
    edges = [(i, i + 1) for i in range(11)] + [(0, 5), (2, 9), (3, 7)]
    truth = Linkage(xy, edges)
    pred_xy = np.vstack([xy[:10] + rng.uniform(-5, 5, (10, 2)), rng.uniform(0, 800, (4, 2))])
    pred_edges = [(i, i + 1) for i in range(9)] + [(0, 5), (3, 7), (10, 11), (12, 13), (1, 12)]
    pred = Linkage(pred_xy, pred_edges)
    # Best: move spurious 10 and 11 onto true 10 and 11 (their edge (10, 11) is true), add edges
    # (9, 10) and (2, 9), remove spurious 12 and 13 with their edges: 2 + 2 + 2. Removing all
    # four spurious joints instead would cost 4 + 2 + 4 = 10.
    import time
    start = time.perf_counter()
    assert correction_steps(pred, truth, R) == 6
    assert time.perf_counter() - start < 2.0


def test_scoring_truth_conventions():
    data = {
        "image": "images/a.png", "width": 800, "height": 600,
        "joints": [[100, 400], [150, 200], [400, 180], [450, 400], [300, 100], [320, 120]],
        "edges": [[0, 1], [1, 2], [2, 3], [0, 3], [1, 4], [2, 5]], "ground": [0, 3],
        "extra_points": [[600, 50]], "ground_ground_edges": [[0, 3]], "ghost_joints": [4, 5],
    }
    label = parse_label(data)
    keep = scoring_truth(label)
    assert keep.linkage.num_joints == 6 and (0, 3) in keep.linkage.edges and not keep.optional_edges
    assert keep.ignore_xy.tolist() == [[600, 50]]
    opt = scoring_truth(label, ground_ground_edges="optional")
    assert opt.optional_edges == {(0, 3)} and (0, 3) not in opt.required_edges
    drop = scoring_truth(label, ground_ground_edges="drop", ghost_joints="ignore")
    assert drop.linkage.num_joints == 4 and drop.linkage.edges == ((0, 1), (1, 2), (2, 3))
    assert len(drop.ignore_xy) == 3
    # Optional frame link: solutions with or without it are both correct, and cost 0.
    four = opt.linkage.subgraph(range(6))
    without = Linkage(four.joints, [e for e in four.edges if e != (0, 3)])
    assert solution_correct(four, opt, R) and solution_correct(without, opt, R)
    assert correction_steps(without, opt, R) == 0 and correction_steps(without, keep, R) == 1
    assert manual_steps(opt) == 6 + 5
