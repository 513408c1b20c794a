import dataclasses
import itertools

import numpy as np
import pytest
from test_constraints import MECHANISMS, four_bar

from bench.bench_optimize import above_average_evidence, evidence_of, noisy_candidates

from linknet.candidates import OBJECTIVE_NAMES, Candidates
from linknet.config import OptimizerConfig
from linknet.mechanics.generator import FAMILIES, random_mechanism
from linknet.mechanics.linkage import Linkage
from linknet.structure.constraints import graph_theoretic_constraints
from linknet.structure.optimize import (
    EMPTY_OBJECTIVES,
    ENGINES,
    GROUND_RULES,
    ORDERING_RULES,
    NSGA2Parameters,
    StructureProblem,
    candidate_edges,
    distinct_solutions,
    edge_gene,
    genotype_length,
    drawn_frame,
    infer_ground,
    front_evidence,
    hypothesis_log_likelihood,
    hypothesis_log_posterior,
    normalised_confidence,
    optimize,
    order_by_keys,
    order_solutions,
    rank_and_crowding,
    run_fast_nsga2,
    run_fast_nsga2_batch,
    run_seeds,
    solution_rank,
    tournament_winners,
    unique_rows,
)

SMALL = OptimizerConfig(population_factor=40, generations=12, runs=2)


def genes_for(problem, joints, edges):
    g = np.zeros(problem.n_var, bool)
    g[list(joints)] = True
    e = np.asarray(edges)
    g[edge_gene(problem.num_joints, e[:, 0], e[:, 1])] = True
    return g


def clean_four_bar():
    lk = four_bar()
    extra = [[lk.joints[:, 0].mean(), lk.joints[:, 1].min() - 80.0]]
    joints = np.concatenate([lk.joints, extra])
    edges = [(0, 1), (1, 2), (2, 3), (0, 2), (3, 4)]
    return Candidates(joints, [1.0, 0.9, 0.95, 1.0, 0.1], edges, [1.0, 0.9, 0.8, 0.2, 0.1])


def test_genotype_layout_is_figure_9():
    assert genotype_length(4) == 4 + 6
    pairs = list(itertools.combinations(range(4), 2))
    assert [int(edge_gene(4, i, j)) for i, j in pairs] == list(range(4, 10))


def test_normalisation_rule():
    assert normalised_confidence([2.0, 1.0, -3.0]).tolist() == [1.0, 0.5, 0.0]
    assert normalised_confidence([-1.0, -2.0]).tolist() == [1.0, 1.0]


def test_masking_counts_edges_with_both_joints_and_joints_with_an_edge():
    c = clean_four_bar()
    p = StructureProblem(c)
    g = genes_for(p, [0, 1, 2, 4], [(0, 1), (1, 2), (2, 3), (3, 4)])
    ph = p.phenotype(g[None])
    # edges 2-3 and 3-4 need joint 3, which is off; joint 4 is on but has no counted edge
    assert ph.edge_present[0].tolist() == [True, True, False, False, False]
    assert ph.joint_used[0].tolist() == [True, True, True, False, False]
    assert ph.joint_on[0].tolist() == [True, True, True, False, True]


def test_objectives_by_hand():
    c = clean_four_bar()
    p = StructureProblem(c)
    g = genes_for(p, [0, 1, 2, 3], [(0, 1), (1, 2), (2, 3)])
    f = p.evaluate(g[None])[0]
    assert f[0] == pytest.approx(-(1.0 + 0.9 + 0.95 + 1.0) / 4)
    assert f[1] == pytest.approx(-(1.0 + 0.9 + 0.8) / 3)
    assert f[2] == pytest.approx(0.1)
    assert f[3] == pytest.approx((0.2 + 0.1) / 2)
    assert f[4] == -1.0
    naive = StructureProblem(c, "naive", 20.0).evaluate(g[None])[0]
    assert naive[4] == -1.0


def test_empty_individual_is_worst_in_every_objective():
    p = StructureProblem(clean_four_bar())
    F = p.evaluate(np.zeros((1, p.n_var), bool))[0]
    assert F.tolist() == EMPTY_OBJECTIVES.tolist()
    rng = np.random.default_rng(0)
    others = p.evaluate(rng.random((200, p.n_var)) < 0.5)
    nonempty = others[~np.all(others == EMPTY_OBJECTIVES, axis=1)]
    assert np.all(nonempty <= F)


