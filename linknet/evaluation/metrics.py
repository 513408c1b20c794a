"""Evaluation metrics of section 6.3: ground-truth matching, PR curves, AP, and the
optimization metrics (solvable, solved, top-N, user effort ratio).

Every function here is pure (arrays and linkages in, numbers out), so the evaluation protocol
(linknet.evaluation.protocol) and the tests share one definition of each number.

Conventions (SPEC section 3):

* A detected joint matches a true joint within ``radius`` pixels (2 % of the image diagonal,
  :data:`MATCH_FRACTION`, :func:`match_radius`), greedily by confidence as in PASCAL VOC: each
  detection, most confident first, is assigned the nearest true joint in reach; if an earlier
  detection already took that joint, it is a duplicate and a false positive (it does not fall
  back to a farther unmatched joint).
* A detected connection (body edge) is true when both its joints match true joints that share a
  true edge; each true edge is matched once, greedily by confidence.
* Points listed as ``extra_points`` in a label (coupler tracers, feet) look like pins but are no
  joints: a detection that lands on one and matches no true joint is *ignored* (neither true nor
  false positive), and so is every connection touching it.
* ``optional`` true edges (the drawn frame links between two ground pivots, when scored under the
  paper's implicit-frame convention) are neither required nor penalised.
* The user effort ratio (Eq. 10, :func:`user_effort_ratio`) is the correction steps over the
  steps of building the model by hand, **capped at 1**: a top solution that would take more
  steps to correct than to draw anew counts as drawing anew (ratio 1), so the pooled ratio lies
  in [0, 1] as SPEC section 3 requires.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Literal

import numpy as np

from linknet.mechanics.linkage import Linkage, normalise_edges

#: The matching radius as a fraction of the image diagonal (SPEC section 3): 20 px at 800 x 600.
MATCH_FRACTION = 0.02
#: ``JointMatch.pred_to_true`` value of a false positive.
FALSE_POSITIVE = -1
#: ``JointMatch.pred_to_true`` value of a detection on an extra point (not scored).
IGNORED = -2


def match_radius(width: float, height: float, fraction: float = MATCH_FRACTION) -> float:
    """The matching radius in pixels: ``fraction`` of the image diagonal (20 px at 800 x 600)."""
    return float(fraction) * math.hypot(float(width), float(height))


def _points(xy) -> np.ndarray:
    return np.asarray(xy, dtype=np.float64).reshape(-1, 2)


def _edge_set(edges) -> set[tuple[int, int]]:
    return set(normalise_edges(edges)) if edges is not None else set()


def _on_points(xy: np.ndarray, points: np.ndarray | None, radius: float) -> np.ndarray:
    """``(K,)`` bool: which of ``xy`` lie within ``radius`` of any of ``points``."""
    if points is None or len(points) == 0 or len(xy) == 0:
        return np.zeros(len(xy), bool)
    d = np.linalg.norm(xy[:, None, :] - _points(points)[None, :, :], axis=2)
    return np.any(d <= radius, axis=1)


# --------------------------------------------------------------------------- ground truth


@dataclass(frozen=True, eq=False)
class Truth:
    """What a detection or solution is scored against.

    ``linkage`` holds the scored joints and edges; ``ignore_xy`` ``(E, 2)`` the points whose
    detections are not scored; ``optional_edges`` the true edges that are neither required nor
    penalised (indices of ``linkage``).
    """

    linkage: Linkage
    ignore_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    optional_edges: frozenset = frozenset()

    @property
    def required_edges(self) -> tuple[tuple[int, int], ...]:
        return tuple(e for e in self.linkage.edges if e not in self.optional_edges)


GroundGroundMode = Literal["keep", "optional", "drop"]
GhostMode = Literal["keep", "ignore"]


def scoring_truth(label, ground_ground_edges: GroundGroundMode = "keep",
                  ghost_joints: GhostMode = "keep") -> Truth:
    """The :class:`Truth` of a :class:`~linknet.data.labels.Label`, under the chosen conventions.

    Args:
        label: a label (SPEC section 1), possibly with the optional real-world keys
            ``extra_points``, ``ground_ground_edges`` and ``ghost_joints``.
        ground_ground_edges: how the labelled edges between two ground pivots that the drawing
            shows as a frame link are scored. ``"keep"`` (default): they are true edges like any
            other, because SPEC section 1 defines them so and the drawing shows them, so a
            detector that sees the drawn link is right. ``"optional"``: neither required nor
            penalised (fair to both conventions). ``"drop"``: removed from the truth, the paper's
            strict implicit-frame convention (a detection of one is a false positive). Only the
            edges listed in the label's ``ground_ground_edges`` are affected; without that key,
            every edge between two ground pivots is.
        ghost_joints: ``"keep"`` (default) scores the joints flagged ``ghost_joints`` (a faint
            second pose) as labelled; ``"ignore"`` removes them and their edges and ignores
            detections on them.
    """
    lk = label.linkage
    ignore = [_points(getattr(label, "extra_points", np.zeros((0, 2))))]
    extra = getattr(label, "extra", {}) or {}
    if ghost_joints == "ignore" and extra.get("ghost_joints"):
        ghosts = {int(g) for g in extra["ghost_joints"]}
        keep = [i for i in range(lk.num_joints) if i not in ghosts]
        ignore.append(lk.joints[sorted(ghosts)])
        index = {old: new for new, old in enumerate(keep)}
        listed = extra.get("ground_ground_edges")
        if listed is not None:
            extra = dict(extra, ground_ground_edges=[
                (index[i], index[j]) for i, j in listed if i in index and j in index])
        lk = lk.subgraph(keep)
    elif ghost_joints not in ("keep", "ignore"):
        raise ValueError(f"ghost_joints must be 'keep' or 'ignore', got {ghost_joints!r}")
    listed = extra.get("ground_ground_edges")
    ground = set(lk.ground)
    if listed is None:
        gg = {e for e in lk.edges if e[0] in ground and e[1] in ground}
    else:
        gg = _edge_set(listed) & set(lk.edges)
    optional: frozenset = frozenset()
    if ground_ground_edges == "optional":
        optional = frozenset(gg)
    elif ground_ground_edges == "drop":
        lk = Linkage(lk.joints, [e for e in lk.edges if e not in gg], lk.ground)
    elif ground_ground_edges != "keep":
        raise ValueError(f"ground_ground_edges must be 'keep', 'optional' or 'drop', got {ground_ground_edges!r}")
    return Truth(lk, np.concatenate(ignore, axis=0), optional)


# --------------------------------------------------------------------------- detection matching


@dataclass(frozen=True, eq=False)
class JointMatch:
    """Result of :func:`match_joints` for ``K`` detections.

    ``pred_to_true`` ``(K,)``: the matched true joint, ``-1`` (false positive) or ``-2`` (ignored:
    on an extra point, matching no true joint). ``is_tp`` ``(K,)`` bool. ``num_true``: number of
    true joints (the recall denominator).
    """

    pred_to_true: np.ndarray
    is_tp: np.ndarray
    num_true: int

    @property
    def scored(self) -> np.ndarray:
        """``(K,)`` bool: detections that count as a true or false positive."""
        return self.pred_to_true != IGNORED


def match_joints(pred_xy, pred_conf, true_xy, radius: float, ignore_xy=None) -> JointMatch:
    """Match detected joints to true joints, greedily by confidence (PASCAL VOC).

    Each detection, most confident first, goes to its nearest true joint if that joint is within
    ``radius`` and not yet taken; a detection whose nearest true joint is already taken is a
    duplicate, a false positive (it does not fall back to a farther unmatched joint, as in the
    module docstring). A false positive within ``radius`` of an extra point is ignored instead.

    Args:
        pred_xy: ``(K, 2)`` detected joint positions (pixels).
        pred_conf: ``(K,)`` their confidences (higher is more confident).
        true_xy: ``(T, 2)`` true joint positions.
        radius: match radius in pixels (:func:`match_radius`).
        ignore_xy: ``(E, 2)`` extra points; a detection within ``radius`` of one that matches no
            true joint is ignored.

    Returns:
        A :class:`JointMatch`.
    """
    pred_xy, true_xy = _points(pred_xy), _points(true_xy)
    conf = np.asarray(pred_conf, dtype=np.float64).reshape(-1)
    if len(conf) != len(pred_xy):
        raise ValueError("one confidence per detected joint")
    k, t = len(pred_xy), len(true_xy)
    pred_to_true = np.full(k, FALSE_POSITIVE, np.int64)
    if t:
        dist = np.linalg.norm(pred_xy[:, None, :] - true_xy[None, :, :], axis=2)
        taken = np.zeros(t, bool)
        # Stable sort: equal confidences keep detection order, so the result is deterministic.
        for i in np.argsort(-conf, kind="stable"):
            j = int(np.argmin(dist[i]))
            if dist[i, j] <= radius and not taken[j]:
                pred_to_true[i] = j
                taken[j] = True
    on_extra = _on_points(pred_xy, ignore_xy, radius)
    pred_to_true[(pred_to_true == FALSE_POSITIVE) & on_extra] = IGNORED
    return JointMatch(pred_to_true, pred_to_true >= 0, t)


def match_edges(pred_edges, edge_conf, pred_to_true, true_edges) -> np.ndarray:
    """True positives among detected connections.

    A detected connection is true when both its joints match true joints that share a true
    edge; each true edge is matched once, greedily by confidence.

    Args:
        pred_edges: ``(M, 2)`` detected connections, indices of the detected joints.
        edge_conf: ``(M,)`` their confidences.
        pred_to_true: ``(K,)`` from :func:`match_joints`.
        true_edges: the true edges ``(i, j)``.

    Returns:
        ``(M,)`` bool.
    """
    pred_edges = np.asarray(pred_edges, np.int64).reshape(-1, 2)
    conf = np.asarray(edge_conf, np.float64).reshape(-1)
    if len(conf) != len(pred_edges):
        raise ValueError("one confidence per detected connection")
    p2t = np.asarray(pred_to_true, np.int64)
    free = _edge_set(true_edges)
    is_tp = np.zeros(len(pred_edges), bool)
    for m in np.argsort(-conf, kind="stable"):
        a, b = p2t[pred_edges[m]]
        if a < 0 or b < 0:
            continue
        key = (min(a, b), max(a, b))
        if key in free:
            free.discard(key)
            is_tp[m] = True
    return is_tp


def ignored_edges(pred_edges, pred_to_true, optional_edges: Iterable = ()) -> np.ndarray:
    """``(M,)`` bool: detected connections left out of scoring.

    Those touching an ignored joint (an extra point), and those mapping onto an optional true
    edge.
    """
    pred_edges = np.asarray(pred_edges, np.int64).reshape(-1, 2)
    p2t = np.asarray(pred_to_true, np.int64)
    if not len(pred_edges):
        return np.zeros(0, bool)
    ends = p2t[pred_edges]
    out = np.any(ends == IGNORED, axis=1)
    optional = _edge_set(optional_edges)
    if optional:
        lo, hi = ends.min(axis=1), ends.max(axis=1)
        out |= np.array([lo[m] >= 0 and (int(lo[m]), int(hi[m])) in optional for m in range(len(ends))])
    return out



def pair_truth(pairs, pred_to_true, true_edges, optional_edges: Iterable = (), confidence=None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Which detected pairs of joints are true connections, and which are scored at all: the one
    scorer of connections (body training, body AP, the studies).

    A pair is true when both its joints match true joints (``pred_to_true`` of
    :func:`match_joints`) that share an edge of ``true_edges``, each true edge once, greedily by
    ``confidence`` (:func:`match_edges`; None: the pairs' order). Pairs touching an ignored joint
    (an extra point) or mapping onto an ``optional_edges`` entry are not scored
    (:func:`ignored_edges`).

    Returns:
        ``(is_true (P,), scored (P,))`` bool.
    """
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    confidence = np.zeros(len(pairs)) if confidence is None else confidence
    return (match_edges(pairs, confidence, pred_to_true, true_edges),
            ~ignored_edges(pairs, pred_to_true, optional_edges))

