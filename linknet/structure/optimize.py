"""Structure optimization h3 (section 5.3): NSGA-II over sub-graphs of the candidate graph.

The stages, in the paper's order:

1. Genotype (Figure 9): N joint bits, then N(N-1)/2 edge bits, the upper triangle of the
   adjacency matrix row by row. Bits of pairs the body detector did not propose are carried but
   never count.
2. Masking (5.3.1): for fitness an edge counts only when its gene and both joint genes are on and
   the pair is a candidate connection; a joint counts only when a counted edge touches it.
   Crossover and mutation act on the unmasked bits.
3. Objectives (5.3.2), all minimised: ``f1 = -joint_likelihood`` (Eq. 5), ``f2 =
   -connection_likelihood`` (Eq. 6), ``f3 = residual_joints``, ``f4 = residual_connections`` (mean
   confidence of the candidates left unused; 0 when none is left), ``f5 = -feasibility`` (the
   fraction of the four mechanical constraints of :mod:`linknet.structure.constraints` satisfied). An
   individual with no counted edge gets the worst value of every objective (0, 0, 1, 1, 0), so it
   is weakly dominated by every other individual and never preferred.
4. NSGA-II with the parameters of Table 2 (population 200 N, as many offspring, 20 generations,
   uniform crossover 0.9, bit-flip mutation 0.1 per gene, tournaments of 0.02 of the population
   won by lower front rank then larger crowding distance), ``runs`` independent runs with
   recorded seeds. Two NSGA-II engines: ``fast`` (one batched numpy loop around pymoo's own
   non-dominated sorting and its crowding distance, the latter computed for all fronts at once
   and bit for bit, the population evaluated at once, repeated phenotypes evaluated once) and ``pymoo`` (stock ``pymoo.algorithms.moo.nsga2.NSGA2`` with the
   same operators and objectives, the reference). A third engine of :data:`ENGINES`, ``exact``
   (:mod:`linknet.structure.exact`), replaces the whole stage: the k most probable mechanisms
   under calibrated evidence, by branch and bound.
5. Output: the distinct phenotypes (after masking) of the final first front, best first by the
   ordering rule :data:`DEFAULT_ORDERING` (the paper states none; the rules of
   :data:`ORDERING_RULES` were compared by measured top-1 accuracy on candidates made from labels,
   see bench/bench_optimize.py), each a :class:`~linknet.candidates.Solution` with bodies
   (maximal cliques) and inferred ground pivots (:func:`infer_ground`).

Confidence normalisation. Detector confidences are SVM distances on any scale. Each family is
mapped to [0, 1] by ``max(s, 0) / max_k max(s_k, 0)`` (per image; all ones when no confidence is
positive). Because f1-f4 are averages, a positive rescaling of either family rescales the
objective and leaves Pareto dominance, crowding distance (normalised by the front's range) and the
ordering unchanged; dividing by the maximum only fixes the units in which the objectives are
reported and summed by the ordering rule, so they do not depend on the detector's scale.
Negative distances (rejected by the detector) count as zero evidence.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting
from pymoo.util.randomized_argsort import randomized_argsort

from linknet.candidates import OBJECTIVE_NAMES, Candidates, Solution
from linknet.errors import LinknetError
from linknet.mechanics.kinematics import kinematic_dof
from linknet.mechanics.linkage import Linkage
from linknet.registry import Registry
from linknet.structure.constraints import GraphConstraintEvaluator, NaiveConstraintEvaluator, clique_matrices

if TYPE_CHECKING:  # linknet.config imports this module's registries
    from linknet.config import OptimizerConfig

# ---------------------------------------------------------------------------------------------
# 1-3. Genotype, masking, objectives


def genotype_length(num_joints: int) -> int:
    """``N + N (N - 1) / 2`` (Figure 9c)."""
    return num_joints + num_joints * (num_joints - 1) // 2


def edge_gene(num_joints: int, i, j):
    """Gene index of the pair ``(i, j)``, ``i < j``: N plus its row-major upper-triangle index."""
    i, j = np.asarray(i), np.asarray(j)
    return num_joints + i * num_joints - i * (i + 1) // 2 + (j - i - 1)


def normalised_confidence(values) -> np.ndarray:
    """The module's rule: ``max(s, 0) / max(max(s, 0))``, all ones when no value is positive."""
    s = np.clip(np.asarray(values, np.float64), 0.0, None)
    top = s.max() if len(s) else 0.0
    return s / top if top > 0 else np.ones_like(s)


@dataclass(frozen=True, eq=False)
class Phenotype:
    """Masked individuals (section 5.3.1).

    Shape: ``joint_on`` ``(P, N)`` (joint genes as stored), ``joint_used`` ``(P, N)`` (joints that
    count), ``edge_present`` ``(P, M)`` (candidate connections that count), all bool.
    """

    joint_on: np.ndarray
    joint_used: np.ndarray
    edge_present: np.ndarray


