"""The exact structure search: the k most probable mechanisms of the candidates, by branch and bound.

A hypothesis is a set of rigid bodies made from the candidate edges: each body a clique of the
candidate graph (a binary link, a ternary or quaternary plate), at most one of them the drawn
frame (SPEC section 1: a drawn frame link is an edge; its joints are ground pivots and it pays no
body prior), and a set of ground pivots. Its score is a log posterior, up to a constant::

    sum_used_joints logit(p_j) + sum_used_edges logit(q_e) - body_prior * moving_bodies
                               - frame_prior * frame_bodies - tracer_prior * tracers

with ``p_j``, ``q_e`` the calibrated probabilities of the candidates (:mod:`linknet.calibration`;
every candidate is an independent Bernoulli event, used or not, so ``sum_used log p + sum_unused
log(1 - p)`` is this sum plus a constant). Without calibrated probabilities the paper's
normalised confidences stand in, clipped to [0.02, 0.98] as the NSGA-II ordering clips them.

With ``optimizer.edge_evidence: conditional`` (the shipped sketch model) an edge's evidence is
its probability given that both its joints are true (``q_e``, the calibration's
``pairs_given_joints``; a pair's own probability already holds the chance that a joint is false,
which the joints' terms count once): ``log q_e`` for each edge in a body, and ``log(1 - q_e)``
for each candidate edge between two used joints that no body takes (the hypothesis has to
explain that pair), in place of the edges' log-odds. The second term is paid as soon as a
branch uses both joints of a pair (the used joints only grow), so the bound below stays a bound
and cuts the branches that have paid too much. With ``optimizer.pair_support`` every candidate
edge between two used joints also brings its score's evidence that both joints are true
(``r_e``, :meth:`linknet.calibration.Calibration.joint_support` times the weight): an edge in a
body ``log q_e + r_e``, a pair left out ``min(0, log(1 - q_e) + r_e)`` (kept a cost, so the bound
stays one). Without it a weakly seen true joint brings its own log-odds alone, and its confident
pairs nothing: the answer leaves it out.

The hypotheses allowed (the constraints of the integer program over bodies that the issue
describes, all enforced exactly):

- every candidate edge in at most one body, so two bodies share at most one joint;
- the chosen bodies are the maximal cliques of the chosen edges: no triangle of the candidate
  graph has its three edges in different bodies (any clique spanning two bodies holds one);
- at most one frame body; every used joint, frame joints included, is on a moving body; at
  least three moving bodies;
- Grübler's count on the moving bodies fixes the number of ground pivots g, ``3 B - 2 sum_b |b|
  + 2 U - 2 g = dof`` (U used joints); every joint on a single moving body (a free end) and every
  frame joint is a pivot, and g >= 2;
- with a tracer prior (``optimizer.tracer_prior``; None: none), a free end of a plate may be a
  *tracer* instead of a pivot, at most :data:`MAX_TRACERS` of them: a coupler point drawn like a
  pin, a point of one body that is no joint. The hypothesis keeps its joint's and edges'
  evidence and pays the prior; the answer leaves it out with its edges (Grübler's count is the
  same: the plate keeps two joints or more). Without it a confident coupler point can only be
  grounded or dropped, and figures that draw one get an answer built around it as a pivot;
- the GRAPH-THEORETIC constraints of Appendix A on the moving bodies (connected, no zero-DOF
  subgraph), and one numerical degree of freedom at the drawn pose with the pivots chosen by
  :func:`~linknet.structure.optimize.lowest_ground_set` (the lowest qualifying set; figures draw
  the frame under the mechanism).

Search: branch and bound over the candidate bodies (each in as a moving body, in as the frame,
or out), bodies grouped joint by joint so that each joint is soon *closed* (every body holding
it decided). A branch is cut when (a) its score plus the most the undecided bodies could add
(each free edge's share of its best body's positive evidence, each new joint's positive
log-odds once: :meth:`ExactSearch._bound`) cannot beat the k-th best valid hypothesis found, or (b) a closed joint breaks Appendix A's
zero-DOF test (two free ends share a body with one joint: a body pinned at two pivots, a dyad
between two), which no later body can repair. The first pass only looks above a floor 4 nats
below the best case, then 8, 16, ... until k answers are found or nothing is left. The answers
are the k best distinct edge sets, best first; of two equal ones (the same loop with another
link as the frame) the one with the lower pivots. Exactness is tested against brute force.

Corrections held fixed (``linknet serve``): a :class:`Held` names candidate joints that must be
used, candidate edges that must be present, pivots that must be ground and joints that must not
be; a deleted joint or edge is simply not a candidate. The search enforces them exactly: a
branch is cut as soon as a held joint or edge is closed (every body holding it decided) without
being taken, a hypothesis whose free ends or frame joints include a joint held off the ground is
invalid, and the held pivots join the forced ones of the ground set.

An integer program with ``scipy.optimize.milp`` (HiGHS) was tried first, with the constraints
above linear and the k best found by no-good cuts: each program took 0.05-1 s on this machine's
label-made six-bars (HiGHS's root work, 1-20 nodes), and k = 5 answers needed 5-20 programs, so
several seconds an image; the branch and bound is tens of milliseconds on the same candidates.
"""

from __future__ import annotations

import functools
import itertools
import operator
import sys
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal, get_args

import networkx as nx
import numpy as np

from linknet.candidates import Candidates, Solution
from linknet.mechanics.linkage import Linkage
from linknet.structure.constraints import graph_theoretic_constraints
from linknet.structure.optimize import (
    ENGINES,
    Engine,
    OptimizationResult,
    Phenotype,
    candidate_edges,
    RunResult,
    StructureProblem,
    infer_ground,
    lowest_ground_set,
    normalised_confidence,
    objectives_dict,
    optimize,
)

if TYPE_CHECKING:
    from linknet.config import OptimizerConfig

# scores within this many nats are equal
TIE = 1e-9
# the most tracers (coupler points drawn like pins) one hypothesis marks (ExactSearch's tracer_prior)
MAX_TRACERS = 2
# the parts of a hypothesis' score (ExactSearch.terms), those its log posterior sums as they are
# first, then the priors' counts, then parts it does not weigh
ScoreTerm = Literal["joints", "edges", "pairs_out", "support_in", "support_out", "ground", "moving",
                   "frame", "tracers", "plates", "pivots", "weak_joints", "pairs_out_count"]
