"""The ground detector (linknet.vision.ground): learned from labelled figures, it tells the pins
drawn with a ground symbol from the others on figures it has not seen."""

import numpy as np
import pytest

from linknet.config import Config
from linknet.data.datasets import make_sample
from linknet.evaluation.metrics import average_precision
from linknet.vision.ground import GroundDetector, ground_samples, train_ground_detector


class _Label:
    def __init__(self, linkage, width=800, height=600):
        self.linkage, self.width, self.height = linkage, width, height


def _figures(count, offset, style):
    config = Config()
    out = []
    for k in range(count):
        rendering, _ = make_sample("textbook", offset + k, style, config, 5)
        grey = rendering.image.mean(axis=2) / 255.0 if rendering.image.ndim == 3 else rendering.image / 255.0
        out.append((grey.astype(np.float32), _Label(rendering.linkage)))
    return out


def _detections(figures, rng):
    """The true joints (slightly off, as a detector places them) and three points on the page
    away from them, as false detections."""
    out = []
    for grey, label in figures:
        truth = label.linkage.joints + rng.normal(0, 1.5, label.linkage.joints.shape)
        false = rng.uniform([60, 60], [740, 540], (3, 2))
        out.append((np.vstack([truth, false]), np.zeros(len(truth) + 3)))
    return out


@pytest.fixture(scope="module")
def trained():
    figures = _figures(12, 0, "capsule_classic")
    rng = np.random.default_rng(0)
    dets = _detections(figures, rng)
    detector = train_ground_detector([g for g, _ in figures], [lb for _, lb in figures], dets, np.arange(12) % 3)
    return detector


def test_ground_pivots_score_above_the_other_pins_of_unseen_figures(trained):
    assert trained is not None
    assert trained.training["samples"] > 12 * 4 and 0 < trained.training["ground_samples"] < trained.training["samples"]
    figures = _figures(6, 100, "capsule_classic")
    scores, truth = [], []
    for grey, label in figures:
        p = trained.probability(grey, label.linkage.joints)
        assert np.all((p > 0) & (p < 1))
        scores.append(p)
        truth.append(np.isin(np.arange(label.linkage.num_joints), list(label.linkage.ground)))
    s, t = np.concatenate(scores), np.concatenate(truth)
    assert average_precision(s, t, int(t.sum())) > 0.9
    assert s[t].mean() > 0.5 > s[~t].mean()


def test_the_detector_is_kept_whole_in_its_state(trained):
    grey, label = _figures(1, 200, "capsule_classic")[0]
    again = GroundDetector.from_state(trained.to_state())
    assert np.allclose(again.probability(grey, label.linkage.joints), trained.probability(grey, label.linkage.joints))
    assert again.training == pytest.approx(trained.training)
    assert again.probability(grey, np.zeros((0, 2))).shape == (0,)


def test_samples_add_the_true_joints_no_detection_found():
    figures = _figures(1, 300, "capsule_classic")
    grey, label = figures[0]
    n = label.linkage.num_joints
    xs, ys = ground_samples(GroundDetector(), [grey], [label], [(np.zeros((0, 2)), np.zeros(0))])
    assert len(xs[0]) == n and ys[0].sum() == len(label.linkage.ground)


def test_no_detector_without_folds_to_calibrate_it():
    figures = _figures(2, 400, "capsule_classic")
    dets = _detections(figures, np.random.default_rng(1))
    assert train_ground_detector([g for g, _ in figures], [lb for _, lb in figures], dets, None) is None


def test_a_drawing_without_ground_symbols_leaves_the_evidence_out():
    # where no candidate looks like a ground pivot (p below SYMBOLS_DRAWN everywhere: a plot, a
    # frame drawn as a line) every pivot would pay for a symbol the drawing never draws; the
    # search then goes without the term, and the ground rules decide
    from linknet.candidates import Candidates
    from linknet.config import OptimizerConfig
    from linknet.pipeline import SYMBOLS_DRAWN, with_ground

    class Fixed:
        def __init__(self, p):
            self.p = np.asarray(p, np.float64)

        def probability(self, grey, xy):
            return self.p[: len(xy)]

    cands = Candidates(np.array([[10.0, 10.0], [50.0, 10.0], [30.0, 40.0]]), np.ones(3))
    config = OptimizerConfig(engine="exact")
    grey = np.ones((60, 60), np.float32)
    assert with_ground(cands, grey, config, Fixed([0.2, 0.3, 0.1])).ground_probability is None
    seen = with_ground(cands, grey, config, Fixed([0.2, SYMBOLS_DRAWN + 0.1, 0.1])).ground_probability
    assert seen == pytest.approx([0.2, SYMBOLS_DRAWN + 0.1, 0.1])
    assert with_ground(cands, grey, config, None).ground_probability is None


def test_serve_takes_the_ground_evidence_as_the_recognizer_does():
    # a session's joints, none of which reaches SYMBOLS_DRAWN: no symbols, no evidence
    from linknet.interface.web.session import _ground_evidence
    from linknet.pipeline import SYMBOLS_DRAWN

    low = [{"ground_p": 0.1}, {"ground_p": SYMBOLS_DRAWN - 0.01}]
    assert _ground_evidence(low) is None
    assert _ground_evidence(low + [{"ground_p": 0.9}]) == pytest.approx([0.1, SYMBOLS_DRAWN - 0.01, 0.9])
    assert _ground_evidence(low + [{"ground_p": None}]) is None
