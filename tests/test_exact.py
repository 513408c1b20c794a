import itertools
from dataclasses import replace

import numpy as np
import pytest
from test_constraints import four_bar, stephenson_six_bar, watt_six_bar

from bench.bench_optimize import noisy_candidates

from linknet.candidates import Candidates, Solution
from linknet.config import OptimizerConfig
from linknet.structure.exact import (
    TERMS,
    ExactSearch,
    Held,
    candidate_log_odds,
    exact_optimize,
    score_weights,
)
from linknet.structure.optimize import candidate_edges, optimize

EXACT = OptimizerConfig(engine="exact")


def calibrated(lk, rng, false_joints=2, true_p=0.9, false_p=0.2, frame=None):
    """Label-made candidates of ``lk`` with probabilities (true ones high, false ones low);
    ``frame``: a drawn frame link, added as a confident candidate edge."""
    c, index = noisy_candidates(lk, rng, false_joints=false_joints)
    true_joints = set(index.tolist())
    true_edges = {tuple(sorted((int(index[i]), int(index[j])))) for i, j in lk.edges}
    edges = [tuple(e) for e in c.edges.tolist()]
    if frame is not None:
        f = tuple(sorted((int(index[frame[0]]), int(index[frame[1]]))))
        true_edges.add(f)
        if f not in edges:
            edges.append(f)
    edges = sorted(edges)
    jp = np.where([j in true_joints for j in range(c.num_joints)], true_p, false_p)
    ep = np.where([e in true_edges for e in edges], true_p, false_p)
    return Candidates(c.joints, jp, edges, ep, jp, ep), frozenset(true_edges)


def test_log_odds_are_the_calibrated_probabilities():
    c, _ = calibrated(four_bar(), np.random.default_rng(0))
    jo, eo = candidate_log_odds(c)
    assert np.allclose(jo, np.log(c.joint_probability / (1 - c.joint_probability)))
    assert np.allclose(eo, np.log(c.edge_probability / (1 - c.edge_probability)))


@pytest.mark.parametrize("make", [four_bar, watt_six_bar, stephenson_six_bar])
def test_the_truth_ranks_first(make):
    for seed in range(3):
        c, truth = calibrated(make(), np.random.default_rng(seed))
        res = optimize(c, EXACT, seed=0)
        assert candidate_edges(res.solutions[0]) == truth
        assert res.engine == "exact" and len(res.runs) == 1


def test_a_six_bar_is_not_the_four_bar_inside_it():
    # the two joints outside the inner four-bar are weak (p = 0.35, as a proposal at the margin
    # is once calibrated); their edges are confident: the six-bar still wins
    lk = watt_six_bar()
    c, truth = calibrated(lk, np.random.default_rng(3), false_joints=1)
    jp = c.joint_probability.copy()
    degree = np.bincount(np.asarray(sorted(truth)).ravel(), minlength=c.num_joints)
    weak = [j for j in range(c.num_joints) if degree[j] == 2][:2]
    jp[weak] = 0.35
    c = Candidates(c.joints, c.joint_confidence, c.edges, c.edge_confidence, jp, c.edge_probability)
    assert candidate_edges(optimize(c, EXACT).solutions[0]) == truth


def test_a_drawn_frame_link_is_the_frame_body():
    lk = four_bar()  # pivots 0 and 3
    c, truth = calibrated(lk, np.random.default_rng(1), frame=(0, 3))
    res = exact_optimize(c, EXACT)
    top = res.solutions[0]
    assert candidate_edges(top) == truth and len(truth) == 4
    # the frame's two joints are the ground pivots; the animation moves the real crank
    frame_joints = {top.candidate_joints[g] for g in top.linkage.ground}
    assert len(top.linkage.ground) == 2 and frame_joints == _pivots(c, lk)
    assert top.linkage.mobility() == 1


def _pivots(c, lk):
    # candidate indices of the label's ground pivots (candidates keep the label's positions)
    return {int(np.argmin(np.linalg.norm(c.joints - lk.joints[g], axis=1))) for g in lk.ground}


