import io

import numpy as np
import pytest
import torch
from test_geodesic import draw_toy_linkage

from linknet.candidates import Candidates
from linknet.data.labels import Label
from linknet.errors import LinknetError
from linknet.evaluation.metrics import (
    average_precision,
    match_joints,
    match_radius,
    mean_average_precision,
    pair_truth,
    scoring_truth,
)
from linknet.mechanics.linkage import Linkage
from linknet.vision.bodies import (
    BodyDetector,
    all_pairs,
    cached_geodesic_features,
    filter_unused_joints,
    pair_features,
    pair_samples,
    quadratic_map,
    fold_assignment,
    stacked_joint_detections,
    svm_dimension,
    train_body_detector,
)


def toy_dataset(n: int, width: int = 320, height: int = 240, seed: int = 0):
    """Toy figures with labels; ``subset`` alternates between two 'textbooks'."""
    images, labels = [], []
    for k in range(n):
        grey, joints, edges, _ = draw_toy_linkage(seed + k, width, height, false_joints=0)
        images.append(grey)
        labels.append(Label(f"images/{k}.png", width, height, Linkage(joints, edges, (0, 1)),
                            subset=f"book{k % 2}"))
    return images, labels


def label_detections(label: Label, seed: int, false_joints: int = 4):
    """Candidates made from a label: the true joints jittered by 2 px, plus false joints."""
    rng = np.random.default_rng(seed)
    true = label.joints + rng.normal(0, 2.0, label.joints.shape)
    false = rng.uniform([20, 20], [label.width - 20, label.height - 20], (false_joints, 2))
    conf = np.r_[rng.uniform(0.5, 2.0, len(true)), rng.uniform(-0.5, 1.0, false_joints)]
    return np.concatenate([true, false]), conf


def test_pair_features_of_every_method():
    t = np.array([[0, .1, .9], [.1, 0, .5], [.9, .5, 0]])
    d = np.array([[1, .95, .4], [.95, 1, .7], [.4, .7, 1]])
    conf = np.array([2.0, -1.0, 0.5])
    np.testing.assert_array_equal(all_pairs(3), [[0, 1], [0, 2], [1, 2]])
    np.testing.assert_allclose(pair_features(t, d, conf, "svm4"),
                               [[.1, .95, -1, 2], [.9, .4, .5, 2], [.5, .7, -1, .5]])
    np.testing.assert_allclose(pair_features(t, d, conf, "svm2"), [[.1, .95], [.9, .4], [.5, .7]])
    np.testing.assert_allclose(pair_features(t, d, conf, "dg"), [[.95], [.4], [.7]])
    np.testing.assert_allclose(pair_features(t, d, conf, "tg"), [[.1], [.9], [.5]])
    assert pair_features(np.zeros((1, 1)), np.ones((1, 1)), [1.0], "svm4").shape == (0, 4)
    with pytest.raises(LinknetError, match="unknown body detection method"):
        pair_features(t, d, conf, "svm3")
    through = np.zeros((3, 3, 3), bool)
    through[0, 2, 1] = through[2, 0, 1] = True  # the 0-2 path runs through joint 1
    np.testing.assert_allclose(pair_features(t, d, conf, "svm6", through),
                               [[.1, .95, -1, 2, 0, 0], [.9, .4, .5, 2, 1, -1], [.5, .7, -1, .5, 0, 0]])
    with pytest.raises(ValueError, match="svm6 needs"):
        pair_features(t, d, conf, "svm6")
    segment = np.array([[0, .02, 1], [.02, 0, .3], [1, .3, 0]])
    np.testing.assert_allclose(pair_features(t, d, conf, "svm7", through, segment)[:, 6], [.02, 1, .3])
    np.testing.assert_allclose(pair_features(t, d, conf, "svm7", through, segment)[:, :6],
                               pair_features(t, d, conf, "svm6", through))
    with pytest.raises(ValueError, match="svm7 needs the \\(3, 3\\) segment"):
        pair_features(t, d, conf, "svm7", through)