def test_scaling_confidences_changes_nothing():
    c = clean_four_bar()
    scaled = Candidates(c.joints, 7.0 * c.joint_confidence, c.edges, 3.0 * c.edge_confidence)
    a, b = optimize(c, SMALL, seed=3), optimize(scaled, SMALL, seed=3)
    assert [candidate_edges(s) for s in a.solutions] == [candidate_edges(s) for s in b.solutions]


def test_fast_engine_finds_clean_four_bar_first_and_is_reproducible():
    c = clean_four_bar()
    res = optimize(c, SMALL, seed=5)
    truth = [(0, 1), (1, 2), (2, 3)]
    assert solution_rank(res.solutions, truth) == 1
    assert all(solution_rank(r.solutions, truth) == 1 for r in res.runs)
    top = res.solutions[0]
    assert top.feasible and tuple(top.objectives) == OBJECTIVE_NAMES
    assert top.linkage.ground == (0, 3) and top.linkage.bodies == ((0, 1), (1, 2), (2, 3))
    assert [r.seed for r in res.runs] == list(run_seeds(5, 2))
    again = optimize(c, SMALL, seed=5)
    assert [candidate_edges(s) for s in again.solutions] == [candidate_edges(s) for s in res.solutions]
    assert top.to_json(1)["bodies"] == [[0, 1], [1, 2], [2, 3]]


def test_solutions_are_distinct_and_nondominated():
    rng = np.random.default_rng(2)
    c, _ = noisy_candidates(MECHANISMS["watt"](), rng)
    res = optimize(c, SMALL, seed=0)
    keys = [candidate_edges(s) for s in res.solutions]
    assert len(set(keys)) == len(keys) and all(keys)
    F = np.array([[-s.objectives["joint_likelihood"], -s.objectives["connection_likelihood"],
                   s.objectives["residual_joints"], s.objectives["residual_connections"],
                   -s.objectives["feasibility"]] for s in res.solutions])
    for a, b in itertools.permutations(range(len(F)), 2):
        assert not (np.all(F[a] <= F[b]) and np.any(F[a] < F[b]))
    feas = [s.feasible for s in res.solutions]
    assert feas == sorted(feas, reverse=True)  # feasibility first
    for s in res.solutions:
        ok = graph_theoretic_constraints(s.linkage.num_joints, s.linkage.edges)
        assert s.feasible == bool(ok.all())


def test_pymoo_engine_runs_the_same_problem():
    c = clean_four_bar()
    cfg = dataclasses.replace(SMALL, engine="pymoo", runs=1)
    res = optimize(c, cfg, seed=5)
    assert solution_rank(res.solutions, [(0, 1), (1, 2), (2, 3)]) == 1


def test_rank_and_crowding_matches_pymoo_survival():
    from pymoo.core.population import Population
    from pymoo.core.problem import Problem
    from pymoo.operators.survival.rank_and_crowding import RankAndCrowding

    rng = np.random.default_rng(0)
    F = np.round(rng.random((60, 3)), 1)
    surv, rank, crowd = rank_and_crowding(F, 60, rng)
    pop = RankAndCrowding().do(Problem(n_var=1, n_obj=3), Population.new(F=F), n_survive=60,
                               random_state=np.random.default_rng(0))
    ref = {tuple(np.round(x, 6)): (r, c) for x, r, c in
           zip(pop.get("F"), pop.get("rank"), pop.get("crowding"))}
    assert len(surv) == 60
    for i, r, cd in zip(surv, rank, crowd):
        want = ref[tuple(np.round(F[i], 6))]
        assert r == want[0] and cd == pytest.approx(want[1])


def test_tournament_prefers_low_rank_then_crowding():
    rank = np.array([1, 0, 0, 2])
    crowd = np.array([9.0, 1.0, np.inf, 5.0])
    rng = np.random.default_rng(0)
    win = tournament_winners(rank, crowd, np.array([[0, 1, 3], [1, 2, 0], [0, 3, 3]]), rng)
    assert win.tolist() == [1, 2, 0]


def test_unique_rows():
    rng = np.random.default_rng(0)
    A = rng.random((300, 70)) < 0.05
    first, inverse = unique_rows(A)
    want = np.unique(A, axis=0)
    assert len(first) == len(want)
    assert np.array_equal(A[first][inverse], A)


def test_ordering_puts_feasible_first_then_lowest_sum():
    F = np.array([[-0.9, -0.9, 0.1, 0.1, -0.75], [-0.5, -0.5, 0.4, 0.4, -1.0],
                  [-0.8, -0.8, 0.2, 0.2, -1.0]])
    assert order_solutions(F, "feasibility_then_sum").tolist() == [2, 1, 0]