def test_answers_are_distinct_and_best_first():
    c, _ = calibrated(stephenson_six_bar(), np.random.default_rng(2), false_joints=3)
    res = exact_optimize(c, EXACT)
    scores = res.extra["log_posterior"]
    assert len(res.solutions) == 5 and scores == sorted(scores, reverse=True)
    assert len({candidate_edges(s) for s in res.solutions}) == 5
    assert all(s.feasible and s.linkage.mobility() == 1 for s in res.solutions)


def brute_force(search: ExactSearch, k: int):
    """Every body set (each body in as moving or frame, or out) through the search's own leaf
    test, with no pruning: the k best valid hypotheses."""
    search._found, search._k, search._kth, search._floor = {}, 10**9, -np.inf, -np.inf
    B = len(search.bodies)
    for r in range(B + 1):
        for chosen in itertools.combinations(range(B), r):
            used, ok = 0, True
            for b in chosen:
                ok &= not used & search.mask[b]
                used |= search.mask[b]
            for b in chosen:  # no triangle across bodies
                ok &= not any(used & t == t for t in search.triangles[b])
            if not ok:
                continue
            for frame in (None,) + chosen:
                if any(search.frame_only[b] for b in chosen if b != frame):
                    continue  # a link drawn as the frame is drawn is the frame or out
                counts = [0] * search.n
                for b in chosen:
                    if search.bodies[b] != (search.bodies[frame] if frame is not None else None):
                        for j in search.bodies[b]:
                            counts[j] += 1
                joints = {j for b in chosen for j in search.bodies[b]}
                score = sum(search.joint_odds[j] for j in joints) + sum(
                    search.evidence[b] - (search.frame_prior if b == frame else search.body_prior) for b in chosen)
                # the conditional score's pairs of two used joints (zero under the marginal score)
                score += sum(cost for (i, j), cost in zip(search.candidates.edges.tolist(), search.pair_cost)
                             if i in joints and j in joints)
                moving = len(chosen) - (frame is not None)
                fbody = search.bodies[frame] if frame is not None else None
                search._leaf(used, score, counts, moving, fbody, list(chosen))
    return sorted(search._found.values(), key=lambda h: -h.log_posterior)[:k]


def random_candidates(lk, rng, false_joints):
    """Label-made candidates of ``lk`` with probabilities drawn at random in [0.05, 0.95]."""
    c, _ = noisy_candidates(lk, rng, false_joints=false_joints)
    return Candidates(c.joints, c.joint_confidence, c.edges, c.edge_confidence,
                      rng.uniform(0.05, 0.95, c.num_joints), rng.uniform(0.05, 0.95, len(c.edges)))


def assert_terms_sum_to_the_score(search: ExactSearch, hyps) -> None:
    """Each answer's score parts (ExactSearch.terms), weighed as the score weighs them, are its
    log posterior (what the exact engine's extra["terms"] hands a re-ranking)."""
    w = search.weights()
    for h in hyps:
        terms = search.terms(h)
        assert sum(w[k] * terms[k] for k in TERMS) == pytest.approx(h.log_posterior, abs=1e-9)


def assert_brute_force_agrees(c, **options):
    """The search's five best on ``c`` are brute force's, scores and edge sets; returns them."""
    search = ExactSearch(c, **options)
    fast = search.solve(5)
    assert_terms_sum_to_the_score(search, fast)
    slow = brute_force(ExactSearch(c, **options), 5)
    assert [h.log_posterior for h in fast] == pytest.approx([h.log_posterior for h in slow])
    assert [h.edge_present.tolist() for h in fast] == [h.edge_present.tolist() for h in slow]
    return fast


@pytest.mark.parametrize("seed", range(4))
def test_branch_and_bound_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    lk = [four_bar, watt_six_bar][seed % 2]()
    c, _ = noisy_candidates(lk, rng, false_joints=1 + seed % 2)
    c = Candidates(c.joints, c.joint_confidence, c.edges, c.edge_confidence,
                   np.clip(rng.uniform(0.05, 0.95, c.num_joints), 0.05, 0.95),
                   np.clip(rng.uniform(0.05, 0.95, len(c.edges)), 0.05, 0.95))
    assert_brute_force_agrees(c)


