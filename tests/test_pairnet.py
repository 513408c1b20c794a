"""The learned pair verifier (linknet.vision.pairnet) and the body method that reads it (svm8)."""

import numpy as np
import pytest
import torch

from linknet.vision.bodies import BodyDetector, all_pairs, pair_features, sampled_pairs
from linknet.vision.pairnet import (
    ACROSS,
    ALONG,
    PairVerifier,
    pair_strips,
    stacked_pair_verifier,
    train_pair_verifier,
    training_pairs,
)


def test_a_bar_runs_along_the_middle_of_its_strip_and_reversing_the_pair_flips_it():
    grey = np.ones((120, 200), np.float32)
    grey[60, 20:181] = 0.0  # a bar from (20.5, 60.5) to (180.5, 60.5)
    joints = np.array([[30.5, 60.5], [170.5, 60.5], [30.5, 110.5]])
    strips = pair_strips(grey, joints, np.array([[0, 1], [1, 0], [0, 2]]))
    assert strips.shape == (3, 2, ACROSS, ALONG)
    rows = strips[0, 0].sum(1)
    assert rows.argmax() == ACROSS // 2 and rows[0] == 0 and rows[-1] == 0
    assert float(strips[0, 0, ACROSS // 2].min()) > 0.9  # the bar, its whole length
    torch.testing.assert_close(strips[1], strips[0].flip(1, 2))
    assert float(strips[2, 0].mean()) < 0.1  # no bar down to the third joint
    assert (strips[:, 1] >= strips[:, 0] - 1e-6).all()  # the dilated channel holds every ink sample


def _bars(rng, n=16, size=(128, 160)):
    """Images of 4 points; some pairs joined by a bar, the others not (a tracer dot at each point)."""
    from skimage.draw import disk, line_aa

    images, joints, truth = [], [], []
    for _ in range(n):
        grey = np.ones(size, np.float32)
        xy = rng.uniform([15, 15], [size[1] - 15, size[0] - 15], (4, 2))
        pairs = all_pairs(4)
        joined = rng.random(len(pairs)) < 0.4
        for (i, j), on in zip(pairs, joined):
            if on:
                r, c, v = line_aa(int(xy[i, 1]), int(xy[i, 0]), int(xy[j, 1]), int(xy[j, 0]))
                grey[r, c] = np.minimum(grey[r, c], 1 - v)
        for x, y in xy:
            rr, cc = disk((y, x), 3, shape=size)
            grey[rr, cc] = 0.0
        images.append(grey)
        joints.append(xy + 0.5)
        truth.append(joined)
    return images, joints, truth


def test_the_verifier_learns_which_pairs_a_bar_joins_and_its_scores_are_symmetric():
    rng = np.random.default_rng(0)
    images, joints, truth = _bars(rng, 40)
    scored = [np.ones(len(t), bool) for t in truth]
    strips, lengths, ys = training_pairs(images[:32], joints[:32], truth[:32], scored[:32])
    assert len(ys) == 32 * 6 and ys.sum() == sum(t.sum() for t in truth[:32])
    verifier = train_pair_verifier(strips, lengths, ys, epochs=15, batch=32, width=8, seed=0)
    assert verifier.training["pairs"] == len(ys) and verifier.training["final_loss"] < 0.5
    right = total = 0
    for grey, xy, t in zip(images[32:], joints[32:], truth[32:]):
        m = verifier.matrix(grey, xy)
        np.testing.assert_allclose(m, m.T)
        i, j = all_pairs(4).T
        right += int(((m[i, j] > 0) == t).sum())
        total += len(t)
    assert right / total > 0.9


def test_stacked_verifier_gives_every_image_logits_of_a_verifier_that_never_saw_it():
    rng = np.random.default_rng(1)
    images, joints, truth = _bars(rng, 6)
    scored = [np.ones(len(t), bool) for t in truth]
    fold = np.array([0, 0, 0, 1, 1, 1])
    final, logits = stacked_pair_verifier(images, joints, truth, scored, fold, epochs=1, batch=16, width=4)
    assert final.training["pairs"] == 36 and [m.shape for m in logits] == [(4, 4)] * 6
    alone = train_pair_verifier(*training_pairs(images[3:], joints[3:], truth[3:], scored[3:]),
                                epochs=1, batch=16, width=4)
    np.testing.assert_allclose(logits[0], alone.matrix(images[0], joints[0]), atol=1e-6)


def test_fold_epochs_shorten_the_fold_verifiers_only():
    rng = np.random.default_rng(1)
    images, joints, truth = _bars(rng, 6)
    scored = [np.ones(len(t), bool) for t in truth]
    fold = np.array([0, 0, 0, 1, 1, 1])
    final, logits = stacked_pair_verifier(images, joints, truth, scored, fold, fold_epochs=1, epochs=2,
                                          batch=16, width=4)
    assert final.training["epochs"] == 2
    alone = train_pair_verifier(*training_pairs(images[3:], joints[3:], truth[3:], scored[3:]),
                                epochs=1, batch=16, width=4)
    np.testing.assert_allclose(logits[0], alone.matrix(images[0], joints[0]), atol=1e-6)
    longer = train_pair_verifier(*training_pairs(images[3:], joints[3:], truth[3:], scored[3:]),
                                 epochs=2, batch=16, width=4)
    assert not np.allclose(logits[0], longer.matrix(images[0], joints[0]), atol=1e-6)


def test_svm8_reads_the_verifiers_logit_and_round_trips_with_it():
    k = 3
    t, d = np.full((k, k), 0.1), np.full((k, k), 0.9)
    through, segment = np.zeros((k, k, k), bool), np.full((k, k), 0.2)
    net = np.array([[0, 2.0, -1.0], [2.0, 0, 3.0], [-1.0, 3.0, 0]])
    feats = pair_features(t, d, np.ones(k), "svm8", through, segment, net)
    np.testing.assert_allclose(feats[:, -1], [2.0, -1.0, 3.0])
    with pytest.raises(ValueError, match="svm8 needs the \\(3, 3\\) logits"):
        pair_features(t, d, np.ones(k), "svm8", through, segment)
    verifier = PairVerifier()
    det = BodyDetector("svm8", np.arange(1, 45, dtype=float), 0.5, verifier=verifier)
    back = BodyDetector.from_state(det.to_state())
    assert back.verifier is not None
    for a, b in zip(verifier.net.state_dict().values(), back.verifier.net.state_dict().values()):
        torch.testing.assert_close(a, b)
    state = det.to_state()
    del state["verifier"]
    with pytest.raises(KeyError, match="verifier"):
        BodyDetector.from_state(state)
    grey = np.ones((64, 64), np.float32)
    xy = np.array([[10.5, 10.5], [50.5, 10.5], [30.5, 50.5]])
    pairs, conf = back.score_pairs(grey, xy, np.ones(3))
    assert pairs.shape == (3, 2) and np.isfinite(conf).all()
    assert "verifier" not in BodyDetector("svm7", np.ones(35), 0.0).to_state()


def test_the_verifier_learns_from_every_true_pair_and_a_fraction_of_the_false_ones():
    rng = np.random.default_rng(2)
    truth = [(rng.random(400) < 0.1, rng.random(400) < 0.9) for _ in range(5)]
    keep = sampled_pairs(truth, 0.3, seed=0)
    for (t, s), k in zip(truth, keep):
        assert not (k & ~s).any()  # an unscored pair never
        assert (k[t & s]).all()  # every scored true pair
        false = s & ~t
        assert 0.2 < k[false].mean() < 0.4
    assert all((k == s).all() for (_, s), k in zip(truth, sampled_pairs(truth, 1.0, seed=0)))
    np.testing.assert_array_equal(np.concatenate(keep), np.concatenate(sampled_pairs(truth, 0.3, seed=0)))