def test_quadratic_map_holds_the_features_then_every_product_once():
    z = torch.tensor([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(quadratic_map(z).numpy(), [[1, 2, 3, 1, 2, 3, 4, 6, 9]])
    assert svm_dimension("svm7") == 7 + 28 and svm_dimension("svm6") == 6


def test_unsupervised_scores_keep_a_straight_ink_bar_and_drop_blank_paper():
    grey = np.ones((80, 120), np.float32)
    grey[20, 10:71] = 0.0
    joints = np.array([[10.0, 20.0], [70.0, 20.0], [100.0, 70.0]])
    conf = np.ones(3)
    for method in ("dg", "tg"):
        out = BodyDetector(method).score(grey, joints, conf)
        if method == "tg":
            np.testing.assert_array_equal(out.edges, [[0, 1]])
        else:  # on blank paper the cheapest path is straight too: d_g cannot tell (section 5.2)
            assert [0, 1] in out.edges.tolist()
        assert np.all(out.edge_confidence > 0)


def test_filter_unused_joints_drops_joints_without_connections():
    cands = Candidates(np.arange(10.0).reshape(5, 2), np.arange(5.0), [[0, 3], [3, 4]], [1.0, 2.0])
    kept = filter_unused_joints(cands)
    np.testing.assert_array_equal(kept.joints, [[0, 1], [6, 7], [8, 9]])
    np.testing.assert_array_equal(kept.joint_confidence, [0, 3, 4])
    np.testing.assert_array_equal(kept.edges, [[0, 1], [1, 2]])
    np.testing.assert_array_equal(kept.edge_confidence, [1, 2])
    assert filter_unused_joints(Candidates(np.zeros((2, 2)), np.zeros(2))).num_joints == 0


def test_pair_truth_matches_joints_and_ignores_extra_points():
    lk = Linkage(np.array([[100.0, 100.0], [200.0, 100.0], [200.0, 200.0]]), [(0, 1), (1, 2)])
    label = Label("x.png", 400, 300, lk, extra_points=np.array([[300.0, 250.0]]))
    # detections: near 1, near 0, near 2, a tracer point, a false joint
    xy = np.array([[203.0, 98.0], [99.0, 104.0], [195.0, 196.0], [301.0, 251.0], [50.0, 250.0]])
    conf = np.array([3.0, 2.0, 1.0, 1.0, 0.5])
    pairs = all_pairs(5)
    truth = scoring_truth(label)
    match = match_joints(xy, conf, truth.linkage.joints, match_radius(400, 300), truth.ignore_xy)
    is_true, scored = pair_truth(pairs, match.pred_to_true, truth.linkage.edges)
    truth = {tuple(p) for p, y in zip(pairs.tolist(), is_true) if y}
    assert truth == {(0, 1), (0, 2)}
    assert {tuple(p) for p, s in zip(pairs.tolist(), scored) if not s} == {(0, 3), (1, 3), (2, 3), (3, 4)}


def evaluate_bodies(detector: BodyDetector, images, labels, detections, cache: dict | None = None) -> dict:
    """Body AP (section 6.3) over every pair of the given joint detections, pooled and per subset.

    A pair is a true positive when its joints match true joints that share a true edge, each true
    edge once; the recall denominator is every true edge, so undetected ones count as missed.
    """
    per_subset: dict[str, list] = {}
    for grey, label, (xy, conf) in zip(images, labels, detections):
        features = cached_geodesic_features(grey, xy, detector.geodesic, cache) if len(xy) > 1 else None
        pairs, pconf = detector.score_pairs(grey, xy, conf, features)
        truth = scoring_truth(label)
        match = match_joints(xy, conf, truth.linkage.joints, match_radius(label.width, label.height), truth.ignore_xy)
        tp, scored = pair_truth(pairs, match.pred_to_true, truth.linkage.edges, confidence=pconf)
        entry = per_subset.setdefault(label.subset or "all", [[], [], 0])
        entry[0].append(pconf[scored])
        entry[1].append(tp[scored])
        entry[2] += len(truth.linkage.edges)
    pooled = [np.concatenate([c for e in per_subset.values() for c in e[0]]),
              np.concatenate([t for e in per_subset.values() for t in e[1]]),
              sum(e[2] for e in per_subset.values())]
    aps = {s: average_precision(np.concatenate(c), np.concatenate(t), n) for s, (c, t, n) in per_subset.items()}
    return {"ap": average_precision(*pooled), "ap_per_subset": aps, "map": mean_average_precision(aps),
            "true_edges": int(pooled[2]), "pairs": int(len(pooled[0]))}


class RecordingJointTrainer:
    """A fake g1: 'training' records the images; detection derives candidates from the label."""

    def __init__(self, images, labels):
        self.ids = {id(im): k for k, im in enumerate(images)}
        self.labels = labels
        self.trained_on: list[set[int]] = []
        self.detected: dict[int, int] = {}

    def train(self, images, labels):
        self.trained_on.append({self.ids[id(im)] for im in images})
        return len(self.trained_on) - 1

    def detect(self, detector, grey):
        k = self.ids[id(grey)]
        assert k not in self.detected, "an image was detected twice"
        self.detected[k] = detector
        return label_detections(self.labels[k], seed=100 + k)


def test_stacked_training_never_detects_an_image_with_a_detector_trained_on_it():
    images, labels = toy_dataset(7)
    rec = RecordingJointTrainer(images, labels)
    detections, fold = stacked_joint_detections(images, labels, rec.train, rec.detect, folds=3, seed=1)
    assert len(rec.trained_on) == 3
    assert sorted(rec.detected) == list(range(7))
    for k, detector in rec.detected.items():
        assert k not in rec.trained_on[detector]
        assert rec.trained_on[detector] == set(np.nonzero(fold != fold[k])[0].tolist())
    assert np.bincount(fold).tolist() in ([3, 2, 2], [2, 3, 2], [2, 2, 3])
    for k, (xy, conf) in enumerate(detections):
        np.testing.assert_array_equal(xy, label_detections(labels[k], seed=100 + k)[0])


def test_grouped_folds_keep_each_subset_whole():
    subsets = ["a"] * 4 + ["b"] * 3 + ["c"] * 5 + ["d"] * 2 + ["e"] * 2 + ["f"] * 3
    fold = fold_assignment(len(subsets), 5, seed=2, groups=subsets)
    assert len(set(fold.tolist())) == 5
    for s in set(subsets):
        assert len({f for f, t in zip(fold, subsets) if t == s}) == 1
    # fewer subsets than folds: one fold per subset; a single subset (or none named): random folds
    assert len(set(fold_assignment(6, 5, groups=list("aabbcc")).tolist())) == 3
    np.testing.assert_array_equal(fold_assignment(9, 3, 4, groups=[None] * 9), fold_assignment(9, 3, 4))
    assert np.bincount(fold_assignment(9, 3, 4)).tolist() == [3, 3, 3]


def test_svm4_learns_body_connections_and_round_trips_its_state():
    images, labels = toy_dataset(8)
    rec = RecordingJointTrainer(images, labels)
    train, test = slice(0, 6), slice(6, 8)
    cache: dict = {}
    det = train_body_detector(images[train], labels[train], rec.train, rec.detect, method="svm4", folds=3,
                              cache=cache)
    assert len(det.training["detections"]) == 6 and det.training["true_pairs"] > 0
    assert det.training["losses"][-1] < det.training["losses"][0]
    # The stashed detections train the other variants without running g1 again.
    svm2 = train_body_detector(images[train], labels[train], method="svm2",
                               detections=det.training["detections"], cache=cache)
    svm6 = train_body_detector(images[train], labels[train], method="svm6",
                               detections=det.training["detections"], cache=cache)
    svm7 = train_body_detector(images[train], labels[train], method="svm7",
                               detections=det.training["detections"], cache=cache)
    assert svm7.weight.shape == (35,) and svm7.mean.shape == (7,)
    tg = BodyDetector("tg")
    held_out = [label_detections(lb, seed=200 + k) for k, lb in enumerate(labels[test])]
    ap = {name: evaluate_bodies(d, images[test], labels[test], held_out, cache=cache)
          for name, d in (("svm4", det), ("svm2", svm2), ("tg", tg), ("svm6", svm6), ("svm7", svm7))}
    assert ap["svm4"]["ap"] > 0.7
    assert ap["svm4"]["ap"] >= ap["tg"]["ap"]
    assert ap["svm6"]["ap"] > 0.7 and ap["svm7"]["ap"] > 0.7
    assert set(ap["svm4"]["ap_per_subset"]) == {"book0", "book1"}

    for trained in (det, svm7):
        buf = io.BytesIO()
        torch.save(trained.to_state(), buf)
        buf.seek(0)
        again = BodyDetector.from_state(torch.load(buf, weights_only=True))
        xy, conf = held_out[0]
        a, b = trained.score(images[6], xy, conf), again.score(images[6], xy, conf)
        np.testing.assert_array_equal(a.edges, b.edges)
        np.testing.assert_allclose(a.edge_confidence, b.edge_confidence)
        assert np.all(a.edge_confidence > 0)


def test_body_ap_of_a_known_case():
    """Two separate bars: t_g separates them perfectly; a missed joint halves the recall."""
    grey = np.ones((100, 200), np.float32)
    grey[20, 20:81] = 0.0
    grey[70, 120:181] = 0.0
    lk = Linkage(np.array([[20.0, 20.0], [80.0, 20.0], [120.0, 70.0], [180.0, 70.0]]), [(0, 1), (2, 3)])
    label = Label("x.png", 200, 100, lk)
    both = evaluate_bodies(BodyDetector("tg"), [grey], [label], [(lk.joints, np.ones(4))])
    assert both["ap"] == pytest.approx(1.0) and both["true_edges"] == 2 and both["pairs"] == 6
    missed = evaluate_bodies(BodyDetector("tg"), [grey], [label], [(lk.joints[:3], np.ones(3))])
    assert missed["ap"] == pytest.approx(0.5)


def test_training_needs_true_and_false_pairs():
    images, labels = toy_dataset(2)
    lonely = [(np.array([[5.0, 5.0], [300.0, 200.0]]), np.ones(2))] * 2
    with pytest.raises(LinknetError, match="true and false"):
        train_body_detector(images, labels, method="svm2", detections=lonely)
    with pytest.raises(LinknetError, match="at least 2 images"):
        stacked_joint_detections(images[:1], labels[:1], lambda a, b: None, lambda a, b: None)
    samples = pair_samples(images, labels, lonely)
    assert samples.features("svm4")[0].shape == (2, 4)
    with pytest.raises(ValueError, match="untrained"):
        BodyDetector("svm4").confidence(np.zeros((1, 4)))


def test_the_calibration_may_take_folds_of_its_own():
    """``calibration_fold`` (bodies.calibrate_by_subset): the Platt maps are fitted on the pair
    scores of SVMs trained without each image's fold of whole subsets; the stacking's folds and
    the SVM stay as they were."""
    from linknet.config import config_from_dict
    from linknet.pipeline import calibration_folds
    from linknet.vision.bodies import out_of_fold_calibration

    images, labels = toy_dataset(8)
    detections = [label_detections(lb, seed=300 + k) for k, lb in enumerate(labels)]
    stack = np.array([0, 1, 2, 3, 0, 1, 2, 3])
    assert calibration_folds(config_from_dict({}), labels, 0) is None
    grouped = calibration_folds(config_from_dict({"bodies": {"calibrate_by_subset": True}}), labels, 0)
    assert len({f for f, lb in zip(grouped, labels) if lb.subset == "book0"}) == 1
    assert len(set(grouped.tolist())) == 2
    plain = train_body_detector(images, labels, method="svm4", detections=detections, fold=stack)
    own = train_body_detector(images, labels, method="svm4", detections=detections, fold=stack,
                              calibration_fold=grouped)
    np.testing.assert_array_equal(plain.weight, own.weight)
    np.testing.assert_array_equal(plain.training["fold"], own.training["fold"])
    samples = pair_samples(images, labels, detections)
    want = out_of_fold_calibration(samples, labels, grouped, "svm4")
    got = own.training["calibration"]
    assert (got.bodies.a, got.bodies.b) == pytest.approx((want.bodies.a, want.bodies.b))
    assert (got.bodies.a, got.bodies.b) != pytest.approx((plain.training["calibration"].bodies.a,
                                                          plain.training["calibration"].bodies.b))
