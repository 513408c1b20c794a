"""Mechanical constraints on feasibility (section 5.3.3 and Appendix A), for objective f5.

Two sets, as in Table 1 of the paper:

- NAIVE, the first version [22], computed as that version did: (i) Grübler's DOF with the number
  of *edges* standing in for the number of rigid bodies, ``3 (n_b - 1) - 2 n_lp > 0`` with
  ``n_b = edges + 1`` (the frame) and ``n_lp`` the number of joints; (ii) every joint switched on
  in the genotype has at least one connection; (iii) at least four rigid bodies including the
  frame, again counting edges (``edges + 1 >= 4``); (iv) all joints at least a minimum distance
  apart.
- GRAPH-THEORETIC, the paper's contribution, on the maximal cliques (rigid bodies) of the graph:
  (1) at least three maximal cliques; (2) no clique in two maximal cliques (``A = C^t C``
  off-diagonal <= 1); (3) no zero-DOF subgraph (the ``B = C C^t`` test of Appendix A); (4) one
  connected component.

Each set has a one-graph reference implementation that follows the paper's words literally
(:func:`naive_constraints`, :func:`graph_theoretic_constraints`, with networkx cliques) and a
population-wide one used by the optimizer. The population-wide GRAPH-THEORETIC test rests on
:class:`CliqueTable`: every clique of an individual's graph is a clique of the *candidate* graph
(the union of all detected connections), so the cliques of the candidate graph are enumerated
once per image, and for a whole population a clique is present when all its edges are, and
maximal when no present clique extends it by one joint. The three clique constraints then reduce
to products of 0/1 matrices over the population. When the candidate graph has too many cliques
for that table, :class:`GraphConstraintEvaluator` falls back to the reference, cached by
phenotype.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import networkx as nx
import numpy as np

NAIVE_NAMES = ("positive_dof", "joints_connected", "four_bodies", "min_joint_distance")
GRAPH_NAMES = ("three_maximal_cliques", "no_shared_clique", "no_zero_dof_subgraph", "connected")


@dataclass(frozen=True, eq=False)
class CliqueMatrices:
    """The matrices of Appendix A for one graph.

    - ``cliques``: the maximal cliques (at least two joints each), sorted lexicographically, the
      column order of Eq. A.3.
    - ``C`` ``(m, n)``: ``C[i, j] = 1`` when joint i is in maximal clique j (Eq. A.1).
    - ``A = C^t C`` ``(n, n)``: joints shared by two maximal cliques (Eq. A.4).
    - ``B = C C^t`` ``(m, m)``: maximal cliques holding both joint i and joint k.
    """

    cliques: tuple[tuple[int, ...], ...]
    C: np.ndarray
    A: np.ndarray
    B: np.ndarray


def clique_matrices(num_joints: int, edges) -> CliqueMatrices:
    """Maximal cliques by Bron-Kerbosch with pivoting (networkx) and the matrices C, A, B."""
    g = nx.Graph()
    g.add_nodes_from(range(num_joints))
    g.add_edges_from((int(i), int(j)) for i, j in edges)
    cliques = tuple(sorted(tuple(sorted(c)) for c in nx.find_cliques(g) if len(c) >= 2))
    c = np.zeros((num_joints, len(cliques)), np.int64)
    for j, clique in enumerate(cliques):
        c[list(clique), j] = 1
    return CliqueMatrices(cliques, c, c.T @ c, c @ c.T)


def zero_dof_vector(m: CliqueMatrices) -> np.ndarray:
    """The vector u of Appendix A, constraint 3: the rows of B indexed by the joints of exactly one
    maximal clique (Eq. A.2), summed column-wise. Any element above one is a zero-DOF subgraph."""
    single = m.C.sum(axis=1) == 1
    return m.B[single].sum(axis=0)


def graph_theoretic_constraints(num_joints: int, edges) -> np.ndarray:
    """The four GRAPH-THEORETIC constraints of one graph, literally as Appendix A computes them.

    Joints without any edge are not part of the mechanism (section 5.3.1 masks them) and are
    ignored. Returns a ``(4,)`` bool array in the order of :data:`GRAPH_NAMES`; a graph without
    edges satisfies none.
    """
    edges = [(int(i), int(j)) for i, j in edges]
    if not edges:
        return np.zeros(4, bool)
    m = clique_matrices(num_joints, edges)
    off = m.A[~np.eye(len(m.cliques), dtype=bool)]
    g = nx.Graph(edges)
    return np.array([len(m.cliques) >= 3, bool(np.all(off <= 1)),
                     bool(np.all(zero_dof_vector(m) <= 1)), nx.is_connected(g)])


def naive_constraints(joints, joint_on, edges, min_distance: float) -> np.ndarray:
    """The four NAIVE constraints of one hypothesis, as the paper's first version computed them.

    Args:
        joints: ``(N, 2)`` candidate joint positions in pixels.
        joint_on: ``(N,)`` bool, the joint genes as switched on in the genotype (constraint ii
            looks at these, before joints without connections are masked away).
        edges: the connections present after masking (both joints on).
        min_distance: constraint iv, in pixels.

    Returns: ``(4,)`` bool in the order of :data:`NAIVE_NAMES`; a graph without edges satisfies
    none.
    """
    joints = np.asarray(joints, np.float64).reshape(-1, 2)
    joint_on = np.asarray(joint_on, bool)
    edges = [(int(i), int(j)) for i, j in edges]
    if not edges:
        return np.zeros(4, bool)
    used = np.zeros(len(joints), bool)
    used[np.asarray(edges).ravel()] = True
    n_edges, n_joints = len(edges), int(used.sum())
    dof = 3 * ((n_edges + 1) - 1) - 2 * n_joints
    pts = joints[used]
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)[np.triu_indices(len(pts), 1)]
    return np.array([dof > 0, bool(np.all(used[joint_on])), n_edges + 1 >= 4,
                     bool(np.all(d >= min_distance))])


class CliqueTable:
    """Every clique (two joints or more) of a candidate graph, as 0/1 incidence matrices.

    Args:
        num_joints: N, the candidate joints.
        edges: ``(M, 2)`` candidate connections ``i < j``; an individual's edges are given as a
            ``(P, M)`` bool mask over these.
        max_cliques: the table is not built (``ok`` is False) above this many cliques.

    Attributes (K cliques):
        cliques: the cliques, by size then lexicographically.
        vertex ``(K, N)``, edge ``(M, K)``: incidence of joints and edges in each clique.
        size_edges ``(K,)``: edges of each clique, ``s (s - 1) / 2``.
        extends ``(K, K)``: ``extends[k, l]`` when clique l is clique k plus one joint.
        share_two ``(K, K)``: two different cliques sharing at least two joints.
    """

    def __init__(self, num_joints: int, edges, max_cliques: int = 4096):
        self.num_joints = int(num_joints)
        edges = np.asarray(edges, np.int64).reshape(-1, 2)
        g = nx.Graph()
        g.add_nodes_from(range(num_joints))
        g.add_edges_from(map(tuple, edges.tolist()))
        cliques: list[tuple[int, ...]] = []
        self.ok = True
        for c in nx.enumerate_all_cliques(g):  # by increasing size
            if len(c) < 2:
                continue
            if len(cliques) == max_cliques:
                self.ok = False
                break
            cliques.append(tuple(sorted(c)))
        self.cliques = tuple(cliques)
        if not self.ok:
            return
        k = len(cliques)
        index = {c: i for i, c in enumerate(cliques)}
        edge_index = {(int(i), int(j)): e for e, (i, j) in enumerate(edges.tolist())}
        self.vertex = np.zeros((k, num_joints), np.float32)
        self.edge = np.zeros((len(edges), k), np.float32)
        self.extends = np.zeros((k, k), np.float32)
        for ci, c in enumerate(cliques):
            self.vertex[ci, list(c)] = 1
            for pair in itertools.combinations(c, 2):
                self.edge[edge_index[pair], ci] = 1
            if len(c) > 2:  # c is an extension of each of its (s-1)-subcliques
                for sub in itertools.combinations(c, len(c) - 1):
                    self.extends[index[sub], ci] = 1
        self.size_edges = self.edge.sum(axis=0)
        shared = self.vertex @ self.vertex.T
        self.share_two = ((shared >= 2) & ~np.eye(k, dtype=bool)).astype(np.float32)

    def maximal(self, edge_present: np.ndarray) -> np.ndarray:
        """``(P, K)`` bool: which cliques are maximal cliques of each individual's graph.

        Shape: ``edge_present`` ``(P, M)`` bool.
        """
        present = (edge_present.astype(np.float32) @ self.edge) == self.size_edges
        extended = (present.astype(np.float32) @ self.extends.T) > 0
        return present & ~extended


def connected(joint_used: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
    """``(P,)`` bool: the used joints of each individual form one connected component.

    Grows the set reachable from each individual's first used joint one ring of neighbours at a
    time (at most N - 1 rings), all individuals at once.

    Shape: ``joint_used`` ``(P, N)`` bool, ``adjacency`` ``(P, N, N)`` float32 0/1.
    """
    p, n = joint_used.shape
    reach = np.zeros((p, n), np.float32)
    has = joint_used.any(axis=1)
    reach[np.flatnonzero(has), joint_used[has].argmax(axis=1)] = 1
    for _ in range(n - 1):
        grown = np.minimum(reach + np.einsum("pn,pnm->pm", reach, adjacency), 1)
        if np.array_equal(grown, reach):
            break
        reach = grown
    return has & np.all(reach.astype(bool) | ~joint_used, axis=1)


class GraphConstraintEvaluator:
    """GRAPH-THEORETIC constraints for a population of sub-graphs of one candidate graph.

    Args:
        num_joints: N candidate joints.
        edges: ``(M, 2)`` candidate connections.
        max_cliques: size limit of the :class:`CliqueTable`; above it each distinct phenotype is
            evaluated by :func:`graph_theoretic_constraints` once and cached by its bytes.
    """

    names = GRAPH_NAMES

    def __init__(self, num_joints: int, edges, max_cliques: int = 4096):
        self.num_joints = int(num_joints)
        self.edges = np.asarray(edges, np.int64).reshape(-1, 2)
        self.table = CliqueTable(num_joints, self.edges, max_cliques)
        self.cache: dict[bytes, np.ndarray] = {}

    def __call__(self, joint_used: np.ndarray, edge_present: np.ndarray,
                 adjacency: np.ndarray) -> np.ndarray:
        """``(P, 4)`` bool satisfied constraints, in the order of :data:`GRAPH_NAMES`.

        Shape: ``joint_used`` ``(P, N)`` bool (masked joints), ``edge_present`` ``(P, M)`` bool
        (masked edges), ``adjacency`` ``(P, N, N)`` float32.
        """
        p = len(edge_present)
        if not self.table.ok:
            out = np.zeros((p, 4), bool)
            for r in range(p):
                key = np.packbits(edge_present[r]).tobytes()
                if key not in self.cache:
                    self.cache[key] = graph_theoretic_constraints(
                        self.num_joints, self.edges[edge_present[r]])
                out[r] = self.cache[key]
            return out
        t = self.table
        maximal = t.maximal(edge_present)
        mf = maximal.astype(np.float32)
        three = maximal.sum(axis=1) >= 3
        # constraint 2: a maximal clique shares two joints (an edge) with another maximal clique
        shared = np.any(maximal & ((mf @ t.share_two) > 0), axis=1)
        # constraint 3: u = column sums of the rows of B = C C^t at joints of one maximal clique;
        # u[k] = sum over maximal cliques holding k of their joints that lie in no other one
        single = ((mf @ t.vertex) == 1).astype(np.float32)
        per_clique = (single @ t.vertex.T) * mf
        u = per_clique @ t.vertex
        zero_dof = np.any(u > 1, axis=1)
        has_edge = edge_present.any(axis=1)
        out = np.stack([three, ~shared, ~zero_dof, connected(joint_used, adjacency)], axis=1)
        out[~has_edge] = False
        return out


class NaiveConstraintEvaluator:
    """NAIVE constraints for a population of sub-graphs of one candidate graph.

    Args:
        joints: ``(N, 2)`` candidate positions in pixels.
        edges: ``(M, 2)`` candidate connections.
        min_distance: constraint iv, in pixels.
    """

    names = NAIVE_NAMES

    def __init__(self, joints, edges, min_distance: float):
        joints = np.asarray(joints, np.float64).reshape(-1, 2)
        d = np.linalg.norm(joints[:, None] - joints[None], axis=-1)
        self.too_close = ((d < min_distance) & ~np.eye(len(joints), dtype=bool)).astype(np.float32)

    def __call__(self, joint_on: np.ndarray, joint_used: np.ndarray,
                 edge_present: np.ndarray) -> np.ndarray:
        """``(P, 4)`` bool satisfied constraints, in the order of :data:`NAIVE_NAMES`.

        Shape: ``joint_on`` ``(P, N)`` bool (joint genes), ``joint_used`` ``(P, N)`` bool (masked),
        ``edge_present`` ``(P, M)`` bool (masked).
        """
        n_edges = edge_present.sum(axis=1)
        n_joints = joint_used.sum(axis=1)
        dof = 3 * n_edges - 2 * n_joints
        uf = joint_used.astype(np.float32)
        close = np.any(((uf @ self.too_close) > 0) & joint_used, axis=1)
        out = np.stack([dof > 0, ~np.any(joint_on & ~joint_used, axis=1), n_edges + 1 >= 4, ~close],
                       axis=1)
        out[n_edges == 0] = False
        return out
