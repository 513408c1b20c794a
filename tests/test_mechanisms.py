from itertools import combinations

import networkx as nx
import numpy as np
import pytest

from linknet.config import GeneratorConfig
from linknet.errors import LinknetError
from linknet.mechanics.generator import FAMILIES, FOURBAR_CLASSES, build, random_mechanism
from linknet.mechanics.kinematics import kinematic_dof, simulate, solve_pose
from linknet.mechanics.linkage import Linkage, clique_matrix

SEEDS = range(6)
W, H, MIN_DIST, MARGIN = 800, 600, 24.0, 40.0


def paper_constraints(lk: Linkage) -> dict:
    """The four graph-theoretic constraints of section 5.3 / Appendix A, from C (Eq. A.1)."""
    g = nx.Graph()
    g.add_nodes_from(range(lk.num_joints))
    g.add_edges_from(lk.edges)
    cliques = [tuple(sorted(c)) for c in nx.find_cliques(g) if len(c) >= 2]
    c = clique_matrix(lk.num_joints, cliques)
    a = c.T @ c
    off = a - np.diag(np.diag(a))
    once = np.flatnonzero(c.sum(axis=1) == 1)  # Eq. A.2
    b = c @ c.T
    u = b[once].sum(axis=0)
    return {
        "three_cliques": len(cliques) >= 3,
        "no_shared_clique": bool(off.max(initial=0) <= 1),
        "no_zero_dof_subgraph": bool(u.max(initial=0) <= 1),
        "connected": nx.is_connected(g),
    }


def test_paper_constraints_reproduce_appendix_a():
    # Figure 11's graph: cliques {0,1}, {1,2,4}, {1,3,4}, {4,5} share the clique {1,4}.
    lk = Linkage(np.zeros((6, 2)), [(0, 1), (1, 2), (1, 4), (2, 4), (1, 3), (3, 4), (4, 5)])
    checks = paper_constraints(lk)
    assert not checks["no_shared_clique"]
    # Figure 11b: two bars on two fixed ends form a zero-DOF triangle.
    tri = Linkage(np.zeros((3, 2)), [(0, 1), (1, 2)])
    assert not paper_constraints(tri)["no_zero_dof_subgraph"]


def segment_distance(p, a, b):
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
    return np.linalg.norm(p - (a + t * (b - a)))


def check_mechanism(m, width=W, height=H, min_dist=MIN_DIST, margin=MARGIN):
    lk = m.linkage
    size = np.ptp(lk.joints, axis=0).max()
    assert all(paper_constraints(lk).values()), (m.family, paper_constraints(lk))
    assert lk.mobility() == 1
    assert kinematic_dof(lk) == 1
    # Assembled: the loop-closure equations hold at the drawn pose.
    pos, residual = solve_pose(lk, fixed=list(lk.ground), initial=lk.joints)
    assert residual < 1e-6 * size
    assert np.abs(pos - lk.joints).max() < 1e-6 * size
    pts = np.concatenate([lk.joints, m.extra_points])
    assert pts[:, 0].min() >= margin and pts[:, 0].max() <= width - margin
    assert pts[:, 1].min() >= margin and pts[:, 1].max() <= height - margin
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts)) * 1e9
    assert d.min() >= min_dist
    for i, j in lk.edges:
        for k in range(lk.num_joints):
            if k not in (i, j):
                assert segment_distance(lk.joints[k], lk.joints[i], lk.joints[j]) >= min_dist / 2
    for body in lk.bodies:
        assert len(body) <= 4
        for tri in combinations(body, 3):
            p = lk.joints[list(tri)]
            area = 0.5 * abs(np.cross(p[1] - p[0], p[2] - p[0]))
            longest = max(np.sum((p[x] - p[y]) ** 2) for x, y in combinations(range(3), 2))
            assert area > 0.08 * longest
    g, j = m.crank
    assert g in lk.ground and j not in lk.ground and (min(g, j), max(g, j)) in lk.edges
    assert len(m.extra_bodies) == len(m.extra_points)
    for body in m.extra_bodies:
        assert body in lk.bodies and not set(body) <= set(lk.ground)
    if m.partial is not None:
        check_partial(m, min_dist)


def check_partial(m, min_dist):
    part, lk = m.partial, m.linkage
    assert part.num_joints >= 2 and part.edges
    d = np.linalg.norm(part.joints[:, None] - lk.joints[None], axis=2)
    assert d.min() >= min_dist
    for i, j in lk.edges:
        for p in part.joints:
            assert segment_distance(p, lk.joints[i], lk.joints[j]) >= min_dist
    for i, j in part.edges:
        for p in lk.joints:
            assert segment_distance(p, part.joints[i], part.joints[j]) >= min_dist


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_is_valid(family):
    for seed in SEEDS:
        m = random_mechanism(np.random.default_rng(seed), family=family, partial_prob=0.5)
        assert m.family == family
        check_mechanism(m)


