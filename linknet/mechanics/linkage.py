"""The linkage model: pin joints, pairwise rigid connections, ground pivots.

A planar pin-jointed linkage is a graph whose vertices are revolute joints and whose edges join
two joints on the same rigid body (section 5.3.1 of the paper). Rigid bodies are the maximal
cliques of that graph (Appendix A); the frame is implicit and holds the ground pivots. Every stage
of linknet speaks this model: the data engine draws it, the recognizer predicts it, the
simulator moves it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numpy as np


def normalise_edges(edges) -> tuple[tuple[int, int], ...]:
    """Edges as sorted ``(i, j)`` pairs with ``i < j``, sorted, no duplicates."""
    out = {(min(int(i), int(j)), max(int(i), int(j))) for i, j in edges}
    return tuple(sorted(out))


@dataclass(frozen=True, eq=False)
class Linkage:
    """Joints ``(N, 2)`` in pixels, edges ``i < j``, ground pivot indices.

    ``bodies`` are the maximal cliques of the edge graph, each a sorted tuple of joint indices,
    in a deterministic order.
    """

    joints: np.ndarray
    edges: tuple[tuple[int, int], ...]
    ground: tuple[int, ...] = field(default=())

    def __post_init__(self):
        joints = np.asarray(self.joints, dtype=np.float64).reshape(-1, 2)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "edges", normalise_edges(self.edges))
        object.__setattr__(self, "ground", tuple(sorted({int(g) for g in self.ground})))
        n = len(joints)
        for i, j in self.edges:
            if i == j or not (0 <= i < n and 0 <= j < n):
                raise ValueError(f"edge ({i}, {j}) is not between two of the {n} joints")
        for g in self.ground:
            if not 0 <= g < n:
                raise ValueError(f"ground index {g} is not one of the {n} joints")

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    def graph(self) -> nx.Graph:
        g = nx.Graph()
        g.add_nodes_from(range(self.num_joints))
        g.add_edges_from(self.edges)
        return g

    @cached_property
    def bodies(self) -> tuple[tuple[int, ...], ...]:
        """Maximal cliques of the graph (isolated joints form no body)."""
        return maximal_cliques(self.num_joints, self.edges)

    def mobility(self) -> int:
        """Degrees of freedom by Grübler's equation on bodies (Eq. 7 with bodies, not edges).

        Links are the bodies plus the frame; a body whose joints are all ground pivots is a drawn
        frame link and is the frame itself. A joint where k links meet is k - 1 revolute pairs.
        """
        ground = set(self.ground)
        moving = [b for b in self.bodies if not set(b) <= ground]
        has_frame = bool(ground)
        n_links = len(moving) + int(has_frame)
        pairs = 0
        for j in range(self.num_joints):
            k = sum(j in b for b in moving) + int(j in ground)
            pairs += max(k - 1, 0)
        return 3 * (n_links - 1) - 2 * pairs

    def link_lengths(self) -> np.ndarray:
        """Length of every edge, in edge order."""
        if not self.edges:
            return np.zeros(0)
        e = np.asarray(self.edges)
        return np.linalg.norm(self.joints[e[:, 0]] - self.joints[e[:, 1]], axis=1)

    def transformed(self, matrix: np.ndarray) -> "Linkage":
        """The same linkage with joints mapped by a 2 x 3 affine matrix."""
        m = np.asarray(matrix, dtype=np.float64)
        pts = self.joints @ m[:, :2].T + m[:, 2]
        return Linkage(pts, self.edges, self.ground)

    def subgraph(self, keep) -> "Linkage":
        """The linkage restricted to the joints ``keep`` (re-indexed in that order)."""
        keep = [int(k) for k in keep]
        index = {old: new for new, old in enumerate(keep)}
        edges = [(index[i], index[j]) for i, j in self.edges if i in index and j in index]
        ground = [index[g] for g in self.ground if g in index]
        return Linkage(self.joints[keep], edges, ground)


def maximal_cliques(num_joints: int, edges) -> tuple[tuple[int, ...], ...]:
    """Maximal cliques (rigid bodies) of a graph with at least one edge each, sorted."""
    g = nx.Graph()
    g.add_nodes_from(range(num_joints))
    g.add_edges_from(edges)
    cliques = [tuple(sorted(c)) for c in nx.find_cliques(g) if len(c) >= 2]
    return tuple(sorted(cliques, key=lambda c: (len(c), c)))


def clique_matrix(num_joints: int, bodies) -> np.ndarray:
    """The m-by-n matrix C of Eq. A.1: ``C[i, j] = 1`` when joint i is in maximal clique j."""
    c = np.zeros((num_joints, len(bodies)), dtype=np.int64)
    for j, body in enumerate(bodies):
        c[list(body), j] = 1
    return c