def test_posterior_ordering_prefers_the_four_bar_to_one_with_a_hung_dyad():
    from linknet.structure.constraints import graph_theoretic_constraints as gtc

    lk = four_bar()
    # a dyad 2-4-5 hung on the coupler joint and a new pivot: still one DOF, still feasible
    joints = np.concatenate([lk.joints, [[lk.joints[2, 0] + 90.0, lk.joints[2, 1] + 40.0],
                                         [lk.joints[2, 0] + 150.0, lk.joints[3, 1]]]])
    truth = list(lk.edges)
    dyad = truth + [(2, 4), (4, 5)]
    assert gtc(6, dyad).all()
    c = Candidates(joints, [1.0, 0.9, 0.95, 1.0, 0.6, 0.65], dyad, [1.0, 0.9, 0.95, 0.6, 0.65])
    problem = StructureProblem(c)
    rows = [genes_for(problem, range(4), truth), genes_for(problem, range(6), dyad)]
    solutions = [distinct_solutions(problem, r[None], problem.evaluate(r[None]))[0] for r in rows]
    F = np.array([[-s.objectives[k] if k in ("joint_likelihood", "connection_likelihood", "feasibility")
                   else s.objectives[k] for k in OBJECTIVE_NAMES] for s in solutions])
    ev = evidence_of(c, solutions, body_prior=1.5)
    assert ev.bodies.tolist() == [3, 5]
    # independent evidence alone takes the dyad (its detections are above half the strongest)
    assert order_by_keys([F[:, 4], ~ev.groundable, -hypothesis_log_likelihood(ev)]).tolist() == [1, 0]
    assert order_solutions(F, "feasibility_groundable_then_posterior", ev).tolist() == [0, 1]


@pytest.mark.parametrize("name", sorted(MECHANISMS))
def test_ground_inference_on_textbook_mechanisms(name):
    lk = MECHANISMS[name]()
    got = infer_ground(lk.joints, lk.edges)
    if name == "jansen":  # the foot is a free end too: the rule cannot tell it from a pivot
        assert set(got) == {0, 7}
    else:
        assert set(got) == set(lk.ground)


def test_ground_inference_with_drawn_frame_link():
    lk = four_bar()
    edges = list(lk.edges) + [(0, 3)]
    assert set(infer_ground(lk.joints, edges)) == {0, 3}


def test_the_dashed_link_is_the_drawn_frame():
    # a four-bar drawn with its frame: every link passes as the frame, the lowest is taken
    joints = np.array([[100.0, 300.0], [140.0, 200.0], [300.0, 180.0], [320.0, 320.0]])
    edges = [(0, 1), (1, 2), (2, 3), (0, 3)]
    lk = Linkage(joints, edges, infer_ground(joints, edges))
    assert set(lk.ground) == {0, 3}
    moved = drawn_frame(lk, lambda i, j: {i, j} == {1, 2})  # the top link is drawn dashed
    assert set(moved.ground) == {1, 2} and moved.edges == lk.edges
    assert drawn_frame(lk, lambda i, j: {i, j} == {0, 3}) is lk  # the frame is the dashed one
    assert drawn_frame(lk, lambda i, j: False) is lk  # nothing dashed: the lowest stays
    assert drawn_frame(lk, lambda i, j: {i, j} in ({1, 2}, {2, 3})) is lk  # two dashed: no telling
    # a mechanism whose pivots are not joined by a drawn link keeps them
    open_chain = Linkage(joints, edges[:3], (0, 3))
    assert drawn_frame(open_chain, lambda i, j: {i, j} == {1, 2}) is open_chain


def test_noisy_candidates_hold_the_truth():
    rng = np.random.default_rng(4)
    lk = MECHANISMS["stephenson"]()
    c, idx = noisy_candidates(lk, rng, false_joints=4, false_edges=6)
    assert c.num_joints == lk.num_joints + 4
    assert np.allclose(c.joints[idx], lk.joints)
    cand = {tuple(e) for e in c.edges.tolist()}
    truth = {tuple(sorted((int(idx[i]), int(idx[j])))) for i, j in lk.edges}
    assert truth <= cand and len(cand) >= len(truth) + 6
    false = sorted(set(range(c.num_joints)) - set(idx.tolist()))
    assert all(np.any(c.edges == f) for f in false)
    assert np.all(c.joint_confidence > 0) and np.all(c.edge_confidence > 0)
    d = np.linalg.norm(c.joints[:, None] - c.joints[None], axis=-1)
    assert d[np.triu_indices(len(d), 1)].min() >= 20.0