# --------------------------------------------------------------------------- PR curves and AP


def pr_curve(confidence, is_tp, num_true: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Precision and recall at every distinct confidence threshold, most confident first.

    A detection is positive at threshold ``s`` when its confidence is ``>= s``; detections of
    equal confidence therefore enter together (one point per distinct confidence).

    Args:
        confidence: ``(K,)`` confidences of the scored detections (pooled over images).
        is_tp: ``(K,)`` bool, from the matching.
        num_true: number of true objects (true positives + false negatives).

    Returns:
        ``(precision, recall, thresholds)``, each ``(P,)`` with ``P`` the number of distinct
        confidences, thresholds decreasing. Recall is 0 when ``num_true`` is 0.
    """
    conf = np.asarray(confidence, np.float64).reshape(-1)
    tp = np.asarray(is_tp, bool).reshape(-1)
    if len(conf) != len(tp):
        raise ValueError("one is_tp flag per confidence")
    order = np.argsort(-conf, kind="stable")
    conf, tp = conf[order], tp[order]
    ctp = np.cumsum(tp)
    cfp = np.cumsum(~tp)
    # The last detection of each run of equal confidence closes that threshold.
    last = np.r_[conf[1:] != conf[:-1], True] if len(conf) else np.zeros(0, bool)
    ctp, cfp, thr = ctp[last], cfp[last], conf[last]
    precision = ctp / np.maximum(ctp + cfp, 1)
    recall = ctp / num_true if num_true > 0 else np.zeros(len(ctp))
    return precision.astype(np.float64), recall.astype(np.float64), thr


def average_precision(confidence, is_tp, num_true: int) -> float:
    """Average precision with all-point interpolation (PASCAL VOC 2010 on).

    The area under the precision-recall curve after precision is made monotone (each point
    takes the highest precision at any recall at least as high). NaN when there is nothing to
    find (``num_true`` is 0); 0 when nothing was detected.
    """
    if num_true <= 0:
        return float("nan")
    precision, recall, _ = pr_curve(confidence, is_tp, num_true)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    step = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[step + 1] - mrec[step]) * mpre[step + 1]))


def mean_average_precision(ap_per_subset: dict[str, float]) -> float:
    """Mean of the per-subset APs (mAP), skipping subsets with nothing to find (NaN)."""
    values = [v for v in ap_per_subset.values() if v is not None and not math.isnan(v)]
    return float(np.mean(values)) if values else float("nan")


# --------------------------------------------------------------------------- solutions


def _within(a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)), bool)
    return np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2) <= radius


def _embeds(true_xy: np.ndarray, true_edges: set, pred_xy: np.ndarray, pred_edges: set,
            radius: float, exact: bool) -> bool:
    """Is there an injective map from true joints to predicted joints within ``radius`` under
    which every true edge is a predicted edge (and, with ``exact``, no other edge among the
    image joints is)? Backtracking over the few joints in reach of each true joint."""
    t = len(true_xy)
    reach = _within(true_xy, pred_xy, radius)
    options = [np.nonzero(reach[i])[0].tolist() for i in range(t)]
    if any(not o for o in options):
        return False
    order = sorted(range(t), key=lambda i: len(options[i]))
    adjacency = [[j for j in range(t) if (min(i, j), max(i, j)) in true_edges] for i in range(t)]
    image = [-1] * t
    used: set[int] = set()

    def consistent(i: int, p: int) -> bool:
        for j in range(t):
            q = image[j]
            if q < 0 or j == i:
                continue
            has_true = j in adjacency[i]
            has_pred = (min(p, q), max(p, q)) in pred_edges
            if has_true and not has_pred:
                return False
            if exact and has_pred and not has_true:
                return False
        return True

    def search(k: int) -> bool:
        if k == t:
            return True
        i = order[k]
        for p in options[i]:
            if p in used or not consistent(i, p):
                continue
            image[i] = p
            used.add(p)
            if search(k + 1):
                return True
            image[i] = -1
            used.discard(p)
        return False

    return search(0)


def _as_truth(truth: Truth | Linkage) -> Truth:
    return truth if isinstance(truth, Truth) else Truth(truth)


def solvable(candidates, truth: Truth | Linkage, radius: float) -> bool:
    """Whether the true mechanism is in the optimizer's search space.

    Every true joint matches its own candidate joint within ``radius``, and every (required) true
    edge is a candidate edge between the matched candidates.

    Args:
        candidates: a :class:`~linknet.candidates.Candidates` (or anything with ``joints`` and
            ``edges``).
        truth: the true linkage or a :class:`Truth`.
        radius: match radius in pixels.
    """
    truth = _as_truth(truth)
    return _embeds(truth.linkage.joints, set(truth.required_edges), _points(candidates.joints),
                   _edge_set(np.asarray(candidates.edges).reshape(-1, 2).tolist()), radius, exact=False)


def _drop_ignored(pred: Linkage, truth: Truth, radius: float) -> Linkage:
    """The predicted linkage without joints on extra points that match no true joint."""
    if not len(truth.ignore_xy) or not pred.num_joints:
        return pred
    near_true = np.any(_within(pred.joints, truth.linkage.joints, radius), axis=1)
    drop = _on_points(pred.joints, truth.ignore_xy, radius) & ~near_true
    return pred.subgraph(np.nonzero(~drop)[0]) if drop.any() else pred


def solution_correct(solution: Linkage, truth: Truth | Linkage, radius: float, ignore_xy=None) -> bool:
    """SPEC section 3: the solution's joints match the true joints one to one within ``radius``
    and its edges, mapped through that matching, are exactly the true edges.

    Solution joints on extra points (``ignore_xy``, or the truth's) that are near no true joint
    are dropped with their edges first. Optional true edges may be present or absent.
    """
    truth = _as_truth(truth)
    if ignore_xy is not None:
        truth = Truth(truth.linkage, np.concatenate([truth.ignore_xy, _points(ignore_xy)]), truth.optional_edges)
    pred = _drop_ignored(solution, truth, radius)
    if pred.num_joints != truth.linkage.num_joints:
        return False
    pred_edges = set(pred.edges)
    if truth.optional_edges:
        # Optional edges: map each one the solution happens to contain back into the truth by
        # requiring it only when present; the exact test runs on both variants of each.
        return _embeds_with_optional(truth, pred, radius)
    if len(pred_edges) != len(truth.linkage.edges):
        return False
    return _embeds(truth.linkage.joints, set(truth.linkage.edges), pred.joints, pred_edges, radius, exact=True)


def _embeds_with_optional(truth: Truth, pred: Linkage, radius: float) -> bool:
    """Exact match where each optional true edge may be present or absent in ``pred``.

    Under a one-to-one joint matching, an optional true edge corresponds to exactly one
    predicted pair, so counting the pair as present or absent is equivalent to trying the truth
    with and without that edge; there are at most a few such edges per label.
    """
    optional = sorted(truth.optional_edges)
    required = set(truth.required_edges)
    for mask in range(1 << len(optional)):
        edges = required | {e for b, e in enumerate(optional) if mask >> b & 1}
        if len(edges) == len(pred.edges) and _embeds(truth.linkage.joints, edges, pred.joints,
                                                     set(pred.edges), radius, exact=True):
            return True
    return False


def correction_steps(pred: Linkage, truth: Truth | Linkage, radius: float, ignore_xy=None) -> int:
    """The fewest user steps (Figure 13) that turn ``pred`` into the truth.

    Steps, one each: add a joint, add an edge, remove a joint with its edges, remove an edge,
    move a joint keeping its edges. Any sequence of steps ends with each surviving predicted
    joint at a true joint, so its cost is fixed by that final assignment (a partial one-to-one
    map from predicted to true joints)::

        |removed pred joints| + |added true joints| + |pred joints assigned beyond radius|
        + |pred edges between assigned joints whose image is no true edge| + |true edges not covered|

    The edge terms depend on pairs of assignments (a quadratic assignment problem, so nearest
    neighbours or a plain linear assignment can miss the minimum). It is solved exactly as a
    mixed integer linear program (``scipy.optimize.milp``, HiGHS):

    * ``x[i, s]`` binary: predicted joint ``i`` ends at true joint ``s`` (at most one each way);
    * ``y[e, f]`` in [0, 1]: predicted edge ``e = (i, k)`` becomes true edge ``f = (s, u)``,
      allowed only when each end of ``e`` is assigned to an end of ``f`` (so, with one-to-one
      ``x``, exactly when ``e`` maps onto ``f``); each edge is used once either way;
    * ``w[e] >= a_i + a_k - 1 - sum_f y[e, f]`` with ``a_i = sum_s x[i, s]``: a kept predicted
      edge that maps onto no true edge must be removed (an edge of a removed joint goes free).

    Predicted joints on extra points (``ignore_xy`` or the truth's) near no true joint are
    removed for free; optional true edges cost nothing either way.

    Args:
        pred: the predicted linkage (e.g. the top solution).
        truth: the true linkage or a :class:`Truth`.
        radius: match radius in pixels: a joint within it of its true joint needs no move.

    Returns:
        The number of steps.
    """
    truth = _as_truth(truth)
    ignore = truth.ignore_xy if ignore_xy is None else np.concatenate([truth.ignore_xy, _points(ignore_xy)])
    t_lk = truth.linkage
    n, t = pred.num_joints, t_lk.num_joints
    required = set(truth.required_edges)
    if n == 0 or t == 0:
        return n - int(np.sum(_free_removal(pred, t_lk, ignore, radius))) + t + len(required)
    remove_cost = np.where(_free_removal(pred, t_lk, ignore, radius), 0.0, 1.0)
    move = np.where(_within(pred.joints, t_lk.joints, radius), 0.0, 1.0)
    pe = list(pred.edges)
    te = list(t_lk.edges)
    ne, nf = len(pe), len(te)
    nx_, ny = n * t, ne * nf
    nvar = nx_ + ny + ne

    def xi(i, s):
        return i * t + s

    def yi(e, f):
        return nx_ + e * nf + f

    # Objective relative to "remove every pred joint, add every true joint and required edge".
    c = np.zeros(nvar)
    c[:nx_] = (move - remove_cost[:, None] - 1.0).reshape(-1)
    for f, edge in enumerate(te):
        if edge in required:
            c[nx_ + np.arange(ne) * nf + f] = -1.0
    c[nx_ + ny:] = 1.0
    constant = remove_cost.sum() + t + len(required)

    rows, cols, vals, ub = [], [], [], []

    def constraint(entries, upper):
        r = len(ub)
        for col, val in entries:
            rows.append(r)
            cols.append(col)
            vals.append(val)
        ub.append(upper)

    for i in range(n):
        constraint([(xi(i, s), 1.0) for s in range(t)], 1.0)
    for s in range(t):
        constraint([(xi(i, s), 1.0) for i in range(n)], 1.0)
    inc_p = [[e for e, edge in enumerate(pe) if i in edge] for i in range(n)]
    inc_t = [[f for f, edge in enumerate(te) if s in edge] for s in range(t)]
    for e, (i, k) in enumerate(pe):
        # Edge e can only map onto true edges at s if one of its ends goes to s.
        for s in range(t):
            if inc_t[s]:
                constraint([(yi(e, f), 1.0) for f in inc_t[s]] + [(xi(i, s), -1.0), (xi(k, s), -1.0)], 0.0)
        # A kept edge (both ends assigned) maps onto a true edge or is removed: per true joint s
        # that one end takes, the edge must map onto a true edge at s. (Summed over s this is
        # w_e >= a_i + a_k - 1 - sum_f y_ef; per s it is tighter in the LP relaxation.)
        for a_, b_ in ((i, k), (k, i)):
            for s in range(t):
                constraint([(xi(a_, s), 1.0)] + [(xi(b_, u), 1.0) for u in range(t) if u != s]
                           + [(yi(e, f), -1.0) for f in inc_t[s]] + [(nx_ + ny + e, -1.0)], 1.0)
    for f, (s, u) in enumerate(te):
        # True edge f can only be the image of pred edges at i if i goes to one of its ends.
        for i in range(n):
            if inc_p[i]:
                constraint([(yi(e, f), 1.0) for e in inc_p[i]] + [(xi(i, s), -1.0), (xi(i, u), -1.0)], 0.0)
    # scipy.optimize costs 0.6 s to import; `linknet recognize` imports this module (the match
    # fraction) but never scores, so it is imported where it is used
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix

    a = coo_matrix((vals, (rows, cols)), shape=(len(ub), nvar)).tocsr()
    integrality = np.zeros(nvar)
    integrality[:nx_] = 1
    result = milp(c, constraints=LinearConstraint(a, -np.inf, np.asarray(ub)), integrality=integrality,
                  bounds=Bounds(np.zeros(nvar), np.r_[np.ones(nx_ + ny), np.full(ne, np.inf)]))
    if not result.success:
        raise RuntimeError(f"correction_steps: MILP failed ({result.message})")
    return int(round(constant + result.fun))


def _free_removal(pred: Linkage, truth: Linkage, ignore: np.ndarray, radius: float) -> np.ndarray:
    """``(N,)`` bool: predicted joints on extra points near no true joint (removed for free)."""
    if pred.num_joints == 0:
        return np.zeros(0, bool)
    near_true = np.any(_within(pred.joints, truth.joints, radius), axis=1)
    return _on_points(pred.joints, ignore, radius) & ~near_true


def manual_steps(truth: Truth | Linkage) -> int:
    """Steps to create the true model by hand: its joints plus its (required) edges."""
    truth = _as_truth(truth)
    return truth.linkage.num_joints + len(truth.required_edges)


def user_effort_ratio(steps: int, truth: Truth | Linkage) -> float:
    """Eq. 10: correction steps over the steps of manual model creation, **capped at 1**.

    ``min(steps, manual) / manual`` with ``manual = manual_steps(truth)`` (one add per true joint
    and edge). The cap reads the paper's premise literally: the worst recognizer leaves the user
    to build the model by hand (ratio 1); a user facing a worse solution (more steps than
    ``manual``) would discard it and do that. An empty truth gives 0 when no step is needed, else 1.

    Returns:
        A float in [0, 1].
    """
    manual = manual_steps(truth)
    if manual == 0:
        return 0.0 if steps == 0 else 1.0
    return float(min(steps, manual) / manual)