TERMS: tuple[str, ...] = get_args(ScoreTerm)
SCORE_TERMS = TERMS[:6]
# the search's budget of nodes; see exact_optimize
MAX_NODES = 60_000
# where the budget runs out before any valid mechanism, the search runs again on the 6 and on
# the 8 most probable joints (chosen on new images of the training families: docs/studies.md,
# 2026-12-21 "the exact search in a second"), and where neither finds one the paper's NSGA-II
STRONGEST = (6, 8)
FALLBACK_ENGINE = "fast"
# the NSGA-II ordering's clip of normalised confidences, for candidates without probabilities
UNCALIBRATED_CLIP = 0.02


def candidate_log_odds(candidates: Candidates) -> tuple[np.ndarray, np.ndarray]:
    """``(joints (N,), edges (M,))``: the log-odds of each candidate being true."""
    def log_odds(prob, conf):
        if prob is None:
            prob = np.clip(normalised_confidence(conf), UNCALIBRATED_CLIP, 1 - UNCALIBRATED_CLIP)
        p = np.asarray(prob, np.float64)
        return np.log(p) - np.log1p(-p)

    return (log_odds(candidates.joint_probability, candidates.joint_confidence),
            log_odds(candidates.edge_probability, candidates.edge_confidence))


@dataclass(frozen=True, eq=False)
class Hypothesis:
    """One mechanism of the exact search, in candidate indices.

    ``edge_present`` ``(M,)`` bool; ``bodies`` the chosen bodies (joint tuples, the frame
    included); ``frame`` the frame body or None; ``ground`` the pivots; ``log_posterior`` its
    score in nats (up to the constant shared by every hypothesis of the image); ``tracers`` its
    tracers, ``(candidate joint, the joints of its plate without it)`` each.
    """

    edge_present: np.ndarray
    bodies: tuple[tuple[int, ...], ...]
    frame: tuple[int, ...] | None
    ground: tuple[int, ...]
    log_posterior: float
    tracers: tuple[tuple[int, tuple[int, ...]], ...] = ()


@dataclass(frozen=True)
class Held:
    """A user's corrections, held fixed by the search (candidate indices).

    ``joints``: must be used; ``edges``: ``(i, j)``, ``i < j``, must be present; ``ground``: must
    be ground pivots (and so used); ``not_ground``: must not be ground pivots.
    """

    joints: frozenset = frozenset()
    edges: frozenset = frozenset()
    ground: frozenset = frozenset()
    not_ground: frozenset = frozenset()

    def __bool__(self) -> bool:
        return bool(self.joints or self.edges or self.ground or self.not_ground)


