"""The learned pin detector (linknet.vision.learned): targets, augmentation, learning, fusion with
the HOG detector, and the checkpoint."""

from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from linknet.config import load_config
from linknet.evaluation.metrics import match_joints
from linknet.mechanics.linkage import Linkage
import linknet.pipeline as pipeline
from linknet.pipeline import Model, load_model, model_fingerprint, save_model
from linknet.vision.bodies import BodyDetector
from linknet.vision.joints import build_joint_detector
from linknet.vision.learned import (
    STRIDE,
    FusedJointDetector,
    LearnedJointDetector,
    PinNet,
    _augment,
    fit_fusion,
    network_input,
    targets,
    train_learned_detector,
)


@dataclass
class _Label:
    linkage: Linkage
    extra_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def _discs(rng, n_images=24, size=(160, 192)):
    """White images with 2-4 black rings (pins) joined by bars, and the rings' centres."""
    from skimage.draw import circle_perimeter, line_aa

    images, labels = [], []
    for _ in range(n_images):
        grey = np.ones(size, np.float32)
        k = int(rng.integers(2, 5))
        pts = []
        while len(pts) < k:
            p = rng.uniform([20, 20], [size[1] - 20, size[0] - 20])
            if all(np.hypot(*(p - q)) > 40 for q in pts):
                pts.append(p)
        pts = np.array(pts)
        for a, b in zip(pts[:-1], pts[1:]):
            rr, cc, val = line_aa(int(a[1]), int(a[0]), int(b[1]), int(b[0]))
            grey[rr, cc] = np.minimum(grey[rr, cc], 1 - val)
        for x, y in pts:
            for r in (5, 6):
                rr, cc = circle_perimeter(int(round(y)), int(round(x)), r, shape=size)
                grey[rr, cc] = 0.0
        images.append(grey)
        # the rings are centred on pixel (x, y); the detectors report pixel centres at + 0.5
        labels.append(_Label(Linkage(np.round(pts) + 0.5, tuple((i, i + 1) for i in range(k - 1)), (0,))))
    return images, labels


def test_targets_peak_at_the_pins_and_leave_tracer_points_out():
    heat, weight, cells, offsets, ground = targets((20, 30), np.array([[41.0, 22.0], [90.0, 60.0]]),
                                                   np.array([1]), np.array([[10.0, 70.0]]))
    assert cells.tolist() == [[5, 10], [15, 22]]
    assert np.allclose(offsets.numpy(), [[41 / STRIDE - 10, 22 / STRIDE - 5], [90 / STRIDE - 22, 60 / STRIDE - 15]])
    assert ground.tolist() == [0.0, 1.0]
    assert heat[5, 10] == 1.0 and heat[15, 22] == 1.0 and heat[0, 0] < 1e-6
    assert weight[17, 2] == 0.0 and weight[5, 10] == 1.0


def test_augmentation_moves_the_points_with_the_pixels():
    rng = np.random.default_rng(0)
    for _ in range(12):
        img = torch.zeros(1, 70, 90)
        img[0, 31, 52] = 1.0  # network-input pixel (x 52, y 31): working pixels [104, 106) x [62, 64)
        patch, (moved,) = _augment(rng, img, [np.array([[105.0, 63.0]])], crop=96)
        assert patch.shape == (1, 96, 96)
        row, col = np.unravel_index(int(patch[0].argmax()), patch.shape[1:])
        x, y = moved[0] / 2
        assert abs(x - (col + 0.5)) < 1e-6 and abs(y - (row + 0.5)) < 1e-6


def test_the_network_learns_to_find_pins():
    rng = np.random.default_rng(1)
    images, labels = _discs(rng, 40)
    det = train_learned_detector(images[:32], labels[:32], epochs=25, crop=64, batch=8, lr=5e-3, width=8, seed=0)
    assert det.training["steps"] == 100 and det.training["final_loss"] < 2.0
    found = total = 0
    for grey, lab in zip(images[32:], labels[32:]):
        xy, logit = det.detect(grey)
        m = match_joints(xy, logit, lab.linkage.joints, 6.0)
        found += int(m.is_tp[:len(lab.linkage.joints) + 1].sum())
        total += lab.linkage.num_joints
    assert found / total > 0.8, (found, total)