@pytest.mark.parametrize("seed", range(3))
def test_branch_and_bound_equals_brute_force_with_drawn_frame_links(seed):
    rng = np.random.default_rng(10 + seed)
    c, _ = noisy_candidates([four_bar, watt_six_bar][seed % 2](), rng, false_joints=1)
    c = Candidates(c.joints, c.joint_confidence, c.edges, c.edge_confidence,
                   rng.uniform(0.05, 0.95, c.num_joints), rng.uniform(0.05, 0.95, len(c.edges)),
                   rng.random(len(c.edges)) < 0.3)
    assert_brute_force_agrees(c)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("support", [False, True])
def test_branch_and_bound_equals_brute_force_with_edges_given_their_joints(seed, support):
    rng = np.random.default_rng(20 + seed)
    c = random_candidates([four_bar, watt_six_bar][seed % 2](), rng, 1 + seed % 2)
    q = rng.uniform(0.05, 0.95, len(c.edges))
    r = rng.uniform(-2.0, 3.0, len(c.edges)) if support else np.zeros(len(c.edges))
    fast = assert_brute_force_agrees(c, pair_given_joints=q, pair_support=r if support else None)
    # the score: used joints' log-odds, log q of each edge in a body, log(1 - q) of each
    # candidate edge between two used joints left out, the priors; with each pair's support r
    # (optimizer.pair_support) log q + r in a body and min(0, log(1 - q) + r) left out
    jo, _ = candidate_log_odds(c)
    for h in fast:
        used = np.zeros(c.num_joints, bool)
        used[[j for body in h.bodies for j in body]] = True
        both = used[c.edges[:, 0]] & used[c.edges[:, 1]]
        moving = sum(body != h.frame for body in h.bodies)
        left = np.log1p(-q) + r
        left = np.minimum(0.0, left) if support else left
        expected = (jo[used].sum() + (np.log(q) + r)[h.edge_present].sum() + left[both & ~h.edge_present].sum()
                    - 1.5 * moving)
        assert h.log_posterior == pytest.approx(expected)


def test_confident_pairs_keep_a_weakly_seen_joint():
    # a Watt six-bar whose two joints outside the inner four-bar are weak (p 0.35): scored by
    # its edges given their joints, each edge in a body costs log q, so the six-bar's two bodies
    # more (3 nats) and the weak joints sink it and the four-bar inside wins; with each pair's
    # evidence that both its joints are true (optimizer.pair_support) the six-bar comes first
    lk = watt_six_bar()
    c, truth = calibrated(lk, np.random.default_rng(3), false_joints=1)
    jp = c.joint_probability.copy()
    degree = np.bincount(np.asarray(sorted(truth)).ravel(), minlength=c.num_joints)
    jp[[j for j in range(c.num_joints) if degree[j] == 2][:2]] = 0.35
    true_edge = np.array([tuple(e) in truth for e in c.edges.tolist()])
    q = np.where(true_edge, 0.9, 0.2)
    support = np.where(true_edge, 1.5, -1.0)
    base = Candidates(c.joints, c.joint_confidence, c.edges, c.edge_confidence, jp, c.edge_probability, None, q)
    conditional = OptimizerConfig(engine="exact", edge_evidence="conditional", pair_support=2.0)
    top = exact_optimize(base, conditional).solutions[0]
    assert candidate_edges(top) != truth and top.linkage.num_joints < lk.num_joints
    supported = Candidates(c.joints, c.joint_confidence, c.edges, c.edge_confidence, jp, c.edge_probability, None, q,
                           edge_support=support)
    assert candidate_edges(exact_optimize(supported, conditional).solutions[0]) == truth
    # the marginal score reads no support
    assert candidate_edges(exact_optimize(supported, EXACT).solutions[0]) == candidate_edges(
        exact_optimize(base, EXACT).solutions[0])


