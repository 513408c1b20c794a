"""Kinematics: loop-closure solving and motion of planar pin-jointed linkages.

Where it sits: after recognition ("make it move", issue 6) a solution's bodies, frame and a
driving crank become an animation; inside the data engine the same equations check that every
generated mechanism is mobile. One solver serves any planar pin-jointed linkage, including those
that do not decompose into dyads (Stephenson III six-bars, Assur triads in eight-bars):

1. Constraints. Every edge ``(i, j)`` keeps its length (a rigid body is a clique, so all pairs on
   a body are edges): ``r_e = (|p_i - p_j|^2 - L_e^2) / (2 L_e)``, which is ``|p_i - p_j| - L_e``
   to first order and smooth everywhere. Ground pivots are fixed; the crank ``(g, m)`` puts ``m``
   at angle ``theta`` around ``g``.
2. Pose solving. Levenberg-Marquardt on the vectorised residuals with their analytic Jacobian
   (``scipy.optimize.least_squares`` solves the same problem, slower on these tiny systems; the
   benchmark compares them).
3. Mobility. The numerical degrees of freedom are ``2 * free joints - rank(J)`` at the drawn pose,
   which also catches special geometry that Grübler's count misses.
4. Motion. Predictor-corrector continuation in the crank angle: the tangent ``dx/dtheta`` predicts,
   the solver corrects, and a step that fails or jumps too far is halved. Small steps keep the
   mechanism on the assembly branch of the drawing; where the step shrinks below a limit the crank
   has reached a dead point (a rocker's limit or a lock-up), which is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from linknet.errors import LinknetError
from linknet.mechanics.linkage import Linkage


class LoopClosure:
    """The loop-closure equations of a linkage whose joints ``fixed`` are held in place.

    Only edges with at least one free end give equations (an edge between two fixed joints is
    constant). Unknowns are the free joints' coordinates, ordered ``x0, y0, x1, y1, ...`` over
    ``free`` (ascending joint index).

    Args:
        num_joints: N.
        edges: ``(E, 2)`` joint pairs.
        lengths: ``(E,)`` target edge lengths.
        fixed: indices of joints that do not move.
    """

    def __init__(self, num_joints: int, edges, lengths, fixed=()):
        edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        lengths = np.asarray(lengths, dtype=np.float64).reshape(-1)
        if len(edges) != len(lengths):
            raise ValueError(f"{len(edges)} edges but {len(lengths)} lengths")
        is_fixed = np.zeros(num_joints, dtype=bool)
        is_fixed[list(fixed)] = True
        self.num_joints = num_joints
        self.free = np.flatnonzero(~is_fixed)
        column = np.full(num_joints, -1, dtype=np.int64)
        column[self.free] = np.arange(len(self.free))
        keep = ~(is_fixed[edges[:, 0]] & is_fixed[edges[:, 1]])
        self.ei, self.ej = edges[keep, 0], edges[keep, 1]
        self.lengths = lengths[keep]
        self._inv2l = 1.0 / (2.0 * np.maximum(self.lengths, 1e-300))
        ci, cj = column[self.ei], column[self.ej]
        rows = np.arange(len(self.ei))
        # Flat positions of the Jacobian's non-zeros (x and y of each free end), filled at once.
        width = 2 * len(self.free)
        self._mi, self._mj = ci >= 0, cj >= 0
        ri, rj = rows[self._mi] * width, rows[self._mj] * width
        self._flat = np.concatenate([ri + 2 * ci[self._mi], ri + 2 * ci[self._mi] + 1,
                                     rj + 2 * cj[self._mj], rj + 2 * cj[self._mj] + 1])
        self.scale = float(self.lengths.max()) if len(self.lengths) else 1.0

    @property
    def num_unknowns(self) -> int:
        return 2 * len(self.free)

    def residual(self, positions: np.ndarray) -> np.ndarray:
        """``(E',)`` residuals ``(|p_i - p_j|^2 - L^2) / 2L`` at joint positions ``(N, 2)``."""
        d = positions[self.ei] - positions[self.ej]
        return (np.einsum("ek,ek->e", d, d) - self.lengths**2) * self._inv2l

    def length_error(self, positions: np.ndarray) -> float:
        """Largest ``| |p_i - p_j| - L |`` over the equations (the closure residual, in length)."""
        if not len(self.ei):
            return 0.0
        d = np.linalg.norm(positions[self.ei] - positions[self.ej], axis=1)
        return float(np.abs(d - self.lengths).max())

    def jacobian(self, positions: np.ndarray) -> np.ndarray:
        """``(E', 2F)`` derivative of the residuals with respect to the free coordinates."""
        d = (positions[self.ei] - positions[self.ej]) * (2.0 * self._inv2l)[:, None]
        jac = np.zeros(len(self.ei) * self.num_unknowns)
        jac[self._flat] = np.concatenate([d[self._mi, 0], d[self._mi, 1],
                                          -d[self._mj, 0], -d[self._mj, 1]])
        jac = jac.reshape(len(self.ei), self.num_unknowns)
        return jac

    def solve(self, positions: np.ndarray, tol: float | None = None, max_iter: int = 30):
        """Levenberg-Marquardt from ``positions`` (fixed joints already in place).

        Args:
            positions: ``(N, 2)`` initial guess; fixed joints are kept as given.
            tol: stop when every ``|r_e|`` is below this (default ``1e-10`` of the largest length).
            max_iter: Jacobian evaluations at most.

        Returns:
            ``(positions (N, 2), converged, residual)`` where residual is :meth:`length_error`.
        """
        tol = 1e-10 * self.scale if tol is None else tol
        pos = np.array(positions, dtype=np.float64, copy=True)
        if not len(self.ei) or not len(self.free):
            err = self.length_error(pos)
            return pos, err <= max(tol, 1e-9 * self.scale), err
        r = self.residual(pos)
        cost = float(r @ r)
        lam = 1e-9
        for _ in range(max_iter):
            if np.abs(r).max() <= tol:
                return pos, True, self.length_error(pos)
            jac = self.jacobian(pos)
            a = jac.T @ jac
            g = jac.T @ r
            diag = np.diag(a).copy() + 1e-12
            while True:
                try:
                    step = np.linalg.solve(a + np.diag(lam * diag), -g)
                except np.linalg.LinAlgError:
                    step = None
                if step is not None:
                    trial = pos.copy()
                    trial[self.free] += step.reshape(-1, 2)
                    r_trial = self.residual(trial)
                    cost_trial = float(r_trial @ r_trial)
                    if cost_trial < cost:
                        pos, r, cost = trial, r_trial, cost_trial
                        lam = max(lam * 0.1, 1e-12)
                        break
                lam *= 10.0
                if lam > 1e6:
                    return pos, False, self.length_error(pos)
        ok = np.abs(r).max() <= tol
        return pos, bool(ok), self.length_error(pos)


    def newton(self, positions: np.ndarray, tol: float, max_iter: int = 6):
        """Gauss-Newton corrector that gives up fast: for continuation, where a failure only
        means "take a smaller step".

        Each iteration must shrink the largest residual at least fourfold (quadratic convergence
        from a good predictor does far better); otherwise, or after ``max_iter`` iterations, it
        returns unconverged.

        Returns:
            ``(positions (N, 2), converged, residual)`` as :meth:`solve`.
        """
        pos = np.array(positions, dtype=np.float64, copy=True)
        if not len(self.ei) or not len(self.free):
            return pos, True, self.length_error(pos)
        r = self.residual(pos)
        err = np.abs(r).max()
        for _ in range(max_iter):
            if err <= tol:
                return pos, True, self.length_error(pos)
            jac = self.jacobian(pos)
            a = jac.T @ jac
            a.flat[:: a.shape[0] + 1] += 1e-12 * (np.trace(a) + 1e-300)
            try:
                step = np.linalg.solve(a, -(jac.T @ r))
            except np.linalg.LinAlgError:
                break
            pos[self.free] += step.reshape(-1, 2)
            r = self.residual(pos)
            new_err = np.abs(r).max()
            if not new_err < 0.25 * err and new_err > tol:
                break
            err = new_err
        return pos, bool(err <= tol), self.length_error(pos)


def _lengths(linkage: Linkage, lengths) -> np.ndarray:
    if lengths is None:
        return linkage.link_lengths()
    lengths = np.asarray(lengths, dtype=np.float64).reshape(-1)
    if len(lengths) != len(linkage.edges):
        raise ValueError(f"{len(lengths)} lengths for {len(linkage.edges)} edges")
    return lengths


def solve_pose(linkage: Linkage, fixed, initial=None, lengths=None, tol: float | None = None,
               max_iter: int = 50) -> tuple[np.ndarray, float]:
    """Assemble a linkage: joint positions that keep every edge length, with some joints given.

    Args:
        linkage: topology (edges); its joints are the default lengths and initial guess.
        fixed: ``{joint: (x, y)}`` or a sequence of joint indices (held at ``initial``'s place).
        initial: ``(N, 2)`` starting positions (default: the linkage's joints). The solution is
            the assembly nearest to it that the solver reaches (the branch of the guess).
        lengths: ``(E,)`` edge lengths in edge order (default: as drawn).
        tol: largest residual accepted (default ``1e-10`` of the largest length).
        max_iter: iterations at most.

    Returns:
        ``(positions (N, 2), residual)``: the largest edge-length error. Check ``residual``: it is
        large where the lengths cannot be assembled.
    """
    pos = np.array(linkage.joints if initial is None else initial, dtype=np.float64, copy=True)
    if pos.shape != (linkage.num_joints, 2):
        raise ValueError(f"initial positions must be ({linkage.num_joints}, 2), got {pos.shape}")
    if isinstance(fixed, dict):
        for j, p in fixed.items():
            pos[int(j)] = p
        fixed = list(fixed)
    system = LoopClosure(linkage.num_joints, linkage.edges, _lengths(linkage, lengths),
                         [int(j) for j in fixed])
    pos, _, err = system.solve(pos, tol=tol, max_iter=max_iter)
    return pos, err


def constraint_jacobian_rank(linkage: Linkage, positions=None, rtol: float = 1e-8) -> int:
    """Rank of the loop-closure Jacobian at a pose, with the ground pivots fixed.

    Args:
        linkage: the topology (and the pose where ``positions`` is None).
        positions: ``(N, 2)`` pose to linearise at.
        rtol: singular values below ``rtol`` times the largest count as zero.
    """
    pos = linkage.joints if positions is None else np.asarray(positions, dtype=np.float64)
    if not linkage.edges:
        return 0
    system = LoopClosure(linkage.num_joints, linkage.edges, linkage.link_lengths(), linkage.ground)
    if not system.num_unknowns or not len(system.ei):
        return 0
    s = np.linalg.svd(system.jacobian(pos), compute_uv=False)
    return int((s > rtol * s.max()).sum()) if s.size and s.max() > 0 else 0


def kinematic_dof(linkage: Linkage, positions=None, rtol: float = 1e-8) -> int:
    """Numerical degrees of freedom: ``2 * free joints - rank(J)`` at the drawn pose.

    Ground pivots are fixed; without any, the three rigid motions of the whole are not counted.
    Unlike Grübler's count this sees special geometry (a parallelogram's redundant bar, a
    structure drawn flat).
    """
    rank = constraint_jacobian_rank(linkage, positions, rtol)
    free = linkage.num_joints - len(linkage.ground)
    dof = 2 * free - rank
    if not linkage.ground:
        dof -= 3 if linkage.num_joints >= 2 else 2
    return int(dof)


@dataclass(frozen=True, eq=False)
class Motion:
    """The motion of a linkage driven by one crank.

    - ``status``: ``"moving"`` (DOF 1 and the crank turns), ``"locked"`` (DOF 1 but the drawn
      pose cannot move: it sits at a dead point), ``"structure"`` (DOF 0), ``"underconstrained"``
      (DOF 2 or more), ``"no-crank"`` (no ground pivot or no link on one). Only ``"moving"``
      carries an animation; ``message`` says why otherwise.
    - ``angles`` ``(T,)``: the crank angle ``atan2(m - g)`` in image axes (radians), increasing.
    - ``positions`` ``(T, N, 2)``: every joint at each angle; ``drawn_index`` is the drawn pose.
    - ``residual`` ``(T,)``: largest edge-length error at each pose.
    - ``full_rotation``: the crank turns all the way round (T = ``steps`` poses, periodic).
    - ``closed``: after a full turn the mechanism is back in its drawn pose (not on another
      assembly branch).
    - ``dead_points``: crank angles where the motion stops (the rocker's limits, lock-ups).
    - ``range``: ``(lowest, highest)`` crank angle reached.
    """

    linkage: Linkage
    crank: tuple[int, int] | None
    status: str
    message: str
    dof: int
    angles: np.ndarray
    positions: np.ndarray
    residual: np.ndarray
    drawn_index: int = 0
    full_rotation: bool = False
    closed: bool = False
    dead_points: tuple[float, ...] = ()
    range: tuple[float, float] | None = None

    @property
    def moving(self) -> bool:
        return self.status == "moving"

    def require_moving(self, path=None) -> "Motion":
        """Raise :class:`LinknetError` naming the fault unless the mechanism moves."""
        if not self.moving:
            raise LinknetError(self.message, path)
        return self


def _held_by_other_ground(linkage: Linkage, g: int, m: int) -> bool:
    """Joint ``m`` shares an edge with a ground pivot other than ``g``: a crank ``(g, m)`` could
    not turn (that edge would have to stretch), whatever the rest of the linkage does."""
    return any((min(m, h), max(m, h)) in linkage.edges for h in linkage.ground if h != g)


def crank_candidates(linkage: Linkage) -> list[tuple[int, int]]:
    """Possible driving cranks ``(g, m)``: binary links on a ground pivot, shortest first; links
    of bigger bodies on a ground pivot follow where there is no binary one. A link whose moving
    joint is also joined to another ground pivot is no crank."""
    ground = set(linkage.ground)
    lengths = dict(zip(linkage.edges, linkage.link_lengths()))
    binary, other = [], []
    for body in linkage.bodies:
        for g in body:
            if g not in ground:
                continue
            for m in body:
                if m == g or m in ground or _held_by_other_ground(linkage, g, m):
                    continue
                key = (min(g, m), max(g, m))
                (binary if len(body) == 2 else other).append((lengths[key], g, m))
    chosen = sorted(binary) or sorted(other)
    return [(g, m) for _, g, m in chosen]


def _angle_of(pos, g, m) -> float:
    d = pos[m] - pos[g]
    return float(np.arctan2(d[1], d[0]))


class _CrankDrive:
    """Loop closure with the ground and the crank tip fixed, moved by the crank angle."""

    def __init__(self, linkage: Linkage, crank: tuple[int, int], lengths):
        self.g, self.m = crank
        fixed = sorted(set(linkage.ground) | {self.m})
        self.system = LoopClosure(linkage.num_joints, linkage.edges, lengths, fixed)
        self.radius = float(np.linalg.norm(linkage.joints[self.m] - linkage.joints[self.g]))
        # Equations on the crank tip, for d r / d theta.
        self._tip_i = self.system.ei == self.m
        self._tip_j = self.system.ej == self.m

    def place(self, pos, theta):
        pos[self.m] = pos[self.g] + self.radius * np.array([np.cos(theta), np.sin(theta)])

    def tangent(self, pos, theta) -> np.ndarray:
        """``d(free coordinates) / d theta`` at a solved pose, ``(F, 2)``."""
        s = self.system
        if not s.num_unknowns:
            return np.zeros((0, 2))
        dm = self.radius * np.array([-np.sin(theta), np.cos(theta)])
        d = (pos[s.ei] - pos[s.ej]) * (2.0 * s._inv2l)[:, None]
        r_theta = np.where(self._tip_i, d @ dm, 0.0) - np.where(self._tip_j, d @ dm, 0.0)
        jac = s.jacobian(pos)
        try:
            step = np.linalg.solve(jac.T @ jac, -(jac.T @ r_theta))
        except np.linalg.LinAlgError:  # at a singular pose: the least-norm velocity
            step = np.linalg.lstsq(jac, -r_theta, rcond=None)[0]
        return step.reshape(-1, 2)


def _sweep(drive: _CrankDrive, pos0, theta0, direction, grid, limit, min_step, scale):
    """Continue from ``theta0`` towards ``theta0 + direction * limit``.

    Records the pose at every grid angle passed and at the end. Returns ``(angles, poses, residuals, reached,
    complete, last_pose)``: the final angle reached, whether the whole ``limit`` was covered, and
    the pose there.
    """
    system = drive.system
    free = system.free
    pos, theta = pos0.copy(), theta0
    angles, poses, residuals = [], [], []
    h = grid
    end = theta0 + direction * limit
    k_next = 1
    tol = 1e-10 * scale
    while direction * (end - theta) > 1e-12:
        target = theta0 + direction * min(k_next * grid, limit)  # grid angles, then the end
        step = min(h, direction * (target - theta))
        tangent = drive.tangent(pos, theta)
        trial = pos.copy()
        new_theta = theta + direction * step
        drive.place(trial, new_theta)
        predicted = pos[free] + direction * step * tangent
        trial[free] = predicted
        trial, ok, err = system.newton(trial, tol=tol)
        if ok:
            moved = np.abs(trial[free] - pos[free]).max(initial=0.0)
            corrected = np.abs(trial[free] - predicted).max(initial=0.0)
            # A corrector that travels as far as the step itself has jumped to another branch.
            ok = corrected <= 0.5 * moved + 2e-3 * scale and moved <= 0.2 * scale
        if not ok:
            h = step * 0.5
            if h < min_step:
                return angles, poses, residuals, theta, False, pos
            continue
        pos, theta = trial, new_theta
        if abs(theta - target) < 1e-12:
            angles.append(theta)
            poses.append(pos.copy())
            residuals.append(err)
            k_next += 1
        h = min(grid, 2.0 * step)
    return angles, poses, residuals, theta, True, pos


def simulate(linkage: Linkage, crank: tuple[int, int] | None = None, steps: int = 360,
             lengths=None, span: float | None = None, min_step: float = 1e-5) -> Motion:
    """Move a linkage by its crank, from pose to pose, on the assembly branch of the drawing.

    Args:
        linkage: joints (the drawn pose), edges, ground pivots.
        crank: ``(g, m)``: ground pivot ``g`` and moving joint ``m`` of the driving link; None
            picks a binary link on a ground pivot, preferring one that turns fully round.
        steps: poses per full turn (the angular resolution of the result).
        lengths: edge lengths (default: as drawn).
        span: sweep at most this many radians each way from the drawn pose (None: a full turn).
        min_step: the crank step (radians) below which continuation gives up: a dead point.

    Returns:
        :class:`Motion`. A linkage with DOF other than 1 is reported in ``status``, not moved.
    """
    pos0 = linkage.joints
    dof = kinematic_dof(linkage)
    still = np.asarray([0.0]), pos0[None].copy(), np.asarray([0.0])

    def not_moving(status, message):
        return Motion(linkage, crank, status, message, dof, *still)

    if dof == 0 or dof < 0:
        return not_moving("structure", "the linkage has 0 degrees of freedom (a structure); "
                          "it cannot move")
    if dof >= 2:
        return not_moving("underconstrained", f"the linkage has {dof} degrees of freedom; one "
                          "crank cannot drive it")
    if crank is None:
        candidates = crank_candidates(linkage)
        if not candidates:
            return not_moving("no-crank", "no link on a ground pivot to drive (mark ground pivots)")
        best = None
        for cand in candidates:
            motion = simulate(linkage, cand, steps, lengths, span, min_step)
            if motion.full_rotation:
                return motion
            width = np.ptp(motion.angles) if motion.moving else -1.0
            if best is None or width > best[0]:
                best = (width, motion)
        return best[1]
    g, m = int(crank[0]), int(crank[1])
    if g not in linkage.ground and m in linkage.ground:
        g, m = m, g  # given as (moving joint, ground pivot)
    crank = (g, m)
    if g not in linkage.ground or m in linkage.ground or (min(g, m), max(g, m)) not in linkage.edges:
        raise LinknetError(f"crank ({g}, {m}) is not a link from a ground pivot to a moving joint")
    if _held_by_other_ground(linkage, g, m):
        return not_moving("locked", f"joint {m} is also joined to another ground pivot, so the crank "
                          f"({g}, {m}) cannot turn")
    lengths = _lengths(linkage, lengths)
    drive = _CrankDrive(linkage, crank, lengths)
    scale = max(drive.system.scale, 1e-12)
    theta0 = _angle_of(pos0, g, m)
    grid = 2.0 * np.pi / steps
    limit = 2.0 * np.pi if span is None else float(span)
    fwd = _sweep(drive, pos0, theta0, +1, grid, limit, min_step, scale)
    err0 = drive.system.length_error(pos0)
    if fwd[4] and span is None:
        # A full turn: the last recorded pose is the drawn angle again.
        angles = np.concatenate([[theta0], fwd[0][:-1]])
        poses = np.concatenate([pos0[None], np.asarray(fwd[1][:-1]).reshape(-1, *pos0.shape)])
        res = np.concatenate([[err0], fwd[2][:-1]])
        closed = bool(np.abs(fwd[1][-1] - pos0).max() <= 1e-6 * scale)
        return Motion(linkage, crank, "moving", "the crank turns fully", dof, angles, poses, res,
                      0, True, closed, (), (theta0, theta0 + 2.0 * np.pi))
    bwd = _sweep(drive, pos0, theta0, -1, grid, limit, min_step, scale)
    dead = []
    lo, hi = bwd[3], fwd[3]
    if not bwd[4]:
        dead.append(lo)
    if not fwd[4]:
        dead.append(hi)
    angles = np.concatenate([bwd[0][::-1], [theta0], fwd[0]])
    poses = [*bwd[1][::-1], pos0, *fwd[1]]
    res = np.concatenate([bwd[2][::-1], [err0], fwd[2]])
    drawn = len(bwd[0])
    # The limit poses themselves, where they fall between grid angles.
    if not bwd[4] and (not bwd[0] or abs(bwd[0][-1] - lo) > 1e-9):
        angles = np.concatenate([[lo], angles])
        poses.insert(0, bwd[5])
        res = np.concatenate([[drive.system.length_error(bwd[5])], res])
        drawn += 1
    if not fwd[4] and (not fwd[0] or abs(fwd[0][-1] - hi) > 1e-9):
        angles = np.concatenate([angles, [hi]])
        poses.append(fwd[5])
        res = np.concatenate([res, [drive.system.length_error(fwd[5])]])
    poses = np.asarray(poses)
    if hi - lo < 1e-3:
        return Motion(linkage, crank, "locked", "the linkage is locked at a dead point in the "
                      "drawn pose", dof, angles, poses, res, drawn, False, False, tuple(dead),
                      (lo, hi))
    message = ("the crank rocks between dead points at "
               f"{np.degrees(lo):.1f} and {np.degrees(hi):.1f} degrees") if dead else \
        "the crank moves over the requested span"
    return Motion(linkage, crank, "moving", message, dof, angles, poses, res, drawn, False, False,
                  tuple(dead), (lo, hi))