class ExactSearch:
    """The k most probable valid hypotheses of one image's candidates (module docstring).

    Args:
        candidates: joints and edges, with calibrated probabilities where the model has them.
        body_prior, frame_prior: nats a moving body and the frame body cost.
        dof: the mechanism's degrees of freedom.
        max_body_joints: the largest plate considered (a clique of that many joints).
        constraints: "graph" checks Appendix A's constraints on each answer; "naive" does not.
        max_nodes: the budget of search nodes; a search that spends it returns the best found
            so far and says so (``exhausted``). A count, so a result never depends on the
            machine's speed.
        max_ground: the most ground pivots a mechanism may have.
        held: corrections every answer must honour (:class:`Held`), or None.
        pair_given_joints: ``(M,)`` or None: the probability of each candidate edge given that
            both its joints are true (``q``). Where given, the score is conditional on the
            joints a hypothesis uses: an edge in a body brings ``log q``, and every candidate
            edge between two used joints left out of the bodies ``log(1 - q)`` (the hypothesis
            must explain that pair's evidence), in place of the edges' own log-odds; see
            ``bench/study_conditional_evidence.py``. The second term is paid as soon as a
            branch uses both joints of a pair.
        pair_support: ``(M,)`` or None: with ``pair_given_joints``, the nats each candidate
            edge adds where both its joints are used (its evidence that both are true); a pair
            left out keeps at most 0 of it (module docstring).
    """

    def __init__(self, candidates: Candidates, body_prior: float = 1.5, frame_prior: float = 0.0,
                 dof: int = 1, max_body_joints: int = 4, constraints: str = "graph",
                 max_bodies: int = 1000, max_nodes: int = 400_000, max_ground: int = 4,
                 held: Held | None = None, pair_given_joints: np.ndarray | None = None,
                 ground_probability: np.ndarray | None = None, tracer_prior: float | None = None,
                 pair_support: np.ndarray | None = None):
        self.candidates = candidates
        if tracer_prior is not None and tracer_prior < 0:
            raise ValueError(f"the tracer prior is a cost in nats (>= 0), got {tracer_prior}")
        self.tracer_prior = None if tracer_prior is None else float(tracer_prior)
        n, e = candidates.num_joints, candidates.edges
        self.n, self.m = n, len(e)
        self.edge_index = {(int(i), int(j)): k for k, (i, j) in enumerate(e.tolist())}
        self.incident = [0] * n  # each joint's candidate edges, a bit mask
        for (i, j), k in self.edge_index.items():
            self.incident[i] |= 1 << k
            self.incident[j] |= 1 << k
        graph = nx.Graph()
        graph.add_nodes_from(range(n))
        graph.add_edges_from(self.edge_index)
        bodies = []
        for clique in nx.enumerate_all_cliques(graph):
            if len(clique) > max_body_joints or len(bodies) >= max_bodies:
                break
            if len(clique) >= 2:
                bodies.append(tuple(sorted(int(v) for v in clique)))
        self.joint_odds, self.edge_odds = candidate_log_odds(candidates)
        # the conditional score (pair_given_joints): each edge's log q in a body, minus its
        # log(1 - q), which every pair of two used joints pays as soon as a branch uses both
        # (_pairs_cost; so a body's edges bring log q and the pairs left out log(1 - q))
        self.pair_cost = np.zeros(self.m)
        # the score's parts per edge (terms): in a body, left out of the bodies, the support
        self.edge_base, self.pair_base, self.support = self.edge_odds.copy(), np.zeros(self.m), np.zeros(self.m)
        if pair_given_joints is not None:
            q = np.clip(np.asarray(pair_given_joints, np.float64).reshape(-1), 1e-4, 1 - 1e-4)
            if len(q) != self.m:
                raise ValueError("one conditional probability per candidate edge")
            self.edge_odds, self.pair_cost = np.log(q) - np.log1p(-q), np.log1p(-q)
            self.edge_base, self.pair_base = np.log(q), np.log1p(-q)
            if pair_support is not None:  # in a body log q + r, left out min(0, log(1 - q) + r)
                r = np.asarray(pair_support, np.float64).reshape(-1)
                if len(r) != self.m:
                    raise ValueError("one support per candidate edge")
                cost = np.minimum(0.0, self.pair_cost + r)
                self.edge_odds, self.pair_cost, self.support = np.log(q) + r - cost, cost, r
        # each joint's candidate edges' costs, ``[(other joint, log(1 - q))]`` (empty: the marginal score)
        self.partners = [[] for _ in range(n)] if self.pair_cost.any() else []
        for (i, j), cost in zip(e.tolist(), self.pair_cost) if self.partners else ():
            self.partners[i].append((j, float(cost)))
            self.partners[j].append((i, float(cost)))
        self.body_prior, self.frame_prior, self.dof = float(body_prior), float(frame_prior), int(dof)
        self.constraints = constraints
        self.max_nodes = int(max_nodes)
        self.max_ground = int(max_ground)
        # ground evidence (ground_probability): each pivot's log-odds of being a ground pivot,
        # added for the pivots a hypothesis grounds (every other candidate counts as not
        # ground, a constant); the joints of positive log-odds, best first, for the bound
        self.ground_log_odds = np.zeros(n)
        self.ground_evidence = ground_probability is not None
        if self.ground_evidence:
            pg = np.clip(np.asarray(ground_probability, np.float64).reshape(-1), 1e-3, 1 - 1e-3)
            if len(pg) != n:
                raise ValueError("one ground probability per candidate joint")
            self.ground_log_odds = np.log(pg) - np.log1p(-pg)
        self.ground_gains = sorted(((float(v), j) for j, v in enumerate(self.ground_log_odds) if v > 0), reverse=True)
        self.ground_cap = sum(v for v, _ in self.ground_gains[:self.max_ground])
        self.exhausted = False
        self.nodes = 0
        edges_of = [[self.edge_index[(a, b)] for k, a in enumerate(body) for b in body[k + 1:]] for body in bodies]
        evidence = np.array([self.edge_odds[es].sum() for es in edges_of]) if bodies else np.zeros(0)
        # The search decides the bodies joint by joint (joints of fewest candidate edges first,
        # the bodies of each most valuable first), so that every joint is soon closed: all its
        # bodies decided, its number of moving bodies final, and whether it must be a ground
        # pivot known (see _close).
        best = [max(ev - self.body_prior, ev - self.frame_prior)
                + sum(max(0.0, self.joint_odds[j]) for j in body) for ev, body in zip(evidence, bodies)]
        rank = np.empty(n, np.int64)
        rank[sorted(range(n), key=lambda j: (graph.degree[j], j))] = np.arange(n)
        order = sorted(range(len(bodies)), key=lambda i: (max(rank[j] for j in bodies[i]), -best[i]))
        self.bodies = [bodies[i] for i in order]
        self.body_edges = [edges_of[i] for i in order]
        # a binary link drawn as the frame is drawn (Candidates.edge_frame) is the frame or out
        frame_edges = candidates.edge_frame if candidates.edge_frame is not None else np.zeros(self.m, bool)
        self.frame_only = [len(es) == 1 and bool(frame_edges[es[0]]) for es in self.body_edges]
        self.evidence = [float(evidence[i]) for i in order]
        self.mask = [sum(1 << k for k in es) for es in self.body_edges]
        last = {j: b for b, body in enumerate(self.bodies) for j in body}
        self.closes = [[] for _ in self.bodies]
        for j, b in last.items():
            self.closes[b].append(j)
        # the other two edges of every triangle through an edge of the body and not inside it
        triangles = [[] for _ in self.bodies]
        for b, body in enumerate(self.bodies):
            inside = set(body)
            for (i, j) in ((a, c) for k, a in enumerate(body) for c in body[k + 1:]):
                for w in set(graph[i]) & set(graph[j]):
                    if w in inside:
                        continue
                    triangles[b].append((1 << self.edge_index[_pair(i, w)]) | (1 << self.edge_index[_pair(j, w)]))
        self.triangles = triangles
        self.triangle_edges = [functools.reduce(operator.or_, masks, 0) for masks in triangles]  # their edges
        # The bound (see _bound): a body's gain (evidence above its prior) split over its edges
        # (a body of E edges owes prior / E of each), and its cost (below the prior) split over
        # its joints; edge_value[b][e] is the most edge e can bring through a body from b on
        values = [float(evidence[i]) - self.body_prior for i in order]
        self.edge_value = [[0.0] * self.m for _ in range(len(self.bodies) + 1)]
        for b in range(len(self.bodies) - 1, -1, -1):
            row = self.edge_value[b]
            row[:] = self.edge_value[b + 1]
            if values[b] > 0:
                owed = self.body_prior / len(self.body_edges[b])
                for e in self.body_edges[b]:
                    row[e] = max(row[e], float(self.edge_odds[e]) - owed)
        self.edge_total = [sum(row) for row in self.edge_value]
        shares = [[] for _ in range(n)]
        for v, body in zip(values, self.bodies):
            for j in body:
                shares[j].append(max(0.0, -v) / len(body))
        two = [sorted(sh)[:2] + [np.inf] * (2 - min(len(sh), 2)) for sh in shares]
        self.joint_mask = [sum(1 << j for j in body) for body in self.bodies]
        # the joints of the bodies from b on
        self.joints_from = [0] * (len(self.bodies) + 1)
        for b in range(len(self.bodies) - 1, -1, -1):
            self.joints_from[b] = self.joints_from[b + 1] | self.joint_mask[b]
        # a joint on two bodies bears two shares; a ground pivot may bear one (at most max_ground)
        self.positive_odds = [max(0.0, float(w) - a - b) if np.isfinite(b) else 0.0
                              for w, (a, b) in zip(self.joint_odds, two)]
        # a tracer (tracer_prior) bears one share and pays the prior: what a joint of a plate
        # may bring that way, where it is more than as a pin
        self.plate_joints = {j for body in self.bodies if len(body) >= 3 for j in body}
        if self.tracer_prior is not None:
            for j in self.plate_joints:
                a = two[j][0]
                self.positive_odds[j] = max(self.positive_odds[j], float(self.joint_odds[j]) - a - self.tracer_prior)
        self.ground_odds = [max(0.0, float(w) - a) - t if np.isfinite(a) else 0.0
                            for w, (a, _), t in zip(self.joint_odds, two, self.positive_odds)]
        self.frame_relief = max(0.0, self.body_prior - self.frame_prior)
        # the bound's parts kept up to date along a branch (_dfs): what each edge of body b
        # brings from b on and from b + 1 on, what each joint brings, and the ground reliefs
        # best first (with, per b, the most any max_ground of those from b on could add)
        self.edge_steps = [[(e, self.edge_value[b][e], self.edge_value[b][e] - self.edge_value[b + 1][e])
                            for e in es] for b, es in enumerate(self.body_edges)]
        self.joints_value = sum(self.positive_odds[j] for j in range(n) if (self.joints_from[0] >> j) & 1)
        self.reliefs = sorted(((v, j) for j, v in enumerate(self.ground_odds) if v > 0), reverse=True)
        self.relief_from = [sum(sorted((v for v, j in self.reliefs if (self.joints_from[b] >> j) & 1),
                                       reverse=True)[:self.max_ground]) for b in range(len(self.bodies) + 1)]
        # the same steps' sums where no joint (no edge) of the body is taken yet, the common case
        self.closes_mask = [sum(1 << j for j in closes) for closes in self.closes]
        self.steps_in = [sum(value for _, value, _ in steps) for steps in self.edge_steps]
        self.steps_out = [sum(step for _, _, step in steps) for steps in self.edge_steps]
        self.closes_value = [sum(self.positive_odds[j] for j in closes) for closes in self.closes]
        self.body_value = [sum(self.positive_odds[j] for j in body) for body in self.bodies]
        self.body_odds = [sum(float(self.joint_odds[j]) for j in body) for body in self.bodies]
        self.joint_odds_array = self.joint_odds
        self.joint_odds = [float(v) for v in self.joint_odds]
        self._hold(held or Held())

    def terms(self, hyp: Hypothesis) -> dict[str, float]:
        """The parts of ``hyp``'s score, in :data:`TERMS`' order: its log posterior is
        ``joints + edges + pairs_out + support_in + support_out + ground`` less the priors
        (``moving`` bodies, ``frame``, ``tracers`` times theirs); the rest are counts and parts
        the score does not weigh (``plates``, ``pivots``, ``weak_joints``: the used joints'
        negative log-odds, ``pairs_out_count``). A tracer's joint and its plate's edges count
        as the search counts them: used."""
        present = hyp.edge_present.copy()
        for t, rest in hyp.tracers:
            for v in rest:
                present[self.edge_index[_pair(t, v)]] = True
        moving = [body for body in hyp.bodies if body != hyp.frame]
        used = sorted({j for body in hyp.bodies for j in body} | {t for t, _ in hyp.tracers})
        both = np.zeros(self.m, bool)
        if used:
            inside = np.zeros(self.n, bool)
            inside[used] = True
            both = inside[self.candidates.edges[:, 0]] & inside[self.candidates.edges[:, 1]]
        out = both & ~present
        odds = np.asarray(self.joint_odds, np.float64)[used]
        full = np.minimum(0.0, self.pair_base + self.support)
        return {
            "joints": float(odds.sum()), "edges": float(self.edge_base[present].sum()),
            "pairs_out": float(self.pair_base[out].sum()), "support_in": float(self.support[present].sum()),
            "support_out": float((full - self.pair_base)[out].sum()),
            "ground": float(self.ground_log_odds[list(hyp.ground)].sum()),
            "moving": float(len(moving)), "frame": float(hyp.frame is not None), "tracers": float(len(hyp.tracers)),
            "plates": float(sum(len(body) >= 3 for body in moving)), "pivots": float(len(hyp.ground)),
            "weak_joints": float(np.minimum(0.0, odds).sum()), "pairs_out_count": float(out.sum()),
        }

    def weights(self) -> dict[str, float]:
        """The score's weight of each of :meth:`terms`: its log posterior is their dot product."""
        return score_weights(self.body_prior, self.frame_prior, self.tracer_prior)

    def _hold(self, held: Held) -> None:
        """Where each held joint and edge is closed (its last body), to cut a branch there."""
        self.held = held
        unknown = [e for e in held.edges if tuple(e) not in self.edge_index]
        self.held_joints = set(held.joints) | set(held.ground) | {v for e in held.edges for v in e}
        self.held_mask = sum(1 << self.edge_index[tuple(e)] for e in held.edges if tuple(e) in self.edge_index)
        self.not_ground = set(held.not_ground)
        last_edge = {}
        for b, es in enumerate(self.body_edges):
            for e in es:
                last_edge[e] = b
        self.held_closes = [[] for _ in self.bodies]
        for e in (self.edge_index[tuple(e)] for e in held.edges if tuple(e) in self.edge_index):
            if e in last_edge:
                self.held_closes[last_edge[e]].append(e)
        in_body = {j for body in self.bodies for j in body}
        # a held joint or edge that no candidate body holds (or outside the candidates) can
        # never be taken: nothing meets the corrections
        self.impossible = bool(unknown) or bool(self.held_joints - in_body) or any(
            self.edge_index[tuple(e)] not in last_edge for e in held.edges if tuple(e) in self.edge_index)
        if self.held_joints & self.not_ground & set(held.ground):
            self.impossible = True

    def solve(self, k: int = 5) -> list[Hypothesis]:
        """The ``k`` best valid hypotheses (distinct edge sets), best first; fewer when fewer exist.

        Branch and bound over the bodies joint by joint (module docstring); a search that spends
        its node budget returns the best found and sets ``exhausted``.
        """
        self._found: dict[int, Hypothesis] = {}
        self._k = k
        if not self.bodies or self.impossible:
            return []
        # one frame of _dfs and one of _next per body decided, a few more per leaf
        limit = sys.getrecursionlimit()
        sys.setrecursionlimit(max(limit, 2 * len(self.bodies) + 200))
        try:
            return self._passes(k)
        finally:
            sys.setrecursionlimit(limit)

    def _passes(self, k: int) -> list[Hypothesis]:
        # the best case, the pivots' evidence included (a pass looks only this far below it)
        top = self._bound(0, 0, 0, False) + self.ground_cap
        worst = (sum(abs(v) for v in self.evidence) + float(np.abs(self.joint_odds).sum())
                 + len(self.bodies) * max(self.body_prior, self.frame_prior) - float(self.pair_cost.sum())
                 + float(np.abs(self.ground_log_odds).sum()) + (self.tracer_prior or 0.0) * len(self.plate_joints))
        step = 4.0
        while True:
            # a pass looks only above a floor (4 nats below the best case, then 8, 16, ...): the
            # body sets that score high but are invalid are met once, not under every other
            self._kth = top - step
            self._found = {h_key: h for h_key, h in self._found.items() if h.log_posterior > self._kth}
            self._floor = self._kth
            self._touch = [0] * self.n
            self._dfs(0, 0, 0, 0.0, [0] * self.n, 0, None, [], self.edge_total[0], self.joints_value)
            if len(self._found) >= k or self._floor < top - worst or self.exhausted:
                break
            step *= 2
        return sorted(self._found.values(), key=lambda h: -h.log_posterior)[:k]

    def _bound(self, b: int, used: int, touched: int, has_frame: bool) -> float:
        """The most the bodies from ``b`` on can add to a branch that took the ``used`` edges,
        the ``touched`` joints and (``has_frame``) a frame.

        Their score is ``sum_new_joints w_j + sum_new_bodies (e_b - prior)``. Split each body's
        ``e_b - prior`` into its gain ``max(0, e_b - prior)`` and its cost ``max(0, prior - e_b)``.
        The bodies share no edge, so their gains are at most the sum, over the edges not in
        ``used``, of the most each can bring through one body from ``b`` on (``edge_value``: a
        body's gain shared evenly by its edges). Their costs, shared evenly by their joints, and
        every new joint on at least two new bodies (a pin joins two), each new joint from the
        bodies from ``b`` on brings at most ``max(0, w_j - its two cheapest shares)``, and at
        most ``max_ground`` of them (ground pivots, which may sit on one body) what bearing one
        share only would add. Once more, while no frame is taken, the difference of the body
        and frame priors."""
        total = self.edge_total[b] + (0.0 if has_frame else self.frame_relief)
        row = self.edge_value[b]
        while used:
            low = used & -used
            total -= row[low.bit_length() - 1]
            used ^= low
        joints = self.joints_from[b] & ~touched
        relief = []
        while joints:
            low = joints & -joints
            j = low.bit_length() - 1
            total += self.positive_odds[j]
            if self.ground_odds[j] > 0:
                relief.append(self.ground_odds[j])
            joints ^= low
        if relief:
            total += sum(sorted(relief)[-self.max_ground:])
        return total

    def _dfs(self, b: int, used: int, touched: int, score: float, counts: list, moving: int, frame,
             chosen, edges: float, joints: float) -> None:
        """Decide body ``b`` (in as a moving body, in as the frame, or out) of a branch that took
        the ``used`` edges and the ``touched`` joints (those of its bodies, the frame's included).

        ``edges`` and ``joints`` are :meth:`_bound`'s edge and joint sums at this node, kept up
        to date from node to node in a few steps instead of summed anew."""
        self.nodes += 1
        if self.nodes > self.max_nodes:
            self.exhausted = True
            return
        if b == len(self.bodies):
            self._leaf(used, score, counts, moving, frame, chosen)
            return
        reach = score + edges + joints + (0.0 if frame is not None else self.frame_relief)
        if reach + self.relief_from[b] + self.ground_cap <= self._kth:
            return
        reach += self._relief(b, touched)
        if reach + self.ground_cap <= self._kth or (
                self.ground_gains and reach + self._ground_bound(self.joints_from[b] | touched) <= self._kth):
            return
        body, mask, positive = self.bodies[b], self.mask[b], self.positive_odds
        if used & mask:
            edges_out = edges - sum(step for e, _, step in self.edge_steps[b] if not (used >> e) & 1)
        else:
            edges_out = edges - self.steps_out[b]
        if touched & self.closes_mask[b]:
            joints_out = joints - sum(positive[j] for j in self.closes[b] if not (touched >> j) & 1)
        else:
            joints_out = joints - self.closes_value[b]
        if not (used & mask) and not (used & self.triangle_edges[b]
                                      and any(used & t == t for t in self.triangles[b])):
            if touched & self.joint_mask[b]:
                fresh = [j for j in body if not (touched >> j) & 1]
                gain = self.evidence[b] + sum(self.joint_odds[j] for j in fresh)
                joints_in = joints - sum(positive[j] for j in fresh)
            else:
                gain = self.evidence[b] + self.body_odds[b]
                joints_in = joints - self.body_value[b]
            edges_in = edges - self.steps_in[b]
            inside = touched | self.joint_mask[b]
            if self.partners:  # the conditional score: the pairs of used joints, certain once both are
                gain += self._pairs_cost(touched, inside)
            chosen.append(b)
            if not self.frame_only[b]:
                for j in body:
                    counts[j] += 1
                self._next(b, used | mask, inside, score + gain - self.body_prior, counts, moving + 1, frame, chosen,
                           edges_in, joints_in)
                for j in body:
                    counts[j] -= 1
            if frame is None:
                self._next(b, used | mask, inside, score + gain - self.frame_prior, counts, moving, body, chosen,
                           edges_in, joints_in)
            chosen.pop()
        self._next(b, used, touched, score, counts, moving, frame, chosen, edges_out, joints_out)

    def _ground_bound(self, joints: int) -> float:
        """The most the ground evidence can add to a hypothesis whose joints lie in ``joints``
        (a bit mask): the largest ``max_ground`` positive log-odds among them."""
        return _largest(self.ground_gains, joints, self.max_ground) if self.ground_gains else 0.0

    def _relief(self, b: int, touched: int) -> float:
        """:meth:`_bound`'s ground reliefs: the largest ``max_ground`` of the joints from ``b`` on
        that ``touched`` leaves out."""
        return _largest(self.reliefs, self.joints_from[b] & ~touched, self.max_ground)

    def _next(self, b: int, used, touched, score, counts, moving, frame, chosen, edges, joints) -> None:
        """Close the joints whose last body was ``b``, then go on to body ``b + 1``.

        A closed frame joint must carry a moving body. A closed joint on exactly one moving body
        is a free end (it must be a ground pivot). Appendix A's constraint 3 counts, for every
        joint k, the free ends that share a body with it (k itself included when it is one): two
        make a zero-DOF subgraph (a body pinned at two pivots, a dyad between two). Bodies
        decided later cannot lower that count: prune."""
        if frame:
            for j in self.closes[b]:
                if j in frame and counts[j] == 0:
                    return
        for e in self.held_closes[b]:
            if not (used >> e) & 1:
                return  # a held edge that no later body can take
        for j in self.closes[b]:
            if counts[j] == 0 and j in self.held_joints:
                return  # a held joint left unused (a frame joint is also on a moving body)
        touch = self._touch
        marks = []
        ok = True
        for j in self.closes[b]:
            if counts[j] != 1 or self._may_trace(j, chosen, frame):
                continue  # on two moving bodies, or perhaps a tracer (no pivot)
            for c in chosen:
                body = self.bodies[c]
                if body is not frame and j in body:
                    for k in body:
                        touch[k] += 1
                        marks.append(k)
                        ok &= touch[k] < 2
        if ok:
            self._dfs(b + 1, used, touched, score, counts, moving, frame, chosen, edges, joints)
        for k in marks:
            touch[k] -= 1

    def _leaf(self, used: int, score: float, counts: list, moving: int, frame, chosen) -> None:
        if used & self.held_mask != self.held_mask or moving < 3:
            return
        bodies = [self.bodies[b] for b in chosen if self.bodies[b] != frame]
        joints = sorted({j for body in bodies for j in body})
        frame_joints = set(frame or ())
        if any(counts[j] == 0 for j in frame_joints):
            return  # a frame pivot that carries no moving body
        g2 = 3 * moving - 2 * sum(len(body) for body in bodies) + 2 * len(joints) - self.dof
        if g2 % 2 or g2 // 2 > self.max_ground:
            return
        free = {j for j in joints if counts[j] == 1}
        options = [j for j in sorted(free) if self._may_trace(j, chosen, frame)]
        for size in range(min(len(options), MAX_TRACERS) + 1):
            for tracers in itertools.combinations(options, size):
                self._answer(used, score, bodies, joints, free, frame, frame_joints, g2 // 2, set(tracers))

    def _may_trace(self, j: int, chosen, frame) -> bool:
        """Whether the free end ``j`` may be a tracer: a marked point of its one moving body, a
        plate, that no other body joins there (a coupler point drawn like a pin), rather than a
        ground pivot. Only with a tracer prior; never a frame joint or a held one."""
        if self.tracer_prior is None or j not in self.plate_joints or j in self.held_joints or j in self.not_ground:
            return False
        if frame is not None and j in frame:
            return False
        return any(len(self.bodies[c]) >= 3 and j in self.bodies[c] and self.bodies[c] != frame for c in chosen)

    def _answer(self, used, score, bodies, joints, free, frame, frame_joints, g, tracers) -> None:
        """The leaf's hypothesis with the free ends ``tracers`` as tracers (their edges and the
        prior's nats taken out, Grübler's count unchanged: each leaves a plate of two or more
        joints) and every other free end a ground pivot."""
        plates = ()
        if tracers:
            plates = tuple((t, tuple(v for v in next(b for b in bodies if t in b) if v not in tracers))
                           for t in sorted(tracers))
            bodies = [tuple(v for v in body if v not in tracers) for body in bodies]
            if any(len(body) < 2 for body in bodies):
                return
            joints = [j for j in joints if j not in tracers]
            for j in tracers:
                used &= ~self.incident[j]
            score -= self.tracer_prior * len(tracers)
        old = self._found.get(used)
        reach = score + self._ground_bound(sum(1 << j for j in joints))
        if reach <= self._kth or (old is not None and old.log_posterior > reach + TIE):
            return
        forced = tuple(sorted((free - tracers) | frame_joints | set(self.held.ground)))
        if self.not_ground.intersection(forced) or not self.held_joints <= set(joints) | frame_joints:
            return
        if g < max(2, len(forced)):
            return
        if self.ground_evidence:  # the most the pivots can bring: the forced ones and the best others
            odds = self.ground_log_odds
            others = sorted((odds[j] for j in joints if j not in forced and j not in self.not_ground), reverse=True)
            extra = g - len(forced)
            reach = score + float(odds[list(forced)].sum()) + float(sum(others[:extra]))
            if len(others) < extra or reach <= self._kth or (old is not None and old.log_posterior > reach + TIE):
                return
        hyp = self._valid(used, score, bodies, frame, joints, forced, g)
        if hyp is None or hyp.log_posterior <= self._kth:  # its pivots' evidence brought it below
            return
        hyp = replace(hyp, tracers=plates) if plates else hyp
        if (old is None or hyp.log_posterior > old.log_posterior + TIE
                                or (hyp.log_posterior >= old.log_posterior - TIE and self._lower(hyp) > self._lower(old))):
            # one answer per edge set: the most probable; of equals (the same loop with another
            # link as the drawn frame), the one whose pivots lie lowest in the image
            self._found[used] = hyp
            if len(self._found) >= self._k:
                self._kth = max(self._floor, sorted(h.log_posterior for h in self._found.values())[-self._k])

    def _pairs_cost(self, touched: int, inside: int) -> float:
        """The conditional score's ``log(1 - q)`` of the candidate edges whose joints are both in
        ``inside`` and not both in ``touched``: what a branch that uses the joints ``inside``
        pays for certain, whatever its later bodies (the used joints only grow)."""
        total, fresh = 0.0, inside & ~touched
        while fresh:
            low = fresh & -fresh
            j = low.bit_length() - 1
            fresh ^= low
            for k, cost in self.partners[j]:
                # each pair once: with a joint touched before, or with a fresh one after j
                if (touched >> k) & 1 or (fresh >> k) & 1:
                    total += cost
        return total

    def _lower(self, hyp: Hypothesis) -> float:
        return float(self.candidates.joints[list(hyp.ground), 1].mean())

    def _valid(self, used, score, bodies, frame, joints, forced, g) -> Hypothesis | None:
        present = np.array([(used >> e) & 1 for e in range(self.m)], bool)
        edges = [tuple(int(v) for v in self.candidates.edges[e]) for e in np.flatnonzero(present)]
        if not nx.is_connected(nx.Graph(edges)):
            return None
        moving_edges = [e for e in edges if not (frame and e[0] in frame and e[1] in frame)]
        if self.constraints == "graph" and not graph_theoretic_constraints(self.n, moving_edges).all():
            return None
        index = {c: k for k, c in enumerate(joints)}
        local = [(index[i], index[j]) for i, j in edges]
        C = np.zeros((len(joints), len(bodies)), np.int64)
        for c, body in enumerate(bodies):
            C[[index[j] for j in body], c] = 1
        evidence = self.ground_log_odds[joints] if self.ground_evidence else None
        ground = lowest_ground_set(self.candidates.joints[joints], local, C,
                                   tuple(index[j] for j in forced), g, self.dof,
                                   exclude=tuple(index[j] for j in self.not_ground if j in index), evidence=evidence)
        if ground is None:
            return None
        pivots = tuple(joints[v] for v in ground)
        return Hypothesis(present, tuple(bodies) + ((frame,) if frame else ()), frame, pivots,
                          float(score + self.ground_log_odds[list(pivots)].sum()))


def score_weights(body_prior: float, frame_prior: float, tracer_prior: float | None) -> dict[str, float]:
    """The weight of each of :data:`TERMS` in the log posterior of the search with these priors."""
    return {**dict.fromkeys(TERMS, 0.0), **dict.fromkeys(SCORE_TERMS, 1.0), "moving": -float(body_prior),
            "frame": -float(frame_prior), "tracers": -float(tracer_prior or 0.0)}


def rerank_order(terms: list[dict[str, float]], weights: dict[str, float]) -> tuple[list[int], list[float]]:
    """The answers whose score parts are ``terms`` (best first by the score) ordered by the sum of
    ``weights`` times their parts (a part not named weighs 0; ties keep the score's order): the
    order and each one's sum, in that order (``optimizer.rerank``)."""
    sums = [sum(weights.get(k, 0.0) * t[k] for k in TERMS) for t in terms]
    order = sorted(range(len(terms)), key=lambda i: -sums[i])
    return order, [sums[i] for i in order]


def _largest(values: list[tuple[float, int]], joints: int, count: int) -> float:
    """The sum of the first ``count`` of ``values`` ``[(value, joint)]`` (best first) whose joint
    is in ``joints`` (a bit mask)."""
    total, taken = 0.0, 0
    for value, j in values:
        if (joints >> j) & 1:
            total += value
            taken += 1
            if taken == count:
                break
    return total


def _pair(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)


def exact_optimize(candidates: Candidates, config: "OptimizerConfig", seed: int = 0,
                   held: Held | None = None, near=None) -> OptimizationResult:
    """h3 by the exact engine: the ``config.k_best`` most probable mechanisms, best first.

    Deterministic (``seed`` is recorded only, or seeds the fallback); one :class:`RunResult` holds
    the answers. Where the budget :data:`MAX_NODES` runs out before ``k_best`` valid mechanisms
    are found (dense candidate graphs of many confident false joints), the search runs again on the
    6 and on the 8 most probable candidate joints alone (:data:`STRONGEST`) and their answers
    are merged with those found by log posterior; where none finds one NSGA-II (:data:`FALLBACK_ENGINE`, five
    runs, its default ordering) gives the answers. ``extra["fallback"]`` says which
    ("strongest", "fast"). Where no hypothesis meets the constraints at all, the one
    answer is the evidence alone, marked infeasible: every candidate edge more likely true
    than not (the single most likely one where none is), pivots by the frame-body rule, so the
    user starts from what the detectors saw. ``extra`` records each answer's log posterior, the
    search nodes and whether the budget ran out (then the answers are the best found, not
    proven best).

    ``held``: a user's corrections (:class:`Held`), honoured by every answer. NSGA-II cannot
    hold them inside its search, so where it answers only its answers that take every held joint
    and edge are kept, their pivots corrected by the held marks; where nothing is left, the one
    answer is the evidence with the held edges added and the held pivots marked, infeasible.

    ``near``: candidate joints (those of the answers a user is correcting). Where the budgets run
    out, the search is also run, exactly, on the candidates restricted to these and the held
    joints, and the answers of both are merged by log posterior (one formula: only the used
    candidates count, so the scores compare); only where neither finds a valid mechanism do the
    fallbacks above answer. ``extra["near"]`` counts the answers that came from the restricted search.

    ``config.rerank``: the search finds its ``rerank_pool`` best (at least ``k_best``), which are
    then ordered by the weighted sum of their score parts (:meth:`ExactSearch.terms`, the weights
    fitted by ``bench/study_ranker.py fit``; ``extra["rerank"]`` holds the sums), and the first
    ``k_best`` kept; ``extra["log_posterior"]`` still holds the search's own scores.
    """
    t0 = time.perf_counter()
    held = held or Held()
    solutions: list[Solution] = []
    extra: dict = {"log_posterior": [], "terms": [], "nodes": 0, "exhausted": False}
    if candidates.num_joints >= 2 and len(candidates.edges):
        search = ExactSearch(candidates, config.body_prior, config.frame_prior, config.dof,
                             config.max_body_joints, config.constraints, max_nodes=MAX_NODES,
                             held=held, pair_given_joints=_given_joints(candidates, config),
                             ground_probability=_ground(candidates, config), tracer_prior=config.tracer_prior,
                             pair_support=_support(candidates, config))
        problem = StructureProblem(candidates, config.constraints, config.min_joint_distance)
        pool = max(config.k_best, config.rerank_pool) if config.rerank else config.k_best
        scored = [(hyp.log_posterior, hypothesis_solution(problem, hyp), search.terms(hyp))
                  for hyp in search.solve(pool)]
        extra.update(nodes=search.nodes, exhausted=search.exhausted)
        if search.exhausted and near is not None:
            local = _near_search(candidates, config, held, near)
            seen = {candidate_edges(sol) for _, sol, _ in scored}
            fresh = [t for t in local if candidate_edges(t[1]) not in seen]
            scored = sorted(scored + fresh, key=lambda t: -t[0])[:pool]
            extra["near"] = sum(any(sol is f[1] for f in fresh) for _, sol, _ in scored)
        if len(scored) < pool and search.exhausted:
            # the budget ran out before k valid mechanisms: the searches on the most probable
            # joints alone, their answers merged with those found by log posterior (each may run
            # out too, and then its answers are not the best it holds), then the paper's search
            order = np.argsort(-search.joint_odds_array, kind="stable")
            merged: dict = {candidate_edges(t[1]): t for t in scored}
            found = len(merged)
            for size in STRONGEST:
                for t in _near_search(candidates, config, held, order[:size]):
                    key = candidate_edges(t[1])
                    if key not in merged or t[0] > merged[key][0] + TIE:
                        merged[key] = t
            scored = sorted(merged.values(), key=lambda t: -t[0])[:pool]
            if len(merged) > found:
                extra["fallback"] = "strongest"
        if config.rerank:
            order, ranks = rerank_order([terms for _, _, terms in scored], config.rerank)
            scored = [scored[i] for i in order[:config.k_best]]
            extra["rerank"] = ranks[:config.k_best]
        solutions = [sol for _, sol, _ in scored]
        extra["log_posterior"] = [lp for lp, _, _ in scored]
        extra["terms"] = [terms for _, _, terms in scored]
        if not solutions and search.exhausted:
            fallback = optimize(candidates, replace(config, engine=FALLBACK_ENGINE), seed)
            solutions = [h for h in (held_solution(s, held) for s in fallback.solutions) if h is not None]
            extra["fallback"] = FALLBACK_ENGINE
        if not solutions:
            solutions.append(evidence_solution(problem, search.edge_odds, held, search.edge_index))
    seconds = time.perf_counter() - t0
    run = RunResult(int(seed), tuple(solutions), seconds, len(solutions), len(solutions))
    return OptimizationResult(tuple(solutions), (run,), int(seed), config.constraints, "exact",
                              "log_posterior", extra)


def _given_joints(candidates: Candidates, config) -> np.ndarray | None:
    """The edges' probabilities given their joints where ``optimizer.edge_evidence`` asks for
    the conditional score and the candidates have them (:func:`linknet.pipeline.with_given_joints`)."""
    return candidates.edge_given_joints if config.edge_evidence == "conditional" else None


def _support(candidates: Candidates, config) -> np.ndarray | None:
    """Each edge's support for its joints where the conditional score has it
    (:func:`linknet.pipeline.with_given_joints`, ``optimizer.pair_support``)."""
    return candidates.edge_support if _given_joints(candidates, config) is not None else None


def _ground(candidates: Candidates, config) -> np.ndarray | None:
    """The joints' probabilities of being ground pivots where ``optimizer.ground_evidence`` asks
    for them and the candidates have them (:func:`linknet.pipeline.with_ground`)."""
    return candidates.ground_probability if config.ground_evidence else None


def _near_search(candidates: Candidates, config, held: Held, near) -> list[tuple[float, Solution, dict]]:
    """The exact search on the candidates restricted to the joints ``near`` and the held ones:
    ``(log posterior, solution in the full candidates' indices, its terms)``, best first."""
    keep = sorted({int(j) for j in near} | set(held.joints) | set(held.ground) | {v for e in held.edges for v in e})
    index = {c: k for k, c in enumerate(keep)}
    sub = candidates.subset(keep)
    if sub.num_joints < 2 or not len(sub.edges):
        return []
    local = Held(frozenset(index[j] for j in held.joints), frozenset((index[i], index[j]) for i, j in held.edges),
                 frozenset(index[j] for j in held.ground), frozenset(index[j] for j in held.not_ground if j in index))
    search = ExactSearch(sub, config.body_prior, config.frame_prior, config.dof, config.max_body_joints,
                         config.constraints, max_nodes=MAX_NODES, held=local, pair_given_joints=_given_joints(sub, config),
                         ground_probability=_ground(sub, config), tracer_prior=config.tracer_prior,
                         pair_support=_support(sub, config))
    problem = StructureProblem(candidates, config.constraints, config.min_joint_distance)
    out = []
    for hyp in search.solve(config.k_best):
        edges = {(keep[i], keep[j]) for i, j in (sub.edges[e] for e in np.flatnonzero(hyp.edge_present))}
        present = np.array([tuple(e) in edges for e in candidates.edges.tolist()], bool)
        tracers = tuple((keep[t], tuple(keep[v] for v in rest)) for t, rest in hyp.tracers)
        solution = edge_solution(problem, present, tuple(keep[g] for g in hyp.ground), True)
        out.append((hyp.log_posterior, with_tracers(solution, tracers, candidates.joints), search.terms(hyp)))
    return out


def held_solution(solution: Solution, held: Held) -> Solution | None:
    """``solution`` if it takes every held joint and edge (None if not), its pivots corrected
    by the held marks."""
    edges = candidate_edges(solution)
    used = set(solution.candidate_joints)
    if not (set(held.edges) <= edges and (set(held.joints) | set(held.ground)) <= used):
        return None
    if not (held.ground or held.not_ground):
        return solution
    lk, cj = solution.linkage, solution.candidate_joints
    ground = {g for g in lk.ground if cj[g] not in held.not_ground} | {k for k, c in enumerate(cj) if c in held.ground}
    return replace(solution, linkage=Linkage(lk.joints, lk.edges, ground))


def evidence_solution(problem: StructureProblem, edge_odds: np.ndarray, held: Held | None = None,
                      edge_index: dict | None = None) -> Solution:
    """The infeasible answer of the evidence alone (see :func:`exact_optimize`), with the held
    edges present and the held pivots (on a present edge) ground."""
    present = np.asarray(edge_odds) > 0
    held = held or Held()
    for e in held.edges:
        if edge_index and tuple(e) in edge_index:
            present[edge_index[tuple(e)]] = True
    if not present.any():
        present[int(np.argmax(edge_odds))] = True
    solution = edge_solution(problem, present, None, feasible=False)
    if not (held.ground or held.not_ground):
        return solution
    lk, cj = solution.linkage, solution.candidate_joints
    ground = {g for g in lk.ground if cj[g] not in held.not_ground} | {k for k, c in enumerate(cj) if c in held.ground}
    return replace(solution, linkage=Linkage(lk.joints, lk.edges, ground))


def hypothesis_solution(problem: StructureProblem, hyp: Hypothesis) -> Solution:
    """A :class:`Solution` of a hypothesis, with the paper's five objectives of its edges and
    its tracers as extra points on their bodies."""
    return with_tracers(edge_solution(problem, hyp.edge_present, hyp.ground, feasible=True), hyp.tracers,
                        problem.candidates.joints)


def with_tracers(solution: Solution, tracers, xy: np.ndarray) -> Solution:
    """``solution`` with the ``tracers`` ``[(candidate joint, its plate's other joints)]`` (at the
    candidates' positions ``xy``) as extra points on the bodies that hold their plates."""
    if not tracers:
        return solution
    index = {c: k for k, c in enumerate(solution.candidate_joints)}
    bodies = [set(b) for b in solution.linkage.bodies]
    on = tuple(next(k for k, b in enumerate(bodies) if {index[v] for v in rest} <= b) for _, rest in tracers)
    return replace(solution, extra_points=np.asarray([xy[t] for t, _ in tracers], np.float64).reshape(-1, 2),
                   extra_point_bodies=on)


def edge_solution(problem: StructureProblem, present: np.ndarray, ground, feasible: bool) -> Solution:
    """The :class:`Solution` of the candidate edges ``present`` ``(M,)``: its own joints, the
    paper's five objectives, and the pivots ``ground`` (candidate indices; None: the frame-body
    rule of :func:`~linknet.structure.optimize.infer_ground`)."""
    used = (present[None, :].astype(np.float32) @ problem.incidence) > 0
    f = problem._objectives(Phenotype(used, used, present[None, :]))[0]
    keep = np.flatnonzero(used[0])
    index = {int(c): k for k, c in enumerate(keep)}
    edges = [(index[int(i)], index[int(j)]) for i, j in problem.edges[present]]
    joints = problem.candidates.joints[keep]
    pivots = (infer_ground(joints, edges, "single_clique_or_frame_body") if ground is None
              else [index[g] for g in ground])
    return Solution(Linkage(joints, edges, pivots), tuple(int(k) for k in keep), feasible, objectives_dict(f))


ENGINES.register("exact", Engine(exact_optimize, direct=True, drawn_frames=True))
