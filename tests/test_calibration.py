import numpy as np
import pytest

from linknet.calibration import Calibration, Platt, expected_calibration_error, fit_calibration, reliability


def _logistic_sample(a, b, n=20000, seed=0):
    rng = np.random.default_rng(seed)
    s = rng.normal(0.0, 2.0, n)
    y = rng.random(n) < 1 / (1 + np.exp(-(a * s + b)))
    return s, y


def test_platt_recovers_a_logistic_map():
    s, y = _logistic_sample(1.7, -0.8)
    p = Platt.fit(s, y)
    assert p.a == pytest.approx(1.7, rel=0.08) and p.b == pytest.approx(-0.8, abs=0.08)
    assert expected_calibration_error(p(s), y) < 0.02


def test_platt_is_monotone_and_never_certain():
    s = np.array([-3.0, -1.0, 0.5, 2.0, 4.0] * 10)
    y = s > 0  # separable: an unsmoothed fit would run to probabilities of exactly 0 and 1
    p = Platt.fit(s, y)
    probs = p(np.linspace(-50, 50, 101))
    assert np.all(np.diff(probs) >= 0) and probs.min() > 0 and probs.max() < 1
    assert np.isfinite(p.log_odds([-1e6, 1e6])).all()


def test_platt_needs_both_classes():
    with pytest.raises(ValueError, match="true and false"):
        Platt.fit([1.0, 2.0], [True, True])


def test_an_overconfident_map_has_a_large_calibration_error():
    s, y = _logistic_sample(1.0, 0.0, seed=1)
    good = Platt.fit(s, y)
    assert expected_calibration_error(Platt(5.0, 0.0)(s), y) > 3 * expected_calibration_error(good(s), y)


def test_reliability_bins():
    p = np.array([0.05, 0.05, 0.95, 0.95, 0.55])
    y = np.array([False, False, True, False, True])
    mean_p, frac, count = reliability(p, y, bins=10)
    assert count.tolist() == [2, 0, 0, 0, 0, 1, 0, 0, 0, 2]
    assert frac[0] == 0 and frac[9] == 0.5 and np.isnan(frac[1])
    assert expected_calibration_error(p, y) == pytest.approx((2 * 0.05 + 0.45 + 2 * 0.45) / 5)


def test_calibration_state_round_trip():
    s, y = _logistic_sample(1.2, 0.3)
    c = fit_calibration(s, y, s * 2, y)
    back = Calibration.from_state(c.to_state())
    assert back.joints == c.joints and back.bodies == c.bodies
    assert back.stats["joint_samples"] == len(s) and back.stats["pair_ece"] < 0.05


def test_a_pair_given_its_joints_has_its_own_map():
    # pairs of two true joints are true edges more often than pairs that may hold a false joint: the map fitted on them alone says so, and it survives the checkpoint
    s, y_given = _logistic_sample(1.2, 1.5, seed=2)
    _, y_other = _logistic_sample(1.2, -1.0, seed=3)
    both = np.random.default_rng(4).random(len(s)) < 0.5
    y = np.where(both, y_given, y_other)
    c = fit_calibration(s, y, s, y, both)
    given = c.pairs_given_joints
    assert given.a == pytest.approx(1.2, rel=0.1) and given.b == pytest.approx(1.5, abs=0.1)
    assert given(s).mean() > c.bodies(s).mean() + 0.1  # the pooled map holds the false joints too
    assert c.stats["given_samples"] == both.sum()
    back = Calibration.from_state(c.to_state())
    assert back.pairs_given_joints == given
    # without the mask (or without both kinds among the pairs of true joints): no such map
    assert fit_calibration(s, y, s, y).pairs_given_joints is None
    assert Calibration.from_state(fit_calibration(s, y, s, y).to_state()).pairs_given_joints is None
    assert fit_calibration(s, y, s, y | both, both).pairs_given_joints is None


def test_a_pairs_score_is_evidence_about_its_joints():
    # pairs of two true joints score higher than pairs holding a false one: the map of "both
    # true" and its share give a log-likelihood ratio that grows with the score, recovers the
    # generating one, and survives the checkpoint
    rng = np.random.default_rng(5)
    both = rng.random(20000) < 0.7
    s = np.where(both, rng.normal(1.0, 1.0, len(both)), rng.normal(-1.0, 1.0, len(both)))
    y = both & (rng.random(len(both)) < 0.8)
    c = fit_calibration(s, y, s, y, both)
    assert c.both_true_rate == pytest.approx(both.mean())
    grid = np.array([-2.0, 0.0, 2.0])
    # two unit normals at -1 and +1: log N(s; 1, 1) / N(s; -1, 1) = 2 s
    assert c.joint_support(grid) == pytest.approx(2 * grid, abs=0.1)
    back = Calibration.from_state(c.to_state())
    assert back.pairs_both_true == c.pairs_both_true and back.both_true_rate == c.both_true_rate
    # a checkpoint made before the map (or a fit without the mask): no support
    state = c.to_state()
    del state["pairs_both_true"], state["both_true_rate"]
    assert Calibration.from_state(state).joint_support(grid) is None
    assert fit_calibration(s, y, s, y).joint_support(grid) is None
