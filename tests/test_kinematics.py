import numpy as np
import pytest
from scipy.optimize import least_squares

from linknet.errors import LinknetError
from linknet.mechanics.kinematics import LoopClosure, crank_candidates, kinematic_dof, simulate, solve_pose
from linknet.mechanics.linkage import Linkage


def circle_point(p, r1, q, r2, side=1.0):
    d = np.linalg.norm(q - p)
    x = (r1**2 - r2**2 + d**2) / (2 * d)
    u = (q - p) / d
    return p + x * u + side * np.sqrt(r1**2 - x**2) * np.array([-u[1], u[0]])


def four_bar(a, b, c, d=100.0, theta=1.0):
    """Ground O (0) and D (3) on the x axis, crank O-A (0-1), coupler A-B, rocker D-B."""
    o, dd = np.array([0.0, 0.0]), np.array([d, 0.0])
    pa = a * np.array([np.cos(theta), np.sin(theta)])
    pb = circle_point(pa, b, dd, c)
    return Linkage([o, pa, pb, dd], [(0, 1), (1, 2), (2, 3)], [0, 3])


def length_drift(linkage, motion):
    e = np.asarray(linkage.edges)
    lengths = np.linalg.norm(motion.positions[:, e[:, 0]] - motion.positions[:, e[:, 1]], axis=2)
    return np.abs(lengths - linkage.link_lengths()).max()


def stephenson3():
    """A Stephenson III six-bar (no dyad decomposition from its crank): ground pivots 0 and 1,
    crank 1-2, grounded ternary (0, 3, 4), floating ternary (2, 5, 6), binaries 3-5 and 4-6."""
    pts = [[0, 0], [110, 0], [130, 20], [-5, 85], [28, 30], [80, 105], [70, 55]]
    edges = [(1, 2), (0, 3), (0, 4), (3, 4), (2, 5), (2, 6), (5, 6), (3, 5), (4, 6)]
    return Linkage(pts, edges, [0, 1])


def test_crank_rocker_turns_fully_with_constant_lengths():
    lk = four_bar(30, 90, 80)
    motion = simulate(lk, (0, 1), steps=180)
    assert motion.status == "moving" and motion.full_rotation and motion.closed
    assert motion.positions.shape == (180, 4, 2)
    assert np.allclose(np.diff(motion.angles), 2 * np.pi / 180)
    assert length_drift(lk, motion) < 1e-6 * 100
    assert np.array_equal(motion.positions[0], lk.joints)
    # Ground pivots stay put.
    assert np.abs(motion.positions[:, [0, 3]] - lk.joints[[0, 3]]).max() == 0


def test_double_rocker_reports_its_range_and_dead_points():
    a, b, c = 80.0, 40.0, 90.0
    lk = four_bar(a, b, c)
    motion = simulate(lk, (0, 1))
    assert motion.status == "moving" and not motion.full_rotation
    lo, hi = motion.range
    assert len(motion.dead_points) == 2 and lo < 1.0 < hi
    assert motion.angles[motion.drawn_index] == pytest.approx(1.0)
    assert np.all(np.diff(motion.angles) > 0)
    # At a dead point of the input rocker, coupler and output rocker are in line: |AD| = b + c
    # or |b - c|.
    for k in (0, -1):
        ad = np.linalg.norm(motion.positions[k, 1] - motion.positions[k, 3])
        assert min(abs(ad - (b + c)), abs(ad - abs(b - c))) < 1e-2
    assert length_drift(lk, motion) < 1e-6 * 100


def test_structure_and_five_bar_are_reported_not_moved():
    truss = Linkage([[0, 0], [50, 80], [100, 0]], [(0, 1), (1, 2)], [0, 2])
    motion = simulate(truss)
    assert motion.status == "structure" and motion.dof == 0
    assert motion.positions.shape == (1, 3, 2)
    with pytest.raises(LinknetError, match="0 degrees of freedom"):
        motion.require_moving("truss.json")
    five = Linkage([[0, 0], [20, 40], [70, 60], [110, 30], [100, 0]],
                   [(0, 1), (1, 2), (2, 3), (3, 4)], [0, 4])
    motion = simulate(five)
    assert motion.status == "underconstrained" and motion.dof == 2
    with pytest.raises(LinknetError, match="2 degrees of freedom"):
        motion.require_moving()


def test_stephenson3_moves_with_constant_lengths():
    lk = stephenson3()
    assert lk.mobility() == 1 and kinematic_dof(lk) == 1
    motion = simulate(lk, (1, 2), steps=120)
    assert motion.moving
    assert np.ptp(motion.angles) > np.radians(60)
    assert length_drift(lk, motion) < 1e-6 * 150
    # The floating ternary really moves (the triad is solved, not frozen).
    assert np.ptp(motion.positions[:, 5], axis=0).max() > 5