@pytest.mark.parametrize("seed", range(4))
def test_branch_and_bound_equals_brute_force_with_ground_evidence(seed):
    rng = np.random.default_rng(40 + seed)
    c = random_candidates([four_bar, watt_six_bar][seed % 2](), rng, 1 + seed % 2)
    pg = rng.uniform(0.02, 0.98, c.num_joints)
    q = rng.uniform(0.05, 0.95, len(c.edges)) if seed >= 2 else None  # with the conditional score too
    fast = assert_brute_force_agrees(c, pair_given_joints=q, ground_probability=pg)
    # each answer's pivots are its qualifying set of the most ground evidence, and it is scored
    plain = {tuple(h.edge_present.tolist()): h for h in ExactSearch(c, pair_given_joints=q).solve(40)}
    logit = np.log(pg) - np.log1p(-pg)
    for h in fast:
        base = plain[tuple(h.edge_present.tolist())]
        assert h.log_posterior == pytest.approx(base.log_posterior + logit[list(h.ground)].sum())
        assert logit[list(h.ground)].sum() >= logit[list(base.ground)].sum() - 1e-9


def test_a_dyad_grounded_where_no_ground_symbol_is_drawn_loses():
    # a four-bar (pivots 0 and 3) and a dyad of two false joints hung on its coupler pin 2, the
    # free end 4 grounded: confident enough to win on the joints and edges alone (+1.5 nats);
    # no ground symbol is drawn at 4 (p 0.05) and both true pivots have one (p 0.9)
    lk = four_bar()
    joints = np.vstack([lk.joints, [[10, 70], [30, 50]]])
    edges = [(0, 1), (1, 2), (2, 3), (2, 5), (4, 5)]
    jp = np.array([0.9, 0.9, 0.9, 0.9, 0.7, 0.7])
    ep = np.array([0.9, 0.9, 0.9, 0.8, 0.8])
    c = Candidates(joints, jp, edges, ep, jp, ep)
    assert candidate_edges(exact_optimize(c, EXACT).solutions[0]) == frozenset(edges)
    pg = np.array([0.9, 0.1, 0.1, 0.9, 0.05, 0.1])
    grounded = exact_optimize(Candidates(joints, jp, edges, ep, jp, ep, ground_probability=pg), EXACT)
    top = grounded.solutions[0]
    assert candidate_edges(top) == frozenset(edges[:3]) and sorted(top.linkage.ground) == [0, 3]
    # optimizer.ground_evidence: false leaves the term out
    off = OptimizerConfig(engine="exact", ground_evidence=False)
    with_symbols = Candidates(joints, jp, edges, ep, jp, ep, ground_probability=pg)
    assert candidate_edges(exact_optimize(with_symbols, off).solutions[0]) == frozenset(edges)


def test_edges_given_their_joints_keep_a_drawn_frame_line():
    # a four-bar's frame line between its two pivots is drawn, and the pair detector, reading
    # the two pivots' doubt into it too, puts it at p 0.45: the marginal score leaves it out;
    # given both pivots (which every answer uses) it is likely (q 0.8), and an answer without
    # it must explain that ink
    lk = four_bar()  # pivots 0 and 3; links (0, 1), (1, 2), (2, 3)
    edges = [(0, 1), (0, 3), (1, 2), (2, 3)]
    p, q = np.array([0.9, 0.45, 0.9, 0.9]), np.array([0.95, 0.8, 0.95, 0.95])
    jp = np.full(4, 0.9)
    c = Candidates(lk.joints, jp, edges, p, jp, p)
    marginal = ExactSearch(c).solve(1)[0]
    conditional = ExactSearch(c, pair_given_joints=q).solve(1)[0]
    assert marginal.edge_present.tolist() == [True, False, True, True]
    assert conditional.edge_present.tolist() == [True, True, True, True]
    assert conditional.frame == (0, 3) and sorted(conditional.ground) == [0, 3]
    # the engine takes the candidates' own conditional probabilities (pipeline.with_given_joints)
    given = Candidates(lk.joints, jp, edges, p, jp, p, None, q)
    conditional_config = OptimizerConfig(engine="exact", edge_evidence="conditional")
    assert candidate_edges(exact_optimize(given, conditional_config).solutions[0]) == frozenset(edges)
    for marginal_case in ((c, conditional_config), (given, EXACT)):  # no q, or the marginal score asked for
        assert candidate_edges(exact_optimize(*marginal_case).solutions[0]) == frozenset(edges) - {(0, 3)}