def test_nothing_to_optimise():
    c = Candidates([[0.0, 0.0], [50.0, 0.0]], [1.0, 1.0])
    res = optimize(c, SMALL, seed=0)
    assert res.solutions == () and len(res.runs) == 2


def test_fast_run_evaluates_each_phenotype_once_per_batch():
    rng = np.random.default_rng(1)
    c, _ = noisy_candidates(MECHANISMS["four_bar"](), rng)
    p = StructureProblem(c)
    params = NSGA2Parameters(population=100, generations=5, tournament=2)
    X, F = run_fast_nsga2(p, params, seed=0)
    assert X.shape == (100, p.n_var) and F.shape == (100, 5)
    assert len(np.unique(X, axis=0)) == 100  # genotype duplicates eliminated
    assert p.evaluations == 500 and p.distinct_evaluations < p.evaluations


def test_mobility_search_finds_a_pivot_shared_by_two_bodies():
    # a four-bar 0-1-2-3 on pivots 0 and 3, and a dyad 1-4-3 hung on pivot 3: pivot 3 sits on
    # two moving bodies, so only pivot 0 is the free end of a chain
    pts = np.array([[0, 300], [40, 200], [200, 180], [240, 300], [150, 260]], float)
    edges = [(0, 1), (1, 2), (2, 3), (1, 4), (3, 4)]
    assert infer_ground(pts, edges, "single_clique") == ()
    assert set(infer_ground(pts, edges, "mobility_search")) == {0, 3}


@pytest.mark.parametrize("field,value", [("engine", "x"), ("ordering", "x"), ("ground", "x"),
                                         ("constraints", "x")])
def test_bad_config_is_a_user_error(field, value):
    from linknet.errors import LinknetError

    with pytest.raises(LinknetError, match=value):
        optimize(clean_four_bar(), dataclasses.replace(SMALL, **{field: value}))


def test_true_mechanisms_are_groundable_and_a_missing_plate_edge_is_not():
    from linknet.structure.optimize import groundable

    for name, make in MECHANISMS.items():
        lk = make()
        assert groundable(lk.num_joints, lk.bodies), name
    rng = np.random.default_rng(3)
    for family in FAMILIES:
        lk = random_mechanism(rng, family=family).linkage
        assert groundable(lk.num_joints, lk.bodies), family
    watt = MECHANISMS["watt"]()
    broken = Linkage(watt.joints, [e for e in watt.edges if e != (1, 4)], watt.ground)
    assert graph_theoretic_constraints(broken.num_joints, broken.edges).all()
    assert not groundable(broken.num_joints, broken.bodies)


def test_evidence_scores_and_their_reconstruction():
    c = clean_four_bar()
    res = optimize(c, SMALL, seed=1)
    p = StructureProblem(c)
    sols = res.runs[0].solutions
    ev = evidence_of(c, sols)
    again = front_evidence(p, ev.edge_present, 1.5)
    assert np.array_equal(ev.joint_used, again.joint_used)
    assert np.array_equal(ev.groundable, again.groundable)
    js, es = p.joint_score, p.edge_score
    r = 0
    used, present = ev.joint_used[r], ev.edge_present[r]
    want = (js[used] - js.mean()).sum() + (es[present] - es.mean()).sum()
    assert above_average_evidence(ev)[r] == pytest.approx(want)
    cj, ce = np.clip(js, 0.02, 0.98), np.clip(es, 0.02, 0.98)
    ll = (np.log(cj[used]).sum() + np.log(1 - cj[~used]).sum()
          + np.log(ce[present]).sum() + np.log(1 - ce[~present]).sum())
    const = np.log(1 - cj).sum() + np.log(1 - ce).sum()
    assert hypothesis_log_likelihood(ev)[r] == pytest.approx(ll - const)


