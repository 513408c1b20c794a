import itertools

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from linknet.mechanics.linkage import Linkage
from linknet.structure.constraints import (
    CliqueTable,
    GraphConstraintEvaluator,
    NaiveConstraintEvaluator,
    clique_matrices,
    connected,
    graph_theoretic_constraints,
    naive_constraints,
    zero_dof_vector,
)


def _lk(points, edges, ground, scale=4.0, offset=(400.0, 300.0)):
    pts = np.asarray(points, np.float64) * [scale, -scale] + offset  # y up -> image y down
    return Linkage(pts, edges, ground)


def four_bar():
    # crank 0-1, coupler 1-2, rocker 2-3; ground pivots 0 and 3 (frame not drawn)
    return _lk([[-30, 0], [-20, 25], [25, 30], [30, 0]], [(0, 1), (1, 2), (2, 3)], [0, 3])


def watt_six_bar():
    # Watt chain: ternary links {0,1,4} and {0,3,6} joined at joint 0; frame = binary 5-6
    pts = [[0, 20], [-25, 30], [-30, 5], [-10, -5], [-40, 10], [-45, -15], [5, -15]]
    edges = [(0, 1), (0, 4), (1, 4), (0, 3), (0, 6), (3, 6), (1, 2), (2, 3), (4, 5)]
    return _lk(pts, edges, [5, 6])


def stephenson_six_bar():
    # Stephenson chain: ternary {0,1,2} and {3,4,5}; binaries 0-3, 1-6, 6-4; frame = binary 2-5
    pts = [[-20, 25], [0, 35], [-30, 0], [-5, 10], [20, 15], [25, -10], [15, 40]]
    edges = [(0, 1), (0, 2), (1, 2), (3, 4), (3, 5), (4, 5), (0, 3), (1, 6), (4, 6)]
    return _lk(pts, edges, [2, 5])


def stephenson_ternary_frame():
    # the same chain with ternary {0,1,2} as the frame: three ground pivots
    pts = [[-20, 0], [0, 0], [25, 0], [-10, 25], [15, 30], [30, 20], [5, 45]]
    edges = [(3, 4), (3, 5), (4, 5), (0, 3), (1, 6), (4, 6), (2, 5)]
    return _lk(pts, edges, [0, 1, 2])


def jansen_leg():
    # Theo Jansen's leg: O crank axle, A crank pin, B fixed pivot, P1 upper, P2 upper-left,
    # P3 lower, P4 lower-left, F foot (Jansen's "holy numbers", approximate assembled pose)
    o, a, b, p1, p2, p3, p4, f = range(8)
    pts = [[0, 0], [10, 11], [-38, -8], [-24, 31], [-72, 14], [-30, -46], [-68, -24], [-35, -90]]
    edges = [(o, a), (a, p1), (a, p3), (b, p1), (b, p2), (p1, p2), (b, p3), (p2, p4),
             (p3, p4), (p3, f), (p4, f)]
    return _lk(pts, edges, [o, b], scale=2.5)


MECHANISMS = {"four_bar": four_bar, "watt": watt_six_bar, "stephenson": stephenson_six_bar,
              "stephenson_ternary_frame": stephenson_ternary_frame, "jansen": jansen_leg}

# Figure 11a with the paper's 1-based joints 1..6 written 0..5
FIGURE_11A = [(0, 1), (1, 2), (1, 4), (2, 4), (1, 3), (3, 4), (4, 5)]
# Figure 11b: two binary links sharing a joint; 11c: a ternary and a binary link sharing a joint
FIGURE_11B = [(0, 1), (1, 2)]
FIGURE_11C = [(0, 1), (0, 2), (1, 2), (2, 3)]


def test_figure_11_matrices_equal_equations_a3_a4():
    m = clique_matrices(6, FIGURE_11A)
    assert m.C.tolist() == [[1, 0, 0, 0], [1, 1, 1, 0], [0, 1, 0, 0],
                            [0, 0, 1, 0], [0, 1, 1, 1], [0, 0, 0, 1]]
    assert m.A.tolist() == [[2, 1, 1, 0], [1, 3, 2, 1], [1, 2, 3, 1], [0, 1, 1, 2]]
    ok = graph_theoretic_constraints(6, FIGURE_11A)
    # four maximal cliques, connected, and A(2, 3) = 2 > 1 violates constraint 2 (joints 3 and 4
    # of one clique each also make it fail constraint 3, which the paper does not discuss)
    assert ok[[0, 1, 3]].tolist() == [True, False, True]


@pytest.mark.parametrize("edges", [FIGURE_11B, FIGURE_11C])
def test_figure_11bc_violate_only_zero_dof(edges):
    n = max(max(e) for e in edges) + 1
    assert zero_dof_vector(clique_matrices(n, edges)).max() > 1
    assert not graph_theoretic_constraints(n, edges)[2]


@pytest.mark.parametrize("name", sorted(MECHANISMS))
def test_textbook_mechanisms_satisfy_all_constraints(name):
    lk = MECHANISMS[name]()
    assert lk.mobility() == 1
    assert graph_theoretic_constraints(lk.num_joints, lk.edges).all()
    assert naive_constraints(lk.joints, np.ones(lk.num_joints, bool), lk.edges, 20.0).all()