def test_a_link_drawn_as_the_frame_is_never_a_moving_link():
    # a four-bar whose rocker (2, 3) is weak: without the drawing's word the most probable
    # mechanism is the chain 3-0-1-2 with the frame link (0, 3) taken for its crank
    lk = four_bar()  # pivots 0 and 3; links (0, 1), (1, 2), (2, 3)
    edges = [(0, 1), (0, 3), (1, 2), (2, 3)]
    p = np.array([0.9, 0.9, 0.9, 0.45])
    jp = np.full(4, 0.9)
    plain = Candidates(lk.joints, jp, edges, p, jp, p)
    assert candidate_edges(exact_optimize(plain, EXACT).solutions[0]) == frozenset({(0, 1), (0, 3), (1, 2)})
    drawn = Candidates(lk.joints, jp, edges, p, jp, p, np.array([False, True, False, False]))
    res = exact_optimize(drawn, EXACT)
    top = res.solutions[0]
    assert candidate_edges(top) == frozenset(edges)
    assert {top.candidate_joints[g] for g in top.linkage.ground} == {0, 3}
    for s in res.solutions:  # wherever (0, 3) is taken, it is the frame
        if (0, 3) in candidate_edges(s):
            assert {0, 3} <= {s.candidate_joints[g] for g in s.linkage.ground}
    assert drawn.subset([0, 3, 2]).edge_frame.tolist() == [True, False]


def test_without_a_valid_mechanism_the_answer_is_the_evidence():
    # a bare chain of two links and a weak third: no 1-DOF mechanism of three moving bodies
    # exists; the one answer is what the detectors saw (the likely edges), marked infeasible
    p = np.array([0.9, 0.9, 0.9])
    c = Candidates([[0, 0], [100, 0], [200, 0]], [1, 1, 1], [(0, 1), (0, 2), (1, 2)], [1, 0.1, 1],
                   p, np.array([0.9, 0.2, 0.8]))
    res = optimize(c, EXACT)
    assert len(res.solutions) == 1 and not res.solutions[0].feasible
    assert candidate_edges(res.solutions[0]) == {(0, 1), (1, 2)}
    assert res.extra["log_posterior"] == [] and not res.extra["exhausted"]


def test_a_spent_budget_hands_over_to_nsga2(monkeypatch):
    from linknet.structure import exact

    c, truth = calibrated(watt_six_bar(), np.random.default_rng(0))
    monkeypatch.setattr(exact, "MAX_NODES", 3)  # spent before any leaf
    small = OptimizerConfig(engine="exact", population_factor=40, generations=12, runs=2)
    res = optimize(c, small, seed=4)
    assert res.extra["exhausted"] and res.extra["fallback"] == "fast"
    nsga = optimize(c, OptimizerConfig(engine="fast", population_factor=40, generations=12, runs=2), seed=4)
    assert [candidate_edges(s) for s in res.solutions] == [candidate_edges(s) for s in nsga.solutions]


def test_a_spent_budget_searches_the_most_probable_joints_first(monkeypatch):
    # five doubtful false joints make the full search spend its budget before any mechanism;
    # on the most probable joints alone (the eight: the seven true ones and one false) it finds
    # the truth, without NSGA-II
    from linknet.structure import exact

    c, truth = calibrated(watt_six_bar(), np.random.default_rng(0), false_joints=5, false_p=0.45)
    monkeypatch.setattr(exact, "MAX_NODES", 300)
    res = exact_optimize(c, EXACT)
    assert res.extra["exhausted"] and res.extra["fallback"] == "strongest"
    assert candidate_edges(res.solutions[0]) == truth
    assert res.extra["log_posterior"] == sorted(res.extra["log_posterior"], reverse=True)
    assert len(res.extra["log_posterior"]) == len(res.solutions)


def _random_held(search: ExactSearch, rng) -> Held:
    """Corrections of a user: a joint or two kept, an edge kept, a pivot marked, one unmarked."""
    n, edges = search.n, [tuple(int(v) for v in e) for e in search.candidates.edges.tolist()]
    joints = rng.choice(n, size=2, replace=False)
    return Held(joints=frozenset({int(joints[0])}), edges=frozenset({edges[int(rng.integers(len(edges)))]}),
                ground=frozenset({int(joints[1])}) if rng.random() < 0.5 else frozenset(),
                not_ground=frozenset({int(rng.integers(n))}) - {int(joints[1])})