def test_numerical_dof_sees_special_geometry():
    # A parallelogram with a third, parallel crank: Grübler counts 0, but it moves.
    pts = [[0, 0], [30, 40], [80, 40], [130, 40], [100, 0], [50, 0]]
    lk = Linkage(pts, [(0, 1), (1, 2), (2, 3), (1, 3), (3, 4), (2, 5)], [0, 4, 5])
    assert lk.mobility() == 0
    assert kinematic_dof(lk) == 1
    motion = simulate(lk, (0, 1), steps=72)
    assert motion.moving and motion.full_rotation
    assert length_drift(lk, motion) < 1e-6 * 130


def test_solve_pose_matches_scipy_least_squares():
    lk = stephenson3()
    rng = np.random.default_rng(0)
    guess = lk.joints + rng.normal(0, 3.0, lk.joints.shape)
    guess[list(lk.ground) + [2]] = lk.joints[list(lk.ground) + [2]]
    pos, residual = solve_pose(lk, fixed=[0, 1, 2], initial=guess)
    assert residual < 1e-9 * 150
    system = LoopClosure(lk.num_joints, lk.edges, lk.link_lengths(), [0, 1, 2])

    def fun(x):
        p = guess.copy()
        p[system.free] = x.reshape(-1, 2)
        return system.residual(p)

    def jac(x):
        p = guess.copy()
        p[system.free] = x.reshape(-1, 2)
        return system.jacobian(p)

    ref = least_squares(fun, guess[system.free].ravel(), jac=jac, xtol=1e-14, ftol=1e-14)
    assert np.allclose(pos[system.free].ravel(), ref.x, atol=1e-6)
    assert np.allclose(pos, lk.joints, atol=1e-6)  # back on the drawn branch


def test_jacobian_matches_finite_differences():
    lk = stephenson3()
    system = LoopClosure(lk.num_joints, lk.edges, lk.link_lengths() * 1.01, lk.ground)
    pos = lk.joints
    jac = system.jacobian(pos)
    eps = 1e-6
    for col, (j, k) in enumerate((j, k) for j in system.free for k in range(2)):
        p1, p2 = pos.copy(), pos.copy()
        p1[j, k] += eps
        p2[j, k] -= eps
        num = (system.residual(p1) - system.residual(p2)) / (2 * eps)
        assert np.allclose(jac[:, col], num, atol=1e-6)


def test_automatic_crank_prefers_a_full_turn():
    # Crank-rocker with the long rocker listed first: the short crank is the one that turns.
    lk = four_bar(30, 90, 80)
    assert crank_candidates(lk)[0] == (0, 1)
    motion = simulate(lk, steps=90)
    assert motion.crank == (0, 1) and motion.full_rotation
    # A triple rocker: nothing turns, the widest range wins.
    lk = four_bar(90, 110, 95)
    motion = simulate(lk, steps=90)
    assert motion.moving and not motion.full_rotation and motion.dead_points


def test_a_joint_held_by_two_ground_pivots_is_no_crank():
    """A four-bar plus a dyad 0-4-5 pinned to a third ground pivot 5: joint 4 is fixed by the two
    ground links, so (0, 4) and (5, 4) turn nothing; the four-bar's crank is chosen, and bars keep
    their lengths (the drive once turned 0-4 and stretched 4-5)."""
    base = four_bar(30, 90, 80)
    pts = np.vstack([base.joints, [[-40.0, -50.0]], [[-90.0, 10.0]]])
    lk = Linkage(pts, list(base.edges) + [(0, 4), (4, 5)], [0, 3, 5])
    assert (0, 4) not in crank_candidates(lk) and (5, 4) not in crank_candidates(lk)
    motion = simulate(lk, steps=90)
    assert motion.moving and motion.crank == (0, 1) and length_drift(lk, motion) < 1e-6
    assert simulate(lk, (0, 4)).status == "locked"


def test_bad_crank_is_a_user_error():
    with pytest.raises(LinknetError, match="crank"):
        simulate(four_bar(30, 90, 80), (1, 2))


def test_span_limits_the_sweep():
    motion = simulate(four_bar(30, 90, 80), (0, 1), steps=360, span=np.radians(10))
    lo, hi = motion.range
    assert hi - 1.0 == pytest.approx(np.radians(10)) and 1.0 - lo == pytest.approx(np.radians(10))
    assert not motion.dead_points and not motion.full_rotation


def test_span_off_the_grid_stops_at_the_span():
    motion = simulate(four_bar(30, 90, 80), (0, 1), steps=36, span=0.25)
    assert motion.range[1] - 1.0 == pytest.approx(0.25) and 1.0 - motion.range[0] == pytest.approx(0.25)
    assert motion.angles[-1] == pytest.approx(1.25) and motion.angles[0] == pytest.approx(0.75)
    assert len(motion.angles) == 5  # 0.75, 1 - 10 deg, 1, 1 + 10 deg, 1.25
