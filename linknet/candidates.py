"""What the vision stages hand to the optimizer, and what the recognizer writes (SPEC section 2).

:class:`Candidates` are the detected joints and joint pairs with their confidences (boxes g1-h2 of
Figure 2); :class:`Solution` is one mechanism of the final Pareto set (box h3). ``recognition_json``
and ``read_recognition`` are the only writers and readers of the recognizer's output file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from linknet.errors import LinknetError
from linknet.fileio import read_json
from linknet.mechanics.linkage import Linkage

OBJECTIVE_NAMES = ("joint_likelihood", "connection_likelihood", "residual_joints",
                   "residual_connections", "feasibility")


@dataclass(frozen=True, eq=False)
class Candidates:
    """Joints ``(N, 2)`` with confidences ``(N,)``; edges ``(M, 2)`` (``i < j``) with ``(M,)``.

    ``joint_probability`` ``(N,)`` and ``edge_probability`` ``(M,)``: the calibrated probability
    that each candidate is true (:mod:`linknet.calibration`), or None where no calibration is
    known (candidates made by hand or by an uncalibrated model). ``edge_frame`` ``(M,)`` bool,
    or None: the edges drawn the way a frame link is (dashed, read from the image), which the
    exact search takes only as the frame, never as a moving link. ``edge_given_joints``
    ``(M,)`` or None: each edge's probability given that both its joints are true, for the exact
    search's conditional score (``optimizer.edge_evidence: conditional``); ``edge_support``
    ``(M,)`` or None: the nats each edge's score adds where both its joints are used (its evidence
    that both are true, ``optimizer.pair_support``; with the conditional score). ``ground_probability``
    ``(N,)`` or None: each joint's probability of being a ground pivot, read from the ground
    symbols drawn around it (:mod:`linknet.vision.ground`), for the exact search's ground evidence.
    """

    joints: np.ndarray
    joint_confidence: np.ndarray
    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    edge_confidence: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joint_probability: np.ndarray | None = None
    edge_probability: np.ndarray | None = None
    edge_frame: np.ndarray | None = None
    edge_given_joints: np.ndarray | None = None
    ground_probability: np.ndarray | None = None
    edge_support: np.ndarray | None = None

    def __post_init__(self):
        object.__setattr__(self, "joints", np.asarray(self.joints, np.float64).reshape(-1, 2))
        object.__setattr__(self, "joint_confidence", np.asarray(self.joint_confidence, np.float64).reshape(-1))
        object.__setattr__(self, "edges", np.asarray(self.edges, np.int64).reshape(-1, 2))
        object.__setattr__(self, "edge_confidence", np.asarray(self.edge_confidence, np.float64).reshape(-1))
        if len(self.joints) != len(self.joint_confidence):
            raise ValueError("one confidence per joint")
        if len(self.edges) != len(self.edge_confidence):
            raise ValueError("one confidence per edge")
        if (self.joint_probability is None) != (self.edge_probability is None):
            raise ValueError("give both probability arrays or neither")
        if self.joint_probability is not None:
            jp = np.asarray(self.joint_probability, np.float64).reshape(-1)
            ep = np.asarray(self.edge_probability, np.float64).reshape(-1)
            if len(jp) != len(self.joints) or len(ep) != len(self.edges):
                raise ValueError("one probability per joint and per edge")
            if np.any((jp <= 0) | (jp >= 1)) or np.any((ep <= 0) | (ep >= 1)):
                raise ValueError("probabilities must lie strictly between 0 and 1")
            object.__setattr__(self, "joint_probability", jp)
            object.__setattr__(self, "edge_probability", ep)
        if self.edge_frame is not None:
            frame = np.asarray(self.edge_frame, bool).reshape(-1)
            if len(frame) != len(self.edges):
                raise ValueError("one frame flag per edge")
            object.__setattr__(self, "edge_frame", frame)
        if self.edge_given_joints is not None:
            q = np.asarray(self.edge_given_joints, np.float64).reshape(-1)
            if len(q) != len(self.edges) or np.any((q <= 0) | (q >= 1)):
                raise ValueError("one conditional probability strictly between 0 and 1 per edge")
            object.__setattr__(self, "edge_given_joints", q)
        if self.edge_support is not None:
            r = np.asarray(self.edge_support, np.float64).reshape(-1)
            if len(r) != len(self.edges) or not np.all(np.isfinite(r)):
                raise ValueError("one finite support per edge")
            object.__setattr__(self, "edge_support", r)
        if self.ground_probability is not None:
            g = np.asarray(self.ground_probability, np.float64).reshape(-1)
            if len(g) != len(self.joints) or np.any((g <= 0) | (g >= 1)):
                raise ValueError("one ground probability strictly between 0 and 1 per joint")
            object.__setattr__(self, "ground_probability", g)
        if len(self.edges) and (self.edges.min() < 0 or self.edges.max() >= len(self.joints)
                                or np.any(self.edges[:, 0] >= self.edges[:, 1])):
            raise ValueError("edges must be (i, j) with i < j indexing the joints")

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    def subset(self, keep) -> "Candidates":
        """Keep joints ``keep`` (in order) and the edges between them, re-indexed."""
        keep = np.asarray(keep, np.int64)
        index = -np.ones(self.num_joints, np.int64)
        index[keep] = np.arange(len(keep))
        e = index[self.edges] if len(self.edges) else self.edges
        ok = np.all(e >= 0, axis=1) if len(e) else np.zeros(0, bool)
        e = np.sort(e[ok], axis=1)
        jp, ep = (None, None) if self.joint_probability is None else (self.joint_probability[keep],
                                                                         self.edge_probability[ok])
        frame = None if self.edge_frame is None else self.edge_frame[ok]
        given = None if self.edge_given_joints is None else self.edge_given_joints[ok]
        ground = None if self.ground_probability is None else self.ground_probability[keep]
        support = None if self.edge_support is None else self.edge_support[ok]
        return Candidates(self.joints[keep], self.joint_confidence[keep], e, self.edge_confidence[ok], jp, ep, frame,
                          given, ground, support)

    def scaled(self, sx: float, sy: float) -> "Candidates":
        return replace(self, joints=self.joints * [sx, sy])

    def with_probabilities(self, calibration) -> "Candidates":
        """The candidates with the probabilities of a :class:`~linknet.calibration.Calibration`
        (None: as they are)."""
        if calibration is None:
            return self
        return replace(self, joint_probability=calibration.joints(self.joint_confidence),
                       edge_probability=calibration.bodies(self.edge_confidence))

    def probabilities_json(self) -> dict[str, Any] | None:
        """The extension key ``candidate_probabilities`` of the output (None without them)."""
        if self.joint_probability is None:
            return None
        out = {"joints": [round(float(p), 5) for p in self.joint_probability],
               "edges": [round(float(p), 5) for p in self.edge_probability]}
        if self.ground_probability is not None:  # each joint's, of being a ground pivot
            out["ground"] = [round(float(p), 5) for p in self.ground_probability]
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "joints": [[round(float(x), 2), round(float(y), 2), round(float(c), 5)]
                       for (x, y), c in zip(self.joints, self.joint_confidence)],
            "edges": [[int(i), int(j), round(float(c), 5)] for (i, j), c in zip(self.edges, self.edge_confidence)],
        }

    @classmethod
    def from_json(cls, data: dict, path="<candidates>", probabilities: dict | None = None) -> "Candidates":
        try:
            j = np.asarray(data["joints"], np.float64).reshape(-1, 3)
            e = np.asarray(data["edges"], np.float64).reshape(-1, 3)
            jp = ep = ground = None
            if probabilities is not None:
                jp, ep, ground = probabilities["joints"], probabilities["edges"], probabilities.get("ground")
            return cls(j[:, :2], j[:, 2], e[:, :2].astype(np.int64), e[:, 2], jp, ep, ground_probability=ground)
        except (KeyError, TypeError, ValueError) as err:
            raise LinknetError(f"malformed 'candidates' ({err})", path) from None


@dataclass(frozen=True, eq=False)
class Solution:
    """One mechanism of the final Pareto set.

    ``linkage`` holds the solution's own joints (coordinates), edges and ground pivots;
    ``candidate_joints`` maps each of its joints back to an index of the candidates.
    ``extra_points`` ``(T, 2)``: the points the search took for tracers (coupler points drawn
    like pins, no joints: SPEC section 1's ``extra_points``), each on the body
    ``extra_point_bodies[t]`` (an index of ``linkage.bodies``), which it moves with; written as
    the optional keys of the same names.
    """

    linkage: Linkage
    candidate_joints: tuple[int, ...] = ()
    feasible: bool = False
    objectives: dict[str, float] = field(default_factory=dict)
    extra_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    extra_point_bodies: tuple[int, ...] = ()

    def to_json(self, rank: int) -> dict[str, Any]:
        lk = self.linkage
        out = {
            "rank": int(rank),
            "joints": [[round(float(x), 2), round(float(y), 2)] for x, y in lk.joints],
            "edges": [[int(i), int(j)] for i, j in lk.edges],
            "bodies": [[int(v) for v in b] for b in lk.bodies],
            "ground": [int(g) for g in lk.ground],
            "feasible": bool(self.feasible),
            "objectives": {k: round(float(self.objectives.get(k, 0.0)), 6) for k in OBJECTIVE_NAMES},
        }
        if self.candidate_joints:
            out["candidate_joints"] = [int(c) for c in self.candidate_joints]
        if len(self.extra_points):
            out["extra_points"] = [[round(float(x), 2), round(float(y), 2)] for x, y in self.extra_points]
            out["extra_point_bodies"] = [int(b) for b in self.extra_point_bodies]
        return out

    @classmethod
    def from_json(cls, data: dict, path="<solution>") -> "Solution":
        try:
            lk = Linkage(np.asarray(data["joints"], np.float64).reshape(-1, 2),
                         [tuple(e) for e in data["edges"]], data.get("ground", []))
            points = np.asarray(data.get("extra_points", []), np.float64).reshape(-1, 2)
            bodies = tuple(int(b) for b in data.get("extra_point_bodies", ()))
            if len(bodies) != len(points) or any(not 0 <= b < len(lk.bodies) for b in bodies):
                raise ValueError("one body of the solution per extra point")
            return cls(lk, tuple(data.get("candidate_joints", ())), bool(data.get("feasible", False)),
                       {k: float(v) for k, v in data.get("objectives", {}).items()}, points, bodies)
        except (KeyError, TypeError, ValueError) as err:
            raise LinknetError(f"malformed solution ({err})", path) from None


def recognition_json(image: str, width: int, height: int, candidates: Candidates,
                     solutions: list[Solution], **extra) -> dict[str, Any]:
    """The recognizer's output for one image, exactly as SPEC section 2."""
    out = {"image": str(image), "width": int(width), "height": int(height),
           "candidates": candidates.to_json(),
           "solutions": [s.to_json(rank) for rank, s in enumerate(solutions, start=1)]}
    probabilities = candidates.probabilities_json()
    if probabilities is not None:
        out["candidate_probabilities"] = probabilities
    out.update(extra)
    return out


def read_recognition(path: str | os.PathLike) -> tuple[dict, Candidates, list[Solution]]:
    """Read a recognizer output file: (the raw dict, candidates, solutions best first)."""
    data = read_json(path)
    if not isinstance(data, dict) or "candidates" not in data or "solutions" not in data:
        raise LinknetError("not a linknet recognition file (needs 'candidates' and 'solutions')", path)
    cands = Candidates.from_json(data["candidates"], path, data.get("candidate_probabilities"))
    sols = [Solution.from_json(s, path) for s in sorted(data["solutions"], key=lambda s: s.get("rank", 0))]
    return data, cands, sols