def _honours(hyp, search: ExactSearch, held: Held) -> bool:
    edges = {tuple(int(v) for v in search.candidates.edges[e]) for e in np.flatnonzero(hyp.edge_present)}
    used = {j for e in edges for j in e}
    return (held.edges <= edges and held.joints <= used and held.ground <= set(hyp.ground)
            and not held.not_ground & set(hyp.ground))


@pytest.mark.parametrize("seed", range(6))
def test_held_corrections_are_honoured_exactly(seed):
    # the branch and bound with a user's corrections held finds what brute force over every body
    # set finds among the hypotheses that honour them, and every answer honours them
    rng = np.random.default_rng(10 + seed)
    lk = [four_bar, watt_six_bar][seed % 2]()
    c, _ = noisy_candidates(lk, rng, false_joints=1 + seed % 2)
    c = Candidates(c.joints, c.joint_confidence, c.edges, c.edge_confidence,
                   np.clip(rng.uniform(0.05, 0.95, c.num_joints), 0.05, 0.95),
                   np.clip(rng.uniform(0.05, 0.95, len(c.edges)), 0.05, 0.95))
    held = _random_held(ExactSearch(c), rng)
    fast = ExactSearch(c, held=held).solve(5)
    slow = brute_force(ExactSearch(c, held=held), 5)
    assert [h.log_posterior for h in fast] == pytest.approx([h.log_posterior for h in slow])
    assert [h.edge_present.tolist() for h in fast] == [h.edge_present.tolist() for h in slow]
    search = ExactSearch(c, held=held)
    assert all(_honours(h, search, held) for h in fast)


def test_held_corrections_move_the_answer():
    # the truth ranks first; holding a false edge in (or a true pivot off the ground) gives
    # answers that all take it (keep it off), and an impossible correction the evidence answer
    c, truth = calibrated(four_bar(), np.random.default_rng(0), false_joints=2)
    free = exact_optimize(c, EXACT)
    assert candidate_edges(free.solutions[0]) == truth
    false_edge = next(tuple(int(v) for v in e) for e in c.edges.tolist() if tuple(e) not in truth)
    res = exact_optimize(c, EXACT, held=Held(edges=frozenset({false_edge})))
    assert res.solutions and all(false_edge in candidate_edges(s) for s in res.solutions)
    pivot = next(iter(_pivots(c, four_bar())))
    res = exact_optimize(c, EXACT, held=Held(not_ground=frozenset({pivot})))
    for s in res.solutions:
        assert pivot not in {s.candidate_joints[g] for g in s.linkage.ground}
    # a joint no candidate edge touches cannot be used: the one answer is infeasible evidence
    lonely = Candidates(np.r_[c.joints, [[999.0, 999.0]]], np.r_[c.joint_confidence, 1.0], c.edges,
                        c.edge_confidence, np.r_[c.joint_probability, 0.9], c.edge_probability)
    res = exact_optimize(lonely, EXACT, held=Held(joints=frozenset({c.num_joints})))
    assert len(res.solutions) == 1 and not res.solutions[0].feasible
    assert "fallback" not in res.extra


def test_a_spent_budget_keeps_only_nsga2_answers_that_honour_the_corrections(monkeypatch):
    from linknet.structure import exact

    c, truth = calibrated(watt_six_bar(), np.random.default_rng(0))
    monkeypatch.setattr(exact, "MAX_NODES", 3)
    small = OptimizerConfig(engine="exact", population_factor=40, generations=12, runs=2)
    free = optimize(c, small, seed=4)
    edge = sorted(candidate_edges(free.solutions[1]) - candidate_edges(free.solutions[0]))[0]
    res = exact_optimize(c, small, seed=4, held=Held(edges=frozenset({edge})))
    assert res.extra["fallback"] == "fast" and res.solutions
    assert all(edge in candidate_edges(s) for s in res.solutions)