@pytest.mark.parametrize("family", ["fourbar-" + k for k in FOURBAR_CLASSES])
def test_four_bars_have_their_grashof_class(family):
    for seed in SEEDS:
        m = random_mechanism(np.random.default_rng(seed), family=family)
        lk = m.linkage
        lengths = {e: l for e, l in zip(lk.edges, lk.link_lengths())}
        o, a = m.crank
        ground = [x for x in lk.ground if x != o][0]
        b = [x for x in range(4) if x not in (o, a, ground)][0]
        key = lambda i, j: (min(i, j), max(i, j))
        links = np.array([lengths[key(o, a)], lengths[key(a, b)], lengths[key(b, ground)],
                          np.linalg.norm(lk.joints[o] - lk.joints[ground])])
        s, l = links.min(), links.max()
        grashof = s + l < links.sum() - s - l
        shortest = int(np.argmin(links))
        if family.endswith("triple-rocker"):
            assert not grashof
        else:
            assert grashof and shortest == {"fourbar-crank-rocker": 0, "fourbar-double-rocker": 1,
                                            "fourbar-double-crank": 3}[family]
        motion = simulate(lk, m.crank, steps=90)
        turns = family.endswith(("crank-rocker", "double-crank"))
        assert motion.moving and motion.full_rotation == turns
        if not turns:
            assert len(motion.dead_points) == 2


@pytest.mark.parametrize("family", ["watt1", "stephenson1", "stephenson3", "eightbar-quaternary",
                                    "eightbar-triad", "jansen", "klann", "dyads"])
def test_generated_mechanisms_move_with_constant_lengths(family):
    m = random_mechanism(np.random.default_rng(3), family=family)
    lk = m.linkage
    motion = simulate(lk, m.crank, steps=90)
    assert motion.moving and np.ptp(motion.angles) >= np.radians(20) - 1e-9
    e = np.asarray(lk.edges)
    lengths = np.linalg.norm(motion.positions[:, e[:, 0]] - motion.positions[:, e[:, 1]], axis=2)
    assert np.abs(lengths - lk.link_lengths()).max() < 1e-6 * np.ptp(lk.joints, axis=0).max()


def test_random_families_links_and_determinism():
    kinds = set()
    sizes = set()
    for seed in range(40):
        m = random_mechanism(np.random.default_rng(seed))
        again = random_mechanism(np.random.default_rng(seed))
        assert m.family == again.family and m.crank == again.crank
        assert np.array_equal(m.linkage.joints, again.linkage.joints)
        assert m.linkage.edges == again.linkage.edges and m.linkage.ground == again.linkage.ground
        assert np.array_equal(m.extra_points, again.extra_points)
        assert (m.partial is None) == (again.partial is None)
        if m.partial is not None:
            assert np.array_equal(m.partial.joints, again.partial.joints)
        kinds.add(m.family)
        sizes.update(len(b) for b in m.linkage.bodies)
    assert len(kinds) >= 8
    assert {2, 3, 4} <= sizes or {2, 3} <= sizes
    assert any(len(b) == 4 for s in range(6) for b in random_mechanism(
        np.random.default_rng(s), family="eightbar-quaternary").linkage.bodies)


def test_partial_mechanisms_appear_at_their_rate():
    count = sum(random_mechanism(np.random.default_rng(s), partial_prob=0.5).partial is not None
                for s in range(40))
    assert 10 <= count <= 30
    assert all(random_mechanism(np.random.default_rng(s), partial_prob=0.0).partial is None
               for s in range(10))


def test_build_reads_the_generator_config():
    cfg = GeneratorConfig(width=400, height=300, min_joint_distance=12.0, margin=20.0,
                          partial_mechanism_prob=0.0)
    for seed in range(10):
        m = build(cfg, np.random.default_rng(seed))
        check_mechanism(m, 400, 300, 12.0, 20.0)


def test_bad_requests_are_user_errors():
    with pytest.raises(LinknetError, match="unknown mechanism family"):
        random_mechanism(np.random.default_rng(0), family="tenbar")
    with pytest.raises(LinknetError, match="no room"):
        random_mechanism(np.random.default_rng(0), width=100, height=100, margin=40)


LINKS = {"fourbar": 4, "watt1": 6, "watt2": 6, "stephenson1": 6, "stephenson2": 6,
         "stephenson3": 6, "eightbar-quaternary": 8, "eightbar-triad": 8, "jansen": 8, "klann": 6}


@pytest.mark.parametrize("family", [f for f in FAMILIES if f != "dyads"])
def test_families_have_their_number_of_links(family):
    m = random_mechanism(np.random.default_rng(11), family=family, partial_prob=0.0)
    links = len(m.linkage.bodies) + 1  # the frame is implicit
    assert links == LINKS[family.split("-")[0] if family.startswith("fourbar") else family]
    ground = len(m.linkage.ground)
    assert ground == {"watt1": 2, "stephenson1": 2, "stephenson3": 2, "jansen": 2}.get(
        family, 2 if family.startswith("fourbar") else 3)


def test_full_rotation_can_be_required():
    for family in ("stephenson3", "eightbar-triad", "dyads"):
        for seed in range(3):
            m = random_mechanism(np.random.default_rng(seed), family=family,
                                 full_rotation_prob=1.0)
            assert simulate(m.linkage, m.crank, steps=72).full_rotation