class StructureProblem:
    """The five objectives of section 5.3.2 for one image's candidates, vectorised.

    Args:
        candidates: the joints and connections from the vision stages.
        constraints: ``"graph"`` (GRAPH-THEORETIC) or ``"naive"`` (NAIVE) for f5.
        min_joint_distance: the NAIVE constraint iv, in pixels.
    """

    def __init__(self, candidates: Candidates, constraints: str = "graph",
                 min_joint_distance: float = 20.0):
        if candidates.num_joints < 2 or len(candidates.edges) == 0:
            raise LinknetError("the optimizer needs at least two candidate joints and one "
                               "candidate connection")
        self.candidates = candidates
        self.num_joints = n = candidates.num_joints
        self.edges = candidates.edges
        self.n_var = genotype_length(n)
        self.edge_genes = edge_gene(n, self.edges[:, 0], self.edges[:, 1])
        self.joint_score = normalised_confidence(candidates.joint_confidence)
        self.edge_score = normalised_confidence(candidates.edge_confidence)
        # joint-edge incidence, to find the joints a set of counted edges touches
        self.incidence = np.zeros((len(self.edges), n), np.float32)
        self.incidence[np.arange(len(self.edges)), self.edges[:, 0]] = 1
        self.incidence[np.arange(len(self.edges)), self.edges[:, 1]] = 1
        self.constraints = constraints
        if constraints == "graph":
            self.graph = GraphConstraintEvaluator(n, self.edges)
        elif constraints == "naive":
            self.naive = NaiveConstraintEvaluator(candidates.joints, self.edges, min_joint_distance)
        else:
            raise LinknetError(f"unknown constraints {constraints!r} (expected 'graph' or 'naive')")
        self.evaluations = 0
        self.distinct_evaluations = 0

    def phenotype(self, genes: np.ndarray) -> Phenotype:
        """Masking of section 5.3.1. Shape: ``genes`` ``(P, L)`` bool."""
        n, e = self.num_joints, self.edges
        joint_on = genes[:, :n]
        present = genes[:, self.edge_genes] & joint_on[:, e[:, 0]] & joint_on[:, e[:, 1]]
        used = (present.astype(np.float32) @ self.incidence) > 0
        return Phenotype(joint_on, used, present)

    def fitness_bits(self, ph: Phenotype) -> np.ndarray:
        """``(P, B)`` bool: the bits that determine an individual's fitness (its cache key)."""
        if self.constraints == "graph":
            return ph.edge_present
        return np.concatenate([ph.edge_present, ph.joint_on], axis=1)

    def evaluate(self, genes: np.ndarray) -> np.ndarray:
        """``(P, 5)`` minimised objectives, each distinct phenotype evaluated once.

        Shape: ``genes`` ``(P, L)`` bool.
        """
        return self.evaluate_runs([genes])[0][0]

    def evaluate_runs(self, genes: list[np.ndarray]) -> tuple[list[np.ndarray], list[int]]:
        """The objectives of the populations of several independent runs, evaluated at once.

        Each distinct phenotype of the union is evaluated once; the objectives of a phenotype do
        not depend on the batch it is evaluated in (they are rounded, see :meth:`_objectives`),
        so a run's objectives equal those it would get alone.

        Shape: ``genes[r]`` ``(P_r, L)`` bool. Returns ``(F, distinct)``: ``F[r]`` ``(P_r, 5)``,
        and ``distinct[r]`` the number of distinct phenotypes among run r's rows.
        """
        sizes = [len(g) for g in genes]
        stacked = np.concatenate([np.asarray(g, bool).reshape(-1, self.n_var) for g in genes])
        ph = self.phenotype(stacked)
        first, inverse = unique_rows(self.fitness_bits(ph))
        self.evaluations += len(stacked)
        self.distinct_evaluations += len(first)
        sub = Phenotype(ph.joint_on[first], ph.joint_used[first], ph.edge_present[first])
        F = self._objectives(sub)[inverse.ravel()]
        bounds = np.cumsum([0] + sizes)
        distinct = [_count_distinct(inverse[a:b], len(first)) for a, b in zip(bounds[:-1], bounds[1:])]
        return [F[a:b] for a, b in zip(bounds[:-1], bounds[1:])], distinct

    def _objectives(self, ph: Phenotype) -> np.ndarray:
        used, present = ph.joint_used, ph.edge_present
        uf, pf = used.astype(np.float64), present.astype(np.float64)
        n_used, n_edges = uf.sum(1), pf.sum(1)
        n_unused, n_left = self.num_joints - n_used, len(self.edges) - n_edges
        with np.errstate(invalid="ignore", divide="ignore"):
            f1 = -(uf @ self.joint_score) / n_used
            f2 = -(pf @ self.edge_score) / n_edges
            f3 = np.where(n_unused > 0, ((1 - uf) @ self.joint_score) / n_unused, 0.0)
            f4 = np.where(n_left > 0, ((1 - pf) @ self.edge_score) / n_left, 0.0)
        f5 = -self.satisfied(ph).mean(axis=1)
        # rounded so that one phenotype scores exactly the same in batches of any shape
        F = np.round(np.stack([f1, f2, f3, f4, f5], axis=1), 12)
        F[n_edges == 0] = EMPTY_OBJECTIVES
        return F

    def satisfied(self, ph: Phenotype) -> np.ndarray:
        """``(P, 4)`` bool: which mechanical constraints each masked individual satisfies."""
        if self.constraints == "naive":
            return self.naive(ph.joint_on, ph.joint_used, ph.edge_present)
        p, n = ph.joint_used.shape
        adjacency = np.zeros((p, n, n), np.float32)
        e = self.edges
        adjacency[:, e[:, 0], e[:, 1]] = ph.edge_present
        adjacency[:, e[:, 1], e[:, 0]] = ph.edge_present
        return self.graph(ph.joint_used, ph.edge_present, adjacency)


def _count_distinct(labels: np.ndarray, n_labels: int) -> int:
    """How many distinct values ``labels`` (in ``range(n_labels)``) holds (``np.unique``'s count
    without its sort)."""
    seen = np.zeros(n_labels, bool)
    seen[labels.ravel()] = True
    return int(seen.sum())


def unique_rows(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(first, inverse)`` of the distinct rows of a 2-D array, rows in sorted order.

    ``A[first]`` are the distinct rows and ``A[first][inverse] == A``. Bool rows are packed into
    64-bit words first; rows are sorted with ``lexsort`` on their columns, which is far faster
    than numpy's ``unique(axis=0)`` on byte strings.
    """
    A = _row_words(A)
    if len(A) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    # one key: a stable argsort is the same permutation as lexsort, and faster
    order = np.argsort(A[:, 0], kind="stable") if A.shape[1] == 1 else np.lexsort(A.T[::-1])
    s = A[order]
    new = np.ones(len(A), bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    return _groups(order, new)


def equal_rows(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(first, inverse)`` grouping the equal rows of a 2-D bool or float array, as
    :func:`unique_rows` does, but the groups in no particular order: ``first[g]`` is the earliest
    row of group g and ``A[first][inverse] == A``.

    Each row is hashed to one word (float rows by their bits, ``-0.0`` as ``0.0``), the words are
    sorted, and the grouping is checked row by row; where two different rows share a hash it
    falls back to :func:`unique_rows`, so the groups are always exact.
    """
    if A.dtype == np.float64:
        W = np.ascontiguousarray(A + 0.0).view(np.uint64)  # + 0.0: the two zeros are equal rows
    else:
        W = _row_words(A)
    if len(W) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    h = W[:, 0] * _ROW_HASH[0]
    for k in range(1, W.shape[1]):
        h = (h ^ (W[:, k] * _ROW_HASH[k % len(_ROW_HASH)])) * _ROW_HASH[-1]
    order = np.argsort(h)
    hs = h[order]
    new = np.ones(len(h), bool)
    new[1:] = hs[1:] != hs[:-1]
    _, inverse = _groups(order, new)
    first = np.minimum.reduceat(order, np.flatnonzero(new))  # each group's earliest row
    if not np.array_equal(W[first][inverse], W):
        first, inverse = unique_rows(A)
    return first, inverse


# odd multipliers of the row hash of equal_rows (fixed: the grouping never depends on them)
_ROW_HASH = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9,
                      0xD6E8FEB86659FD93, 0xFF51AFD7ED558CCD], np.uint64)