def test_a_spent_budget_searches_near_the_answers_being_corrected(monkeypatch):
    # the full search runs out before it is done; restricted to the joints of the answers a user
    # corrects (here the true ones) the exact search finds the truth, which ranks first
    from linknet.structure import exact

    c, truth = calibrated(watt_six_bar(), np.random.default_rng(0), false_joints=3)
    monkeypatch.setattr(exact, "MAX_NODES", 1000)
    near = {v for e in truth for v in e}
    res = exact_optimize(c, EXACT, held=Held(), near=near)
    assert res.extra["exhausted"] and res.extra["near"] >= 1 and "fallback" not in res.extra
    assert candidate_edges(res.solutions[0]) == truth
    assert res.extra["log_posterior"] == sorted(res.extra["log_posterior"], reverse=True)


def test_the_evaluation_records_the_answers_log_posteriors():
    from linknet.evaluation.metrics import Truth
    from linknet.evaluation.protocol import optimization_record

    lk = four_bar()
    c, _ = calibrated(lk, np.random.default_rng(0))
    res = exact_optimize(c, EXACT)
    record = optimization_record(c, res, Truth(lk), 20.0)
    scores = record["log_posterior"]
    assert record["merged_rank"] == 1 and len(scores) == len(res.solutions) == record["num_solutions"]
    assert scores == sorted(scores, reverse=True) and scores[0] == round(res.extra["log_posterior"][0], 4)
    nsga = optimize(c, OptimizerConfig(runs=1, generations=5), seed=0)
    assert "log_posterior" not in optimization_record(c, nsga, Truth(lk), 20.0)  # no such score


def test_the_score_s_own_weights_rerank_as_the_score_ranks():
    c = random_candidates(watt_six_bar(), np.random.default_rng(3), false_joints=2)
    plain = exact_optimize(c, EXACT)
    same = exact_optimize(c, replace(EXACT, rerank=score_weights(EXACT.body_prior, EXACT.frame_prior, None),
                                     rerank_pool=20))
    assert [candidate_edges(s) for s in same.solutions] == [candidate_edges(s) for s in plain.solutions]
    assert same.extra["rerank"] == pytest.approx(plain.extra["log_posterior"])
    assert same.extra["log_posterior"] == plain.extra["log_posterior"]


def test_a_reranking_orders_the_pool_by_its_weights():
    c = random_candidates(watt_six_bar(), np.random.default_rng(4), false_joints=2)
    pool = exact_optimize(c, replace(EXACT, k_best=30))
    most = max(t["moving"] for t in pool.extra["terms"])
    res = exact_optimize(c, replace(EXACT, rerank={"moving": 1.0}, rerank_pool=30))  # more bodies first
    keys = [candidate_edges(s) for s in pool.solutions]
    first = next(k for k, t in zip(keys, pool.extra["terms"]) if t["moving"] == most)  # ties: the score's order
    assert len(res.solutions) == 5 and candidate_edges(res.solutions[0]) == first
    assert res.extra["rerank"] == sorted(res.extra["rerank"], reverse=True)
    assert [t["moving"] for t in res.extra["terms"]] == res.extra["rerank"]
    assert all(candidate_edges(s) in keys for s in res.solutions)
    assert pool.extra["terms"][0]["moving"] < most  # the order did change


def _with_coupler_point(lk, rng, false_joints: int | None = 1):
    """Candidates of ``lk`` with probabilities drawn at random (``false_joints`` false ones;
    None: the true joints and edges alone), plus a coupler point: a joint off the middle of a
    link's pins, joined to both by candidate edges (a plate's third corner)."""
    if false_joints is None:
        edges = sorted(tuple(sorted(e)) for e in lk.edges)
        c = Candidates(lk.joints, np.ones(lk.num_joints), edges, np.ones(len(edges)),
                       rng.uniform(0.3, 0.95, lk.num_joints), rng.uniform(0.3, 0.95, len(edges)))
    else:
        c = random_candidates(lk, rng, false_joints)
    a, b = (int(v) for v in c.edges[-1])
    point = (c.joints[a] + c.joints[b]) / 2 + [3.0, 8.0]
    p = c.num_joints
    edges = sorted([tuple(e) for e in c.edges.tolist()] + [(a, p), (b, p)])
    old = {tuple(e): k for k, e in enumerate(c.edges.tolist())}
    ep = np.array([c.edge_probability[old[e]] if e in old else rng.uniform(0.6, 0.95) for e in edges])
    jp = np.append(c.joint_probability, rng.uniform(0.6, 0.95))
    return Candidates(np.vstack([c.joints, point]), jp, edges, ep, jp, ep)