def test_data_engine_mechanisms_satisfy_all_constraints():
    from linknet.mechanics.generator import FAMILIES, random_mechanism

    rng = np.random.default_rng(0)
    assert FAMILIES
    for k in range(3 * len(FAMILIES)):
        m = random_mechanism(rng, family=FAMILIES[k % len(FAMILIES)])
        lk = m.linkage
        assert graph_theoretic_constraints(lk.num_joints, lk.edges).all(), m.family
        assert naive_constraints(lk.joints, np.ones(lk.num_joints, bool), lk.edges, 20.0).all()


def test_naive_constraints_each_can_fail():
    lk = four_bar()
    on = np.ones(4, bool)
    assert naive_constraints(lk.joints, on, [(0, 1), (1, 2)], 20.0).tolist() == [False, False, False, True]
    assert not naive_constraints(lk.joints, on, lk.edges, 1e4)[3]
    # a triangle on the frame: 3 edges, 3 joints -> 3*3 - 2*3 > 0 (the naive count is fooled)
    tri = naive_constraints(lk.joints, np.array([1, 1, 1, 0], bool), [(0, 1), (1, 2), (0, 2)], 20.0)
    assert tri.tolist() == [True, True, True, True]
    assert not graph_theoretic_constraints(3, [(0, 1), (1, 2), (0, 2)]).all()


def _random_graph(draw_bits, n):
    pairs = list(itertools.combinations(range(n), 2))
    return [p for p, b in zip(pairs, draw_bits) if b]


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 9), st.lists(st.booleans(), min_size=36, max_size=36))
def test_clique_matrices_agree_with_networkx(n, bits):
    edges = _random_graph(bits, n)
    m = clique_matrices(n, edges)
    g = nx.Graph(edges)
    want = sorted(tuple(sorted(c)) for c in nx.find_cliques(g)) if edges else []
    assert list(m.cliques) == want
    sets = [set(c) for c in want]
    for a, b in itertools.product(range(len(sets)), repeat=2):
        assert m.A[a, b] == len(sets[a] & sets[b])
    for i, k in itertools.product(range(n), repeat=2):
        assert m.B[i, k] == sum(i in s and k in s for s in sets)


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 8), st.lists(st.booleans(), min_size=28, max_size=28),
       st.lists(st.lists(st.booleans(), min_size=28, max_size=28), min_size=1, max_size=8))
def test_batched_graph_constraints_equal_reference(n, cand_bits, pop_bits):
    cand = _random_graph(cand_bits, n)
    if not cand:
        return
    cand = np.asarray(cand)
    ev = GraphConstraintEvaluator(n, cand)
    present = np.array([b[:len(cand)] for b in pop_bits], bool)
    used = np.zeros((len(present), n), bool)
    adj = np.zeros((len(present), n, n), np.float32)
    for r, row in enumerate(present):
        e = cand[row]
        used[r, e.ravel()] = True
        adj[r, e[:, 0], e[:, 1]] = adj[r, e[:, 1], e[:, 0]] = 1
    got = ev(used, present, adj)
    table = CliqueTable(n, cand)
    for r, row in enumerate(present):
        e = [tuple(x) for x in cand[row].tolist()]
        assert got[r].tolist() == graph_theoretic_constraints(n, e).tolist()
        want = sorted(tuple(sorted(c)) for c in nx.find_cliques(nx.Graph(e))) if e else []
        have = sorted(table.cliques[k] for k in np.flatnonzero(table.maximal(present[r:r + 1])[0]))
        assert have == want
        if e:
            comps = nx.number_connected_components(nx.Graph(e))
            assert connected(used[r:r + 1], adj[r:r + 1])[0] == (comps == 1)


def test_fallback_without_clique_table_is_the_reference():
    cand = np.array(list(itertools.combinations(range(7), 2)))
    ev = GraphConstraintEvaluator(7, cand, max_cliques=10)
    assert not ev.table.ok
    rng = np.random.default_rng(1)
    present = rng.random((20, len(cand))) < 0.4
    used = np.zeros((20, 7), bool)
    adj = np.zeros((20, 7, 7), np.float32)
    for r, row in enumerate(present):
        e = cand[row]
        used[r, e.ravel()] = True
        adj[r, e[:, 0], e[:, 1]] = adj[r, e[:, 1], e[:, 0]] = 1
    got = ev(used, present, adj)
    for r, row in enumerate(present):
        assert got[r].tolist() == graph_theoretic_constraints(7, cand[row]).tolist()


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 8), st.lists(st.booleans(), min_size=28, max_size=28),
       st.lists(st.booleans(), min_size=8, max_size=8), st.floats(0.0, 200.0))
def test_batched_naive_constraints_equal_reference(n, edge_bits, joint_bits, dmin):
    rng = np.random.default_rng(n)
    joints = rng.uniform(0, 300, (n, 2))
    cand = np.array(list(itertools.combinations(range(n), 2)))
    on = np.array(joint_bits[:n], bool)
    present = np.array(edge_bits[:len(cand)], bool) & on[cand[:, 0]] & on[cand[:, 1]]
    used = np.zeros(n, bool)
    used[cand[present].ravel()] = True
    ev = NaiveConstraintEvaluator(joints, cand, dmin)
    got = ev(on[None], used[None], present[None])[0]
    assert got.tolist() == naive_constraints(joints, on, cand[present], dmin).tolist()