@pytest.mark.parametrize("constraints", ["graph", "naive"])
def test_batched_runs_equal_the_runs_one_by_one(constraints):
    # The runs of a batch draw from their own generators in the order of a lone run and share
    # only the evaluation, so every run's final population, and the merged solutions, must be
    # exactly those of the looped reference.
    rng = np.random.default_rng(7)
    sets = [noisy_candidates(MECHANISMS[name](), rng)[0] for name in ("four_bar", "watt", "stephenson")]
    sets.append(clean_four_bar())
    cfg = dataclasses.replace(SMALL, constraints=constraints, runs=3)
    for c in sets:
        seeds = run_seeds(11, cfg.runs)
        params = NSGA2Parameters.from_config(cfg, c.num_joints)
        batch = run_fast_nsga2_batch(StructureProblem(c, constraints), params, seeds)
        for s, final in zip(seeds, batch):
            X, F = run_fast_nsga2(StructureProblem(c, constraints), params, s)
            assert np.array_equal(final.X, X) and np.array_equal(final.F, F)
        a = optimize(c, cfg, seed=11, batched=True)
        b = optimize(c, cfg, seed=11, batched=False)
        assert _described(a.solutions) == _described(b.solutions) and len(a.solutions) > 0
        for ra, rb in zip(a.runs, b.runs, strict=True):
            assert ra.seed == rb.seed and _described(ra.solutions) == _described(rb.solutions)
            assert (ra.evaluations, ra.distinct_evaluations) == (rb.evaluations, rb.distinct_evaluations)


def _described(solutions):
    return [(sorted(candidate_edges(s)), s.linkage.ground, s.feasible, s.objectives) for s in solutions]


def test_config_names_only_registered_methods():
    from linknet.config import config_from_dict
    from linknet.errors import LinknetError

    for key, registry in (("engine", ENGINES), ("ordering", ORDERING_RULES), ("ground", GROUND_RULES)):
        assert getattr(config_from_dict({"optimizer": {key: registry.names()[0]}}).optimizer, key) \
            == registry.names()[0]
        with pytest.raises(LinknetError, match=f"key 'optimizer.{key}'") as err:
            config_from_dict({"optimizer": {key: "nonesuch"}})
        assert "\n" not in str(err.value) and "nonesuch" in str(err.value)


def test_body_prior_reaches_the_ordering():
    # the default prior is the config's; a prior of 0 leaves the likelihood alone
    c = clean_four_bar()
    a = optimize(c, SMALL, seed=2)
    b = optimize(c, dataclasses.replace(SMALL, body_prior=1.5), seed=2)
    assert _described(a.solutions) == _described(b.solutions)  # SMALL keeps the default
    ev = front_evidence(StructureProblem(c), np.ones((1, len(c.edges)), bool), 0.0)
    assert hypothesis_log_posterior(ev).tolist() == hypothesis_log_likelihood(ev).tolist()


def test_front_crowding_is_pymoo_crowding_bit_for_bit():
    # all fronts at once must give exactly pymoo's per-front values: ties, duplicate rows,
    # constant objectives, signed zeros and fronts of one to three points included
    from pymoo.operators.survival.rank_and_crowding.metrics import get_crowding_function

    from linknet.structure.optimize import front_crowding

    cd = get_crowding_function("cd")
    rng = np.random.default_rng(0)
    for _ in range(200):
        sizes = rng.integers(1, 30, rng.integers(1, 10))
        fronts = []
        for size in sizes:
            G = rng.integers(0, 3, (size, 5)) * 0.5 if rng.random() < 0.5 else rng.random((size, 5))
            G = G[rng.integers(0, size, size)] if rng.random() < 0.3 else G
            G[:, rng.integers(5)] = -0.0 if rng.random() < 0.3 else G[:, 0]
            fronts.append(G)
        got = front_crowding(np.concatenate(fronts), np.repeat(np.arange(len(sizes)), sizes))
        want = np.concatenate([cd.do(G, n_remove=0) for G in fronts])
        assert got.tobytes() == want.tobytes()


def test_equal_rows_groups_as_unique_rows(monkeypatch):
    from linknet.structure import optimize as opt

    rng = np.random.default_rng(1)

    def partition(first, inverse):
        return sorted(tuple(np.flatnonzero(inverse == g)) for g in range(len(first)))

    for A in (rng.random((300, 40)) < 0.5, rng.random((300, 70)) < 0.97,
              np.round(rng.random((300, 5)), 1), np.where(rng.random((300, 5)) < 0.5, -0.0, 0.0)):
        A = A[rng.integers(0, len(A), len(A))]  # duplicate rows
        want = opt.unique_rows(A)
        for hash_words in (opt._ROW_HASH, np.zeros(5, np.uint64)):  # zeros: every row collides
            monkeypatch.setattr(opt, "_ROW_HASH", hash_words)
            first, inverse = opt.equal_rows(A)
            assert partition(first, inverse) == partition(*want)
            assert np.all(first == [np.flatnonzero(inverse == g)[0] for g in range(len(first))])