@pytest.mark.parametrize("seed", range(6))
def test_branch_and_bound_equals_brute_force_with_tracers(seed):
    # a free end of a plate may be a tracer for the prior's nats instead of a ground pivot:
    # the bound and the zero-DOF pruning stay exact (brute force agrees; of equal scores either
    # order), with every kind of evidence
    rng = np.random.default_rng(60 + seed)
    lk, false_joints = [(four_bar(), 1), (watt_six_bar(), None), (stephenson_six_bar(), None)][seed % 3]
    c = _with_coupler_point(lk, rng, false_joints)
    q = rng.uniform(0.05, 0.95, len(c.edges)) if seed >= 3 else None
    pg = rng.uniform(0.02, 0.98, c.num_joints) if seed >= 3 else None
    for prior in (0.5, 2.0):
        options = dict(tracer_prior=prior, pair_given_joints=q, ground_probability=pg)
        search = ExactSearch(c, **options)
        fast = search.solve(5)
        assert_terms_sum_to_the_score(search, fast)
        slow = brute_force(ExactSearch(c, **options), 5)
        assert fast and [h.log_posterior for h in fast] == pytest.approx([h.log_posterior for h in slow])
        assert (sorted((round(h.log_posterior, 6), h.edge_present.tolist()) for h in fast)
                == sorted((round(h.log_posterior, 6), h.edge_present.tolist()) for h in slow))
    with pytest.raises(ValueError, match="tracer prior"):
        ExactSearch(c, tracer_prior=-1.0)


def test_a_coupler_point_drawn_like_a_pin_is_a_tracer_not_a_pivot():
    # a four-bar (pivots 0 and 3) whose coupler 1-2 carries a coupler point 4 drawn like a pin:
    # seen as confidently as the pins, with confident edges to both coupler pins. A pin must
    # join two bodies, so without tracers the search can only ground it (or leave it out); as a
    # tracer of the coupler plate it is explained, and the answer is the four-bar alone
    joints = [[-30, 0], [-20, 25], [25, 30], [30, 0], [5, 60]]
    edges = [(0, 1), (1, 2), (1, 4), (2, 3), (2, 4)]
    jp = np.array([0.9, 0.9, 0.9, 0.9, 0.97])
    ep = np.array([0.95, 0.95, 0.97, 0.95, 0.97])
    c = Candidates(joints, jp, edges, ep, jp, ep)
    four_bar_edges = frozenset({(0, 1), (1, 2), (2, 3)})
    plain = optimize(c, EXACT, seed=0)
    assert candidate_edges(plain.solutions[0]) != four_bar_edges  # the point is used as a pin
    res = optimize(c, OptimizerConfig(engine="exact", tracer_prior=3.0), seed=0)
    top = res.solutions[0]
    assert candidate_edges(top) == four_bar_edges and 4 not in top.candidate_joints
    assert sorted(top.candidate_joints[g] for g in top.linkage.ground) == [0, 3]
    # the answer holds it as an extra point of the coupler's body, in the JSON too
    assert top.extra_points.tolist() == [[5.0, 60.0]]
    coupler = top.linkage.bodies[top.extra_point_bodies[0]]
    assert {top.candidate_joints[v] for v in coupler} == {1, 2}
    data = top.to_json(1)
    assert data["extra_points"] == [[5.0, 60.0]] and data["extra_point_bodies"] == list(top.extra_point_bodies)
    back = Solution.from_json(data)
    assert back.extra_points.tolist() == [[5.0, 60.0]] and back.extra_point_bodies == top.extra_point_bodies
    assert "extra_points" not in plain.solutions[0].to_json(1)
    # it scores the point's evidence less the prior's 3 nats
    assert res.extra["log_posterior"][0] == pytest.approx(
        sum(np.log(p / (1 - p)) for p in jp) + sum(np.log(p / (1 - p)) for p in ep) - 3 * 1.5 - 3.0)