def test_network_input_and_maps_fit_any_size():
    det = LearnedJointDetector(PinNet(8))
    for shape in [(97, 131), (120, 160), (33, 35)]:
        x = network_input(np.ones(shape, np.float32))
        assert x.shape[-2] % 4 == 0 and x.shape[-1] % 4 == 0 and float(x.abs().max()) == 0.0
        assert det.maps(np.ones(shape, np.float32)).shape[1:] == ((shape[0] - 1) // STRIDE + 1,
                                                                   (shape[1] - 1) // STRIDE + 1)


def _hog_and_net():
    cfg = load_config()
    hog = build_joint_detector(cfg.joints, cfg.features)
    torch.manual_seed(0)
    return cfg, hog, LearnedJointDetector(PinNet(8), threshold=-1e9)


def test_fusion_merges_the_two_candidate_sets():
    cfg, hog, net = _hog_and_net()
    grey = _discs(np.random.default_rng(2), 1)[0][0]
    fused = FusedJointDetector(hog, net, (1.0, 0.5, -0.25), floor=-np.inf)
    xy, h, n, proposed = fused.parts(grey, threshold=-1e9)
    hxy, hconf = hog.detect(grey, threshold=-1e9)
    assert proposed.sum() == len(hxy) and np.allclose(xy[proposed], hxy) and np.allclose(h[proposed], hconf)
    # every network peak is a HOG candidate or joins; none joins within the radius of another
    nxy, _ = net.detect(grey)
    for p in nxy:
        assert np.linalg.norm(xy - p, axis=1).min() <= net.nms_radius + 1e-9
    assert np.linalg.norm(xy[~proposed][:, None] - hxy[None], axis=2).min() > net.nms_radius
    # the HOG confidence of a joined candidate is its window's, as detect would report it
    assert np.allclose(h[proposed], hog.confidence_at(hog.votes(grey), xy[proposed]))
    out_xy, out_conf = fused.detect(grey, threshold=-1e9)
    assert np.allclose(np.sort(out_conf), np.sort(1.0 * h + 0.5 * n - 0.25))
    assert np.all(np.diff(out_conf) <= 0)
    # the floor keeps every HOG proposal and only the network's sure ones
    strict = FusedJointDetector(hog, net, (1.0, 0.5, -0.25), floor=np.inf)
    assert len(strict.detect(grey, threshold=-1e9)[0]) == len(hxy)


def test_fusion_fit_trusts_the_informative_detector(tmp_path):
    cfg, hog, net = _hog_and_net()
    images, labels = _discs(np.random.default_rng(3), 6)
    trained = train_learned_detector(images, labels, epochs=20, crop=64, batch=6, lr=5e-3, width=8, seed=0)
    weights, stats = fit_fusion(hog, trained, images, labels, lambda f, g: f.parts(g, threshold=-1e9), 0.05)
    assert stats["true"] > 0 and stats["candidates"] > stats["true"]
    # the untrained HOG detector's scores carry nothing; the network's logits do
    assert weights[1] > 0 and weights[1] > abs(weights[0])
    # with the strokes ending at each candidate a fourth weight (learned.strokes), kept by the checkpoint
    four, _ = fit_fusion(hog, trained, images, labels, lambda f, g: f.parts(g, threshold=-1e9), 0.05, strokes=True)
    assert len(four) == 4 and four[1] > 0
    model = Model(cfg, FusedJointDetector(hog, trained, four), BodyDetector("svm4", np.ones(4), 0.0))
    again = load_model(save_model(model, tmp_path / "m.pt"))
    assert again.joints.weights == four and again.joints.uses_strokes
    assert np.allclose(again.joints.detect(images[0], threshold=-1e9)[1], model.joints.detect(images[0], threshold=-1e9)[1])


def test_a_fused_model_round_trips_through_its_checkpoint(tmp_path):
    cfg, hog, net = _hog_and_net()
    plain = Model(cfg, hog, BodyDetector("svm4", np.ones(4), 0.0))
    fused = Model(cfg, FusedJointDetector(hog, net, (0.7, 1.3, 0.2)), plain.bodies)
    assert model_fingerprint(fused) != model_fingerprint(plain)
    again = load_model(save_model(fused, tmp_path / "m.pt"))
    assert isinstance(again.joints, FusedJointDetector) and again.joints.weights == (0.7, 1.3, 0.2)
    assert model_fingerprint(again) == model_fingerprint(fused)
    grey = _discs(np.random.default_rng(4), 1)[0][0]
    for a, b in zip(again.joints.detect(grey, threshold=-1e9), fused.joints.detect(grey, threshold=-1e9)):
        assert np.allclose(a, b)
    # a model without the network stores none and loads as a plain HOG detector
    state = torch.load(save_model(plain, tmp_path / "p.pt"), weights_only=True)
    assert "learned" not in state
    assert not isinstance(load_model(tmp_path / "p.pt").joints, FusedJointDetector)


@pytest.mark.parametrize("shape", [(150, 200)])
def test_confidence_at_is_what_detect_reports(shape):
    cfg, hog, _ = _hog_and_net()
    torch.manual_seed(5)
    hog.weight.normal_(0, 0.1)
    grey = _discs(np.random.default_rng(5), 1, shape)[0][0]
    xy, conf = hog.detect(grey, threshold=-1e9)
    assert len(xy) > 3
    assert np.allclose(hog.confidence_at(hog.votes(grey), xy), conf, atol=1e-5)


def test_largest_logit_near_a_point_reads_the_square_of_cells_around_it():
    from linknet.vision.learned import STRIDE, _max_near

    m = torch.full((10, 12), -5.0)
    m[2, 3], m[9, 11], m[5, 8] = 1.0, 2.0, 3.0
    # radius 8 px = 2 cells: the point at cell (row 4, col 3) sees (2, 3); the one at (7, 11) sees
    # (9, 11), not (5, 8), 3 columns away; a point past the map's edge reads its nearest cell's square
    xy = np.array([[3, 4], [11, 7], [8, 5], [100, 100], [-20, -20]], float) * STRIDE
    np.testing.assert_array_equal(_max_near(m, xy, 8.0), [1.0, 2.0, 3.0, 2.0, -5.0])
    assert _max_near(m, np.zeros((0, 2)), 8.0).shape == (0,)


def test_the_fusion_fitted_out_of_subset_reads_each_image_with_a_detector_blind_to_its_subset(monkeypatch):
    config = load_config()
    config = replace(config, learned=replace(config.learned, fit_out_of_subset=True))
    subsets = ["a", "a", "b", "b", "c", "d", "d", "e", "f", "f"]
    images = [np.full((8, 8), i, np.uint8) for i in range(len(subsets))]
    labels = [SimpleNamespace(subset=s) for s in subsets]
    trained = []

    def train_joints(ims, lbs, cfg, seed=None, progress=False):
        assert cfg.joints.scales == (1.0,)  # the fold detectors' config, as stacking trains them
        trained.append({lab.subset for lab in lbs})
        return len(trained) - 1

    fit = {}
    monkeypatch.setattr(pipeline, "train_joints", train_joints)
    monkeypatch.setattr(pipeline, "build_stages", lambda *a, **k: SimpleNamespace(foreground=None))
    monkeypatch.setattr(pipeline, "fit_fusion", lambda hogs, *a, **k: (fit.update(hogs=hogs), ((1.0, 1.0, 0.0), {}))[1])
    monkeypatch.setattr(pipeline, "FusedJointDetector", lambda *a: SimpleNamespace(training={}))
    pipeline.fuse_joints("final", SimpleNamespace(training={}), images, labels, config)
    assert len(trained) == config.bodies.folds and len(fit["hogs"]) == len(images)
    for subset, det in zip(subsets, fit["hogs"]):
        assert subset not in trained[det]
    # off (the shipped default), the final detector reads every image
    pipeline.fuse_joints("final", SimpleNamespace(training={}), images, labels, load_config())
    assert fit["hogs"] == "final" and len(trained) == config.bodies.folds