def _row_words(A: np.ndarray) -> np.ndarray:
    # bool rows packed into 64-bit words
    if A.dtype != bool:
        return A
    packed = np.packbits(A, axis=1)
    words = np.zeros((len(packed), -(-packed.shape[1] // 8) * 8), np.uint8)
    words[:, :packed.shape[1]] = packed
    return words.view(np.uint64)


def _groups(order: np.ndarray, new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # (first, inverse) from a sort order and where in it each new group starts
    group = np.cumsum(new) - 1
    inverse = np.empty(len(order), np.int64)
    inverse[order] = group
    return order[new], inverse


# the worst value of every objective: no evidence used, all evidence left, no constraint met
EMPTY_OBJECTIVES = np.array([0.0, 0.0, 1.0, 1.0, 0.0])

# ---------------------------------------------------------------------------------------------
# 4. NSGA-II engines


@dataclass(frozen=True)
class NSGA2Parameters:
    """Table 2: population ``mu`` (200 N), offspring ``lambda = mu``, generations, uniform
    crossover and bit-flip mutation probabilities, tournament size ``k = 0.02 mu``."""

    population: int
    generations: int = 20
    crossover_prob: float = 0.9
    mutation_prob: float = 0.1
    tournament: int = 2

    @classmethod
    def from_config(cls, config: OptimizerConfig, num_joints: int) -> "NSGA2Parameters":
        pop = max(4, config.population_factor * num_joints)
        return cls(pop, config.generations, config.crossover_prob, config.mutation_prob,
                   max(2, int(round(config.tournament_fraction * pop))))


def rank_and_crowding(F: np.ndarray, n_survive: int, rng: np.random.Generator):
    """NSGA-II survival with pymoo's compiled non-dominated sorting and its crowding distance.

    Returns ``(survivors, rank, crowding)``: indices into ``F`` and the front rank and crowding
    distance of each survivor, as ``pymoo``'s ``RankAndCrowding`` assigns them (the last front is
    cut by crowding distance with random ties). Equal objective vectors share a front, so only
    the distinct vectors are sorted; the crowding distances of all the fronts that survive (every
    survivor's is needed by the tournaments) are computed at once by :func:`front_crowding`.
    """
    first, inverse = equal_rows(F)
    _, distinct_rank = NonDominatedSorting().do(F[first], return_rank=True)
    rank_all = distinct_rank[inverse]
    by_rank = np.argsort(rank_all, kind="stable")
    sorted_rank = rank_all[by_rank]
    bounds = np.searchsorted(sorted_rank, np.arange(sorted_rank[-1] + 2))
    # the last front needed: the first whose end reaches n_survive
    last = min(int(np.searchsorted(bounds[1:], n_survive)), len(bounds) - 2)
    start, end = bounds[last], bounds[last + 1]
    survivors, ranks = by_rank[:end], sorted_rank[:end]
    crowd = front_crowding(F[survivors], ranks)
    if end > n_survive:
        keep = start + randomized_argsort(crowd[start:], method="numpy", order="descending",
                                          random_state=rng)[:n_survive - start]
        cut = np.concatenate([np.arange(start), keep])
        survivors, ranks, crowd = survivors[cut], ranks[cut], crowd[cut]
    return survivors, ranks, crowd


def front_crowding(F: np.ndarray, front: np.ndarray) -> np.ndarray:
    """Crowding distance of each point within its front, all fronts in one pass.

    Bit for bit pymoo's ``calc_crowding_distance`` applied to each front alone (the same
    operations in the same order): per objective the front is sorted stably, each point's gaps
    to its neighbours are divided by the front's range (a boundary point's outer gap is
    infinite, a constant objective contributes 0), and the gaps are summed over the objectives
    and divided by their number. Fronts of at most two points get infinity, as in pymoo.

    Shape: ``F`` ``(P, M)``, ``front`` ``(P,)`` the front of each row, non-decreasing; returns
    ``(P,)``.
    """
    F = np.asarray(F, np.float64)
    n, m = F.shape
    if n == 0:
        return np.zeros(0)
    is_first = np.ones(n, bool)
    is_first[1:] = front[1:] != front[:-1]
    is_last = np.ones(n, bool)
    is_last[:-1] = is_first[1:]
    starts = np.flatnonzero(is_first)
    sizes = np.diff(np.append(starts, n))
    segment = np.cumsum(is_first) - 1
    seg_start, seg_end = starts[segment], (starts + sizes - 1)[segment]
    # one objective a row (contiguous sorts); per objective a stable sort by value, then a stable
    # sort by front: pymoo's stable sort of each front alone (int16 fronts sort by radix)
    FT = np.ascontiguousarray(F.T)
    by_value = np.argsort(FT, axis=1, kind="stable")
    small = front.astype(np.int16) if front[-1] < 2**15 else front
    order = np.take_along_axis(by_value, np.argsort(small[by_value], axis=1, kind="stable"), axis=1)
    v = np.take_along_axis(FT, order, axis=1)
    gap = np.empty((m, n + 1))
    gap[:, 1:-1] = v[:, 1:] - v[:, :-1]
    gap[:, 0] = gap[:, -1] = np.inf
    last, nxt = gap[:, :-1].copy(), gap[:, 1:].copy()
    last[:, is_first], nxt[:, is_last] = np.inf, np.inf
    norm = v[:, seg_end] - v[:, seg_start]
    norm[norm == 0] = np.nan
    with np.errstate(invalid="ignore"):
        last, nxt = last / norm, nxt / norm
    last[np.isnan(last)] = 0.0
    nxt[np.isnan(nxt)] = 0.0
    to_last, to_next = np.empty((m, n)), np.empty((m, n))
    np.put_along_axis(to_last, order, last, axis=1)
    np.put_along_axis(to_next, order, nxt, axis=1)
    # summed over the objectives as pymoo sums them: rows of a C-contiguous (n, m) array
    cd = np.sum(np.ascontiguousarray((to_last + to_next).T), axis=1) / m
    cd[sizes[segment] <= 2] = np.inf
    return cd


def tournament_winners(rank: np.ndarray, crowding: np.ndarray, contestants: np.ndarray,
                       rng: np.random.Generator) -> np.ndarray:
    """Winner of each tournament row: lower front rank, then larger crowding, then random.

    Shape: ``contestants`` ``(T, k)`` indices; returns ``(T,)``.
    """
    order = np.lexsort((rng.permutation(len(rank)), -crowding, rank))
    position = np.empty(len(rank), np.int64)
    position[order] = np.arange(len(rank))
    return contestants[np.arange(len(contestants)), position[contestants].argmin(axis=1)]


def _tournaments(n_pop: int, n_select: int, k: int, rng: np.random.Generator) -> np.ndarray:
    # contestants drawn uniformly with replacement; pymoo draws them from concatenated random
    # permutations (each individual enters equally often), which with k = 0.02 mu and 2 mu
    # tournaments changes nothing measurable and costs a permutation per 50 tournaments
    return rng.integers(0, n_pop, (n_select, k))


def _new_rows(candidates: np.ndarray, existing: np.ndarray) -> np.ndarray:
    """Bool mask of the rows of ``candidates`` found neither in ``existing`` nor earlier in
    ``candidates`` (genotype duplicate elimination, as pymoo's ``eliminate_duplicates``)."""
    both = np.concatenate([existing, candidates])
    first, inverse = equal_rows(both)  # each group's first row is its earliest occurrence
    own = np.arange(len(existing), len(both))
    return first[inverse[own]] == own


@dataclass(frozen=True, eq=False)
class FinalPopulation:
    """What one NSGA-II run ends with: the population ``X`` ``(mu, L)`` bool, its objectives
    ``F`` ``(mu, 5)``, and how many individuals (``evaluations``) and distinct phenotypes within
    each evaluated batch (``distinct_evaluations``) it evaluated."""

    X: np.ndarray
    F: np.ndarray
    evaluations: int
    distinct_evaluations: int


class _RunState:
    """One run of a batch: its own generator, population and survival ranks."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)
        self.X = self.F = self.rank = self.crowd = None
        self.evaluations = self.distinct = 0

    def survive(self, X: np.ndarray, F: np.ndarray, n_survive: int) -> None:
        survivors, self.rank, self.crowd = rank_and_crowding(F, n_survive, self.rng)
        self.X, self.F = X[survivors], F[survivors]


def _offspring(run: _RunState, params: NSGA2Parameters) -> np.ndarray:
    """``(<= mu, L)`` new genotypes of one run: tournaments, uniform crossover, bit-flip mutation,
    genotype duplicates (of the population and of each other) eliminated."""
    rng, X = run.rng, run.X
    mu, L = params.population, X.shape[1]
    parts, n_have = [], 0
    for _attempt in range(100):  # pymoo's n_max_iterations for filling the offspring
        n_mate = math.ceil((mu - n_have) / 2)
        t = _tournaments(len(X), 2 * n_mate, params.tournament, rng)
        parents = tournament_winners(run.rank, run.crowd, t, rng).reshape(n_mate, 2)
        a, b = X[parents[:, 0]], X[parents[:, 1]]
        swap = ((rng.random((n_mate, L), dtype=np.float32) < 0.5)
                & (rng.random((n_mate, 1)) < params.crossover_prob))
        off = np.concatenate([np.where(swap, b, a), np.where(swap, a, b)])
        off ^= rng.random(off.shape, dtype=np.float32) < params.mutation_prob
        off = off[_new_rows(off, np.concatenate([X] + parts))][:mu - n_have]
        parts.append(off)
        n_have += len(off)
        # A small genotype space (few candidates) runs out of new rows long before pymoo's
        # 100 attempts; an attempt that adds nothing means the space near the parents is spent.
        if n_have >= mu or len(off) == 0:
            break
    return np.concatenate(parts)


def _evaluate_batch(problem: StructureProblem, runs: list[_RunState], genes: list[np.ndarray]):
    F, distinct = problem.evaluate_runs(genes)
    for run, g, d in zip(runs, genes, distinct):
        run.evaluations += len(g)
        run.distinct += d
    return F


def run_fast_nsga2_batch(problem: StructureProblem, params: NSGA2Parameters,
                         seeds) -> list[FinalPopulation]:
    """Independent NSGA-II runs, one per seed, as one batched loop over their populations.

    Every run draws its random choices (sampling, tournaments, crossover, mutation, survival
    ties) from its own generator in the same order as it would alone; only the evaluation of
    the offspring is shared: all runs' offspring are evaluated in one call, each distinct
    phenotype once. So a run's result does not depend on the batch it ran in, and a batch of
    one is the plain run. Genotype duplicates are eliminated as stock pymoo does.
    """
    runs = [_RunState(s) for s in seeds]
    mu, L = params.population, problem.n_var
    initial = []
    for run in runs:
        X = run.rng.random((mu, L)) < 0.5
        initial.append(X[_new_rows(X, X[:0])])
    for run, X, F in zip(runs, initial, _evaluate_batch(problem, runs, initial)):
        run.survive(X, F, len(X))
    for _ in range(params.generations - 1):
        offspring = [_offspring(run, params) for run in runs]
        for run, off, F_off in zip(runs, offspring, _evaluate_batch(problem, runs, offspring)):
            run.survive(np.concatenate([run.X, off]), np.concatenate([run.F, F_off]), mu)
    return [FinalPopulation(r.X, r.F, r.evaluations, r.distinct) for r in runs]


def run_fast_nsga2(problem: StructureProblem, params: NSGA2Parameters, seed: int):
    """One NSGA-II run (a batch of one of :func:`run_fast_nsga2_batch`).

    Returns ``(X, F)``: the final population ``(mu, L)`` bool and its objectives ``(mu, 5)``.
    """
    final = run_fast_nsga2_batch(problem, params, [seed])[0]
    return final.X, final.F


def run_pymoo_nsga2(problem: StructureProblem, params: NSGA2Parameters, seed: int):
    """Stock pymoo NSGA2 with the same operators and objectives (the reference engine).

    Returns ``(X, F)`` of the final population.
    """
    # imported here: pymoo's algorithm modules add about 0.06 s (measured) to every start-up of
    # the recognizer, for an engine only the reference study uses
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.operators.crossover.ux import UniformCrossover
    from pymoo.operators.mutation.bitflip import BitflipMutation
    from pymoo.operators.sampling.rnd import BinaryRandomSampling
    from pymoo.operators.selection.tournament import TournamentSelection
    from pymoo.optimize import minimize

    class _Problem(Problem):
        def __init__(self):
            super().__init__(n_var=problem.n_var, n_obj=5, xl=0, xu=1, vtype=bool)

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = problem.evaluate(np.asarray(x, bool))

    def compare(pop, P, random_state=None, **kwargs):
        rank = np.asarray(pop.get("rank"), np.float64)
        crowd = np.asarray(pop.get("crowding"), np.float64)
        return tournament_winners(rank, crowd, P, random_state)

    algorithm = NSGA2(pop_size=params.population, n_offsprings=params.population,
                      sampling=BinaryRandomSampling(),
                      selection=TournamentSelection(func_comp=compare, pressure=params.tournament),
                      crossover=UniformCrossover(prob=params.crossover_prob),
                      mutation=BitflipMutation(prob=1.0, prob_var=params.mutation_prob),
                      eliminate_duplicates=True)
    res = minimize(_Problem(), algorithm, ("n_gen", params.generations), seed=int(seed) % 2**32,
                   verbose=False, save_history=False)
    return np.asarray(res.pop.get("X"), bool), np.asarray(res.pop.get("F"), np.float64)


def run_pymoo_nsga2_batch(problem: StructureProblem, params: NSGA2Parameters,
                          seeds) -> list[FinalPopulation]:
    """:func:`run_pymoo_nsga2` for each seed in turn (stock pymoo has no batch of runs)."""
    out = []
    for s in seeds:
        before, before_d = problem.evaluations, problem.distinct_evaluations
        X, F = run_pymoo_nsga2(problem, params, s)
        out.append(FinalPopulation(X, F, problem.evaluations - before,
                                   problem.distinct_evaluations - before_d))
    return out


@dataclass(frozen=True)
class Engine:
    """A structure search. A population engine (``direct`` False) runs a batch of independent
    NSGA-II runs, ``run(problem, params, seeds) -> [FinalPopulation]``, and :func:`optimize` orders
    their fronts; a direct engine is the whole stage, ``run(candidates, config, seed) ->
    OptimizationResult`` (the exact search of :mod:`linknet.structure.exact`). ``drawn_frames``:
    it takes the pairs drawn dashed as frame links (``Candidates.edge_frame``), so the pipeline
    reads them from the image for it (:func:`linknet.pipeline.with_dashed_frames`)."""

    run: Callable
    direct: bool = False
    drawn_frames: bool = False


ENGINES: Registry[Engine] = Registry("optimizer engine")
ENGINES.register("fast", Engine(run_fast_nsga2_batch))
ENGINES.register("pymoo", Engine(run_pymoo_nsga2_batch))

# ---------------------------------------------------------------------------------------------
# 5. Distinct solutions, ordering, ground pivots


@dataclass(frozen=True, eq=False)
class FrontEvidence:
    """What an ordering rule may know of S distinct solutions besides their objectives.

    Shape: ``joint_used`` ``(S, N)``, ``edge_present`` ``(S, M)`` bool; ``joint_score`` ``(N,)``,
    ``edge_score`` ``(M,)`` normalised confidences; ``groundable`` ``(S,)`` bool, see
    :func:`groundable`; ``bodies`` ``(S,)`` the number of maximal cliques (rigid bodies);
    ``body_prior`` the prior cost of one rigid body in nats (:func:`hypothesis_log_posterior`).
    """

    joint_used: np.ndarray
    edge_present: np.ndarray
    joint_score: np.ndarray
    edge_score: np.ndarray
    groundable: np.ndarray
    bodies: np.ndarray
    body_prior: float


def groundable(num_joints: int, bodies) -> bool:
    """Whether some choice of ground pivots makes the bodies a 1-DOF mechanism by Grübler's count.

    Needs an integer number g >= 2 of pivots (:func:`required_ground_pivots`) and no more joints
    on a single body than g (each such free end must be a pivot, or it would be a pin joining
    nothing). The GRAPH-THEORETIC constraints accept chains of any mobility; a true mechanism
    with one edge of a ternary link missing still passes them, but not this count.
    """
    g = required_ground_pivots(num_joints, bodies)
    c = np.zeros(num_joints, np.int64)
    for body in bodies:
        c[list(body)] += 1
    return bool(g >= 2 and int((c == 1).sum()) <= g)


def hypothesis_log_likelihood(ev: FrontEvidence, clip: float = 0.02) -> np.ndarray:
    """``(S,)``: log-likelihood of each hypothesis when every candidate is an independent
    Bernoulli event with probability its normalised confidence (clipped to [clip, 1 - clip]):
    ``sum_used log s + sum_unused log(1 - s)`` over joints and edges.

    Up to a constant this is ``sum_used log(s / (1 - s))``: a used candidate helps when its
    confidence is above half the image's strongest detection.
    """
    js = np.clip(ev.joint_score, clip, 1 - clip)
    es = np.clip(ev.edge_score, clip, 1 - clip)
    return (ev.joint_used @ np.log(js / (1 - js))) + (ev.edge_present @ np.log(es / (1 - es)))


def hypothesis_log_posterior(ev: FrontEvidence, body_cost: float | None = None) -> np.ndarray:
    """``(S,)``: :func:`hypothesis_log_likelihood` plus a log prior of ``-body_cost`` per rigid body
    (default ``ev.body_prior``, ``optimizer.body_prior`` of the config).

    Independent evidence alone favours any feasible hypothesis that adds a moderately confident
    false detection: a dyad (two binary links and a pivot) hung on a true joint keeps one degree
    of freedom and every graph-theoretic constraint, and a ternary plate split into binary links
    stays feasible when one of its edges is weak. Both add bodies. The prior prefers the simpler
    mechanism unless the extra detections outweigh ``body_cost`` nats a body (Occam's razor; the
    drawings the recognizer meets are four-, six- and eight-bars).
    """
    body_cost = ev.body_prior if body_cost is None else body_cost
    return hypothesis_log_likelihood(ev) - body_cost * ev.bodies


# Each rule maps the minimised objectives F (S, 5) of a front's distinct solutions and their
# FrontEvidence to sort keys, compared left to right, smallest first; both put the solutions that
# satisfy the most constraints first (f5 is minus the satisfied fraction). The default was chosen
# by measured top-1 accuracy among the rules of bench/bench_optimize.py --study; the paper states
# no ordering, and "feasibility_then_sum" (the summed objectives) is the plain reading of it.
ORDERING_RULES: Registry[Callable] = Registry("ordering rule")
ORDERING_RULES.register("feasibility_then_sum", lambda F, ev: [F[:, 4], F[:, :4].sum(axis=1)])
ORDERING_RULES.register("feasibility_groundable_then_posterior", lambda F, ev: [
    F[:, 4], ~ev.groundable, -hypothesis_log_posterior(ev)])
DEFAULT_ORDERING = "feasibility_groundable_then_posterior"


def front_evidence(problem: StructureProblem, edge_present: np.ndarray,
                   body_prior: float) -> FrontEvidence:
    """:class:`FrontEvidence` of distinct masked solutions given by their counted edges."""
    used = (edge_present.astype(np.float32) @ problem.incidence) > 0
    cliques = [clique_matrices(problem.num_joints, problem.edges[row]).cliques for row in edge_present]
    ground_ok = np.array([groundable(problem.num_joints, c) for c in cliques], bool)
    return FrontEvidence(used, edge_present, problem.joint_score, problem.edge_score, ground_ok,
                         np.array([len(c) for c in cliques], np.int64), float(body_prior))


def order_solutions(F: np.ndarray, rule: str = DEFAULT_ORDERING,
                    evidence: FrontEvidence | None = None) -> np.ndarray:
    """Permutation putting the distinct solutions best first under ``rule``.

    Ties fall back to the input order (which is deterministic: by phenotype bits).
    Shape: ``F`` ``(S, 5)`` minimised objectives; returns ``(S,)``.
    """
    if len(F) == 0:
        return np.zeros(0, np.int64)
    return order_by_keys(ORDERING_RULES.get(rule)(np.asarray(F, np.float64), evidence))


def order_by_keys(keys) -> np.ndarray:
    """Permutation sorting by ``keys`` (``(S,)`` arrays) left to right, smallest first, keys
    rounded to 12 decimals so that values equal up to rounding tie; ties keep the input order."""
    keys = [np.round(np.asarray(k, np.float64), 12) for k in keys]
    return np.lexsort(keys[::-1])  # lexsort sorts by its last key first


DEFAULT_GROUND = "mobility_search"


def required_ground_pivots(num_joints: int, bodies) -> int:
    """How many ground pivots make the bodies a 1-DOF mechanism by Grübler's count.

    With ``b`` moving bodies, ``c_j`` of them at joint j and ``g`` pivots on the frame,
    ``DOF = 3 b - 2 (sum_j (c_j - 1) + g)``; solving ``DOF = 1`` for g (-1 when no integer fits).
    """
    c = np.zeros(num_joints, np.int64)
    for body in bodies:
        c[list(body)] += 1
    twice = 3 * len(bodies) - 2 * int(np.maximum(c - 1, 0).sum()) - 1
    return twice // 2 if twice >= 0 and twice % 2 == 0 else -1


def infer_ground(joints, edges, rule: str = DEFAULT_GROUND, max_sets: int = 64) -> tuple[int, ...]:
    """Ground pivots of an unlabelled mechanism graph.

    ``single_clique``: the joints that belong to exactly one maximal clique (the free ends of the
    chain, section 5.3.3 / Eq. A.2), when there are at least two of them.
    ``single_clique_or_frame_body``: the same; when fewer than two joints qualify (the frame link
    was drawn, so every pivot sits on two bodies) the frame is a body whose joints, held fixed,
    leave the rest one degree of freedom (Grübler on bodies). Every link of a four-bar passes
    that test (kinematic inversion), so among those the lowest in the image (largest mean y)
    is taken: figures draw the frame under the mechanism.
    ``mobility_search``: Grübler's count fixes how many pivots g a 1-DOF mechanism needs
    (:func:`required_ground_pivots`). When the free ends number exactly g they are the pivots.
    Otherwise the sets of g joints that contain every free end (or, with more free ends than g,
    consist of free ends) are tried, keeping those with no body pinned at two pivots and one
    numerical degree of freedom at the drawn pose (:func:`linknet.mechanics.kinematics.kinematic_dof`),
    the lowest in the image first; this finds pivots shared by two moving bodies (Jansen's fixed
    pivot, a dyad hung on an existing pivot), which the single-clique rule misses. Without a
    qualifying set it falls back to ``single_clique_or_frame_body``.

    Args:
        joints: ``(n, 2)`` joint positions in image pixels (y down).
        edges: the mechanism's edges ``i < j``.
        rule: one of :data:`GROUND_RULES`.
        max_sets: most candidate sets ``mobility_search`` tries.
    """
    joints = np.asarray(joints, np.float64).reshape(-1, 2)
    m = clique_matrices(len(joints), edges)
    single = tuple(int(v) for v in np.flatnonzero(m.C.sum(axis=1) == 1))
    return GROUND_RULES.get(rule)(joints, edges, m, single, max_sets)


# A ground rule maps (joints, edges, clique matrices, free ends, max_sets) to the pivots; the
# rules are described in :func:`infer_ground`.
GROUND_RULES: Registry[Callable] = Registry("ground rule")


@GROUND_RULES.register("single_clique")
def _single_clique(joints, edges, m, single, max_sets):
    return single if len(single) >= 2 else ()


@GROUND_RULES.register("single_clique_or_frame_body")
def _single_clique_or_frame_body(joints, edges, m, single, max_sets):
    if len(single) >= 2:
        return single
    frames = [b for b in m.cliques if Linkage(joints, edges, b).mobility() == 1]
    if not frames:
        return single
    return tuple(max(frames, key=lambda b: (joints[list(b), 1].mean(), len(b))))


@GROUND_RULES.register("mobility_search")
def _mobility_search_or_frame_body(joints, edges, m, single, max_sets):
    g = required_ground_pivots(len(joints), m.cliques)
    if g >= 2 and g == len(single):
        return single
    found = _mobility_search(joints, edges, m, single, g, max_sets) if g >= 2 else None
    if found is not None:
        return found
    return _single_clique_or_frame_body(joints, edges, m, single, max_sets)


def _mobility_search(joints, edges, m, single, g, max_sets):
    return lowest_ground_set(joints, edges, m.C, tuple(single), g, max_sets=max_sets)


def lowest_ground_set(joints, edges, C: np.ndarray, forced: tuple[int, ...], g: int, dof: int = 1,
                      max_sets: int = 64, exclude: tuple[int, ...] = (),
                      evidence: np.ndarray | None = None) -> tuple[int, ...] | None:
    """The lowest set of ``g`` ground pivots that makes the mechanism move with ``dof`` degrees of
    freedom at the drawn pose, or None.

    The sets tried hold every ``forced`` joint plus others on a body (or, with more forced joints
    than g, consist of forced joints), at most ``max_sets`` of them; a set that pins a moving body
    (a column of ``C`` ``(n, bodies)``) at two pivots is skipped; of the sets that pass
    :func:`~linknet.mechanics.kinematics.kinematic_dof` the one with the largest mean y is taken.
    No joint of ``exclude`` is added to the forced ones (a user said it is no ground pivot).
    ``evidence`` ``(n,)``: each joint's log-odds of being a ground pivot (the drawn ground
    symbols); the set of the largest sum is taken, and of equal sums the lowest.
    """
    in_body = [int(v) for v in np.flatnonzero(C.sum(axis=1) > 0)]
    if g > len(forced):
        rest = [v for v in in_body if v not in forced and v not in exclude]
        sets = (tuple(sorted(forced + extra)) for extra in itertools.combinations(rest, g - len(forced)))
    else:
        sets = itertools.combinations(forced, g)
    good = []
    for ground in itertools.islice(sets, max_sets):
        pinned = C[list(ground)].sum(axis=0)
        if np.any(pinned >= 2):
            continue
        if kinematic_dof(Linkage(joints, edges, ground)) == dof:
            good.append(ground)
    if not good:
        return None
    if evidence is None:
        return tuple(max(good, key=lambda s: joints[list(s), 1].mean()))
    return tuple(max(good, key=lambda s: (round(float(np.sum(evidence[list(s)])), 9), joints[list(s), 1].mean())))


def drawn_frame(linkage: Linkage, dashed) -> Linkage:
    """The mechanism with its drawn frame moved to the dashed link, where the drawing says so.

    A mechanism whose pivots are joined by a drawn binary link (the frame) is the same loop,
    with the same score, whichever of its binary links is taken as the frame: every link of a
    four-bar passes the mobility test (kinematic inversion), and the search and the ground rules
    then take the lowest. Figures that draw the frame as a dashed line say which one it is:
    where the frame link is not ``dashed`` and exactly one other binary link is, and its joints
    (with the free ends) are pivots that leave the mechanism one degree of freedom at the drawn
    pose (:func:`lowest_ground_set`), that link becomes the frame. Otherwise ``linkage`` as is.

    Args:
        linkage: a mechanism with its ground pivots.
        dashed: callable ``(i, j) -> bool``, whether the segment between joints ``i`` and ``j``
            is drawn dashed (:func:`linknet.vision.geodesic.is_dashed`).
    """
    ground = set(linkage.ground)
    links = [b for b in linkage.bodies if len(b) == 2]
    frames = [b for b in links if set(b) <= ground]
    if len(frames) != 1 or dashed(*frames[0]):
        return linkage
    others = [b for b in links if b != frames[0] and dashed(*b)]
    if len(others) != 1:
        return linkage
    frame = others[0]
    moving = [b for b in linkage.bodies if b != frame]
    C = np.zeros((linkage.num_joints, len(moving)), np.int64)
    for c, body in enumerate(moving):
        C[list(body), c] = 1
    free = {int(j) for j in np.flatnonzero(C.sum(axis=1) == 1)}
    forced = tuple(sorted(free | set(frame)))
    if len(forced) > len(ground):
        return linkage
    pivots = lowest_ground_set(linkage.joints, linkage.edges, C, forced, len(ground), dof=kinematic_dof(linkage))
    return linkage if pivots is None else Linkage(linkage.joints, linkage.edges, pivots)


# ---------------------------------------------------------------------------------------------
# The stage


@dataclass(frozen=True, eq=False)
class RunResult:
    """One independent NSGA-II run.

    - ``seed``: the seed it ran with (reproduces it exactly with the same engine).
    - ``solutions``: the distinct mechanisms of its final first front, best first.
    - ``seconds``, ``evaluations``, ``distinct_evaluations``: cost of the run.
    """

    seed: int
    solutions: tuple[Solution, ...]
    seconds: float
    evaluations: int
    distinct_evaluations: int


@dataclass(frozen=True, eq=False)
class OptimizationResult:
    """What the optimizer concludes for one image.

    - ``solutions``: the distinct mechanisms of the non-dominated set of the union of the runs'
      final fronts, best first (SPEC section 2 ``solutions``).
    - ``runs``: each run's own ordered distinct solutions (for "solved" and top-N per run).
    - ``seed``: the seed the run seeds were drawn from.
    """

    solutions: tuple[Solution, ...]
    runs: tuple[RunResult, ...]
    seed: int
    constraints: str
    engine: str
    ordering: str = DEFAULT_ORDERING
    extra: dict = field(default_factory=dict)


def candidate_edges(solution: Solution) -> frozenset[tuple[int, int]]:
    """A solution's edges in candidate joint indices: its identity as a mechanism."""
    cj = solution.candidate_joints
    return frozenset((min(cj[i], cj[j]), max(cj[i], cj[j])) for i, j in solution.linkage.edges)


def solution_rank(solutions, true_edges) -> int | None:
    """1-based rank of the solution whose candidate edges equal ``true_edges``, else None."""
    want = frozenset((min(int(i), int(j)), max(int(i), int(j))) for i, j in true_edges)
    for r, s in enumerate(solutions, start=1):
        if candidate_edges(s) == want:
            return r
    return None


def distinct_solutions(problem: StructureProblem, X: np.ndarray, F: np.ndarray,
                       ordering: str = DEFAULT_ORDERING, ground: str = DEFAULT_GROUND,
                       only_first_front: bool = True, body_prior: float = 1.5,
                       cache: dict | None = None) -> list[Solution]:
    """The distinct non-empty masked mechanisms of the first front of ``(X, F)``, best first.

    ``cache`` (a dict kept by the caller) holds the :class:`Solution` of every mechanism made so
    far, keyed by its counted edges: the runs' fronts and their union share most mechanisms, and
    a mechanism's solution (objectives, bodies, ground pivots) depends on nothing else.
    """
    if len(X) == 0:
        return []
    if only_first_front:
        front = NonDominatedSorting().do(F, only_non_dominated_front=True)
        X, F = X[front], F[front]
    ph = problem.phenotype(X)
    present = ph.edge_present
    first, _ = unique_rows(present)
    first = first[present[first].any(axis=1)]
    # the objectives of the distinct mechanism (NAIVE f5 also sees joint genes: recompute on the
    # masked phenotype, where joint_on == joint_used, so equal mechanisms score equally)
    sub = Phenotype(ph.joint_used[first], ph.joint_used[first], present[first])
    Fd = problem._objectives(sub)
    order = order_solutions(Fd, ordering, front_evidence(problem, present[first], body_prior))
    cache = {} if cache is None else cache
    out = []
    for r in order:
        key = (ground, np.packbits(present[first[r]]).tobytes())
        if key not in cache:
            cache[key] = _solution(problem, present[first[r]], Fd[r], ground)
        out.append(cache[key])
    return out


def _solution(problem: StructureProblem, present: np.ndarray, f: np.ndarray, ground: str) -> Solution:
    e = problem.edges[present]
    keep = np.unique(e.ravel())
    index = {int(c): k for k, c in enumerate(keep)}
    edges = [(index[int(i)], index[int(j)]) for i, j in e]
    feasible = bool(-f[4] >= 1.0 - 1e-12)
    # the kinematic search is kept for feasible mechanisms: an infeasible graph has no 1-DOF
    # grounding to find, and the front holds hundreds of them
    g = infer_ground(problem.candidates.joints[keep], edges,
                     ground if feasible or ground != "mobility_search" else "single_clique_or_frame_body")
    lk = Linkage(problem.candidates.joints[keep], edges, g)
    return Solution(lk, tuple(int(k) for k in keep), feasible, objectives_dict(f))


def objectives_dict(f: np.ndarray) -> dict[str, float]:
    """SPEC section 2 ``objectives`` (maximised likelihoods, as written) of minimised ``f (5,)``."""
    objectives = {"joint_likelihood": -f[0], "connection_likelihood": -f[1],
                  "residual_joints": f[2], "residual_connections": f[3], "feasibility": -f[4]}
    assert tuple(objectives) == OBJECTIVE_NAMES
    return {k: float(v) for k, v in objectives.items()}


def describe_search(config: OptimizerConfig) -> str:
    """The structure search of a config, in words (for progress lines and reports)."""
    if ENGINES.get(config.engine).direct:
        return f"the {config.engine} search ({config.k_best} best)"
    return f"{config.runs} NSGA-II runs ({config.engine})"


def run_seeds(seed: int, runs: int) -> tuple[int, ...]:
    """The recorded seed of each independent run, drawn from ``seed``."""
    return tuple(int(s) for s in np.random.SeedSequence(int(seed)).generate_state(runs))


def optimize(candidates: Candidates, config: OptimizerConfig, seed: int = 0,
             progress: bool = False, batched: bool = True) -> OptimizationResult:
    """Structure optimization h3: ``config.runs`` NSGA-II runs over the candidates.

    Args:
        candidates: joints and connections with detector confidences.
        config: constraints, engine, Table 2 parameters, runs, ordering and ground rules, body
            prior.
        seed: the run seeds are drawn from it and recorded in the result.
        progress: show a tqdm bar over the runs (they then run one at a time).
        batched: run all seeds as one batch of the engine (the runs are independent and each
            draws from its own generator, so the result is the same as with ``False``, the
            runs one after another, the reference; only the time differs).

    Returns: :class:`OptimizationResult`; with fewer than two joints or no connection there is
    nothing to optimise and every solution list is empty.
    """
    engine = ENGINES.get(config.engine)
    if engine.direct:
        return engine.run(candidates, config, seed)
    seeds = run_seeds(seed, config.runs)
    common = dict(seed=int(seed), constraints=config.constraints, engine=config.engine,
                  ordering=config.ordering)
    if candidates.num_joints < 2 or len(candidates.edges) == 0:
        return OptimizationResult((), tuple(RunResult(s, (), 0.0, 0, 0) for s in seeds), **common)
    problem = StructureProblem(candidates, config.constraints, config.min_joint_distance)
    params = NSGA2Parameters.from_config(config, candidates.num_joints)
    batches = [seeds] if batched and not progress else [[s] for s in seeds]
    if progress:
        # imported here: tqdm adds about 0.2 s to the recognizer's start-up and only studies ask
        from tqdm import tqdm

        batches = tqdm(batches, desc="NSGA-II runs")
    cache: dict = {}
    runs, finals = [], []
    for batch in batches:
        t0 = time.perf_counter()
        populations = engine.run(problem, params, batch)
        solved = [distinct_solutions(problem, p.X, p.F, config.ordering, config.ground,
                                     body_prior=config.body_prior, cache=cache) for p in populations]
        # a batch's time is shared evenly by its runs
        seconds = (time.perf_counter() - t0) / len(batch)
        for s, p, sols in zip(batch, populations, solved):
            runs.append(RunResult(s, tuple(sols), seconds, p.evaluations, p.distinct_evaluations))
            front = _first_front(p.F)
            finals.append((p.X[front], p.F[front]))
    X = np.concatenate([x for x, _ in finals])
    F = np.concatenate([f for _, f in finals])
    merged = distinct_solutions(problem, X, F, config.ordering, config.ground,
                                body_prior=config.body_prior, cache=cache)
    return OptimizationResult(tuple(merged), tuple(runs), **common)


def _first_front(F: np.ndarray) -> np.ndarray:
    return NonDominatedSorting().do(F, only_non_dominated_front=True)
