"""Joint detector g1: convolution = window-by-window classifier, augmentation, NMS, training."""

import dataclasses

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from PIL import Image, ImageDraw

from linknet.config import FeatureConfig, JointConfig
from linknet.data.labels import Label
from linknet.errors import LinknetError
from linknet.evaluation.metrics import average_precision, match_joints
from linknet.mechanics.linkage import Linkage
from linknet.vision.features import hog_map
from linknet.vision.joints import (
    JointDetector,
    augment,
    fit_linear_svm,
    fit_logistic,
    non_maximum_suppression,
    train_joint_detector,
    window_pooling,
)


def toy_drawing(rng, width=320, height=240, n=4):
    """Bars between pins drawn as rings, on white, plus box-shaped distractors (text stand-ins)."""
    im = Image.new("L", (width, height), 255)
    d = ImageDraw.Draw(im)
    separation = min(60.0, min(width, height) / 4)
    margin = min(36.0, min(width, height) / 6)
    pts = []
    while len(pts) < n:
        p = rng.uniform([margin, margin], [width - margin, height - margin])
        if all(np.hypot(*(p - q)) > separation for q in pts):
            pts.append(p)
    pts = np.array(pts)
    edges = [(i, i + 1) for i in range(n - 1)]
    for i, j in edges:
        d.line([tuple(pts[i]), tuple(pts[j])], fill=0, width=3)
    for x, y in pts:
        d.ellipse([x - 6, y - 6, x + 6, y + 6], fill=255, outline=0, width=2)
    for _ in range(3):
        x, y = rng.uniform([10, 10], [width - 30, height - 20])
        d.rectangle([x, y, x + 15, y + 8], outline=0)
    grey = np.asarray(im, np.float32) / 255
    return grey, Label(image="x.png", width=width, height=height, linkage=Linkage(pts, edges, ()))


def random_detector(method="svm", stride=4, seed=0):
    det = JointDetector(method, stride=stride)
    g = torch.Generator().manual_seed(seed)
    det.weight.copy_(torch.randn(det.weight.shape, generator=g) * 0.1)
    det.bias.copy_(torch.randn(det.bias.shape, generator=g))
    return det


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(0)
    train = [toy_drawing(rng) for _ in range(10)]
    test = [toy_drawing(rng) for _ in range(4)]
    config = JointConfig(method="csvm", negatives_per_image=40, hard_negatives_per_image=40)
    det = train_joint_detector([g for g, _ in train], [lb for _, lb in train], config, FeatureConfig(), seed=3)
    return det, test


@pytest.mark.parametrize("stride", [4, 2, 8])
def test_heatmap_equals_the_classifier_window_by_window(stride):
    grey, _ = toy_drawing(np.random.default_rng(1), 200, 150)
    det = random_detector(stride=stride)
    heat = det.heatmap(grey)
    assert heat.shape == grey.shape
    padded = det.padded(grey)
    rng = np.random.default_rng(2)
    for y, x in zip(rng.integers(0, 150, 25) // stride * stride, rng.integers(0, 200, 25) // stride * stride):
        # The window of pixel (x, y) covers x - 32 .. x + 31; one more pixel of gradient context.
        top, left = y + det.pad - 33, x + det.pad - 33
        crop = padded[:, :, top:top + 66, left:left + 66]
        descriptor = hog_map(crop, margin=1).permute(0, 2, 3, 1).reshape(-1)
        expected = float(descriptor @ det.weight[0] + det.bias[0])
        assert heat[y, x] == pytest.approx(expected, abs=1e-4)


def test_factored_convolution_equals_dilated_conv2d():
    grey, _ = toy_drawing(np.random.default_rng(4), 200, 150)
    det = random_detector(stride=4)
    votes = det.votes(grey)
    coarse = det.coarse_heatmap(votes, 150, 200)
    from linknet.vision.features import blocks_from_votes
    top = det.pad - 32
    region = votes[:, :, top:top + (coarse.shape[0] - 1) * 4 + 64, top:top + (coarse.shape[1] - 1) * 4 + 64]
    blocks = blocks_from_votes(region, 8, 2, 4)
    reference = F.conv2d(blocks, det.root_filter(), det.bias[:1], dilation=2)[0, 0]
    torch.testing.assert_close(coarse, reference, atol=1e-4, rtol=1e-5)


def test_heatmap_is_bilinear_between_grid_pixels():
    grey, _ = toy_drawing(np.random.default_rng(5), 120, 100, n=2)
    heat = random_detector(stride=4).heatmap(grey)
    np.testing.assert_allclose(heat[8, 10], (heat[8, 8] + heat[8, 12]) / 2, atol=1e-5)
    np.testing.assert_allclose(heat[9, 8], 0.75 * heat[8, 8] + 0.25 * heat[12, 8], atol=1e-5)


def test_votes_of_the_white_padding_are_zero():
    grey, _ = toy_drawing(np.random.default_rng(6), 100, 90, n=2)
    det = JointDetector("csvm")
    from linknet.vision.features import orientation_votes
    votes = det.votes(grey)
    assert votes.shape[-2:] == (90 + 2 * det.pad + det.stride, 100 + 2 * det.pad + det.stride)
    torch.testing.assert_close(votes[..., : 90 + 2 * det.pad, : 100 + 2 * det.pad],
                               orientation_votes(det.padded(grey)))
    assert not votes[..., 90 + 2 * det.pad:, :].any()


def test_row_sum_descriptors_equal_the_window_pooled_ones():
    # recognition gathers every window's cells from the votes' row sums; training pools each
    # window from its slice (the dense HOG map's sums, to the bit): the same descriptors
    grey, _ = toy_drawing(np.random.default_rng(9), 640, 480, n=6)
    det = JointDetector("csvm")
    votes = det.votes(grey)
    rng = np.random.default_rng(3)
    centres = torch.as_tensor(np.concatenate([[[0, 0], [639, 479], [0, 479], [639, 0]],
                                              rng.integers(0, [640, 480], (40, 2))]), dtype=torch.long)
    for level in range(3):
        fast = det.descriptors_at(votes, centres, level)
        with window_pooling():
            pooled = det.descriptors_at(votes, centres, level)
        assert fast.shape == pooled.shape == (len(centres), det.dim)
        torch.testing.assert_close(fast, pooled, atol=2e-5, rtol=1e-4)
        assert fast.abs().max() > 0.1  # windows of ink, not only blank paper


def test_training_pools_each_window_as_the_shipped_checkpoints_were_trained(monkeypatch):
    from linknet import pipeline
    from linknet.config import Config
    from linknet.vision import joints as joints_module

    seen = []

    def record(*args, **kwargs):
        seen.append(joints_module._WINDOW_POOLING.get())
        raise KeyboardInterrupt  # stop the training here

    monkeypatch.setattr(pipeline, "train_joints", record)
    with pytest.raises(KeyboardInterrupt):
        pipeline.train([], [], Config())
    assert seen == [True]
    assert joints_module._WINDOW_POOLING.get() is False  # and recognition does not


def test_augmented_windows_equal_windows_of_the_transformed_image():
    grey, _ = toy_drawing(np.random.default_rng(7), 160, 120)
    det = JointDetector("csvm")
    centre = torch.tensor([[70, 50]])
    for level in range(3):
        got = det.augmented_descriptors(det.padded(grey), centre, level)
        identity = det.descriptors_at(det.votes(grey), centre, level)
        torch.testing.assert_close(got[0], identity[0], atol=1e-6, rtol=1e-6)
        # Rotating the whole image by 90 degrees (counter-clockwise) moves pixel (x, y) to
        # (y, W - x); the window there, centred half a pixel up-left, is the rotated window.
        rotated = np.ascontiguousarray(np.rot90(grey))
        moved = torch.tensor([[50, 160 - 70]])
        torch.testing.assert_close(got[3], det.descriptors_at(det.votes(rotated), moved, level)[0],
                                   atol=1e-6, rtol=1e-6)
        flipped = np.ascontiguousarray(grey[:, ::-1])
        torch.testing.assert_close(got[1], det.descriptors_at(det.votes(flipped), torch.tensor([[160 - 70, 50]]),
                                                              level)[0], atol=1e-6, rtol=1e-6)


def test_augment_rejects_unknown_transform():
    x = torch.arange(4.0).reshape(1, 1, 2, 2)
    torch.testing.assert_close(augment(x, "rotate_180"), x.flip(-1).flip(-2))
    with pytest.raises(ValueError, match="unknown augmentation"):
        augment(x, "shear")


def test_non_maximum_suppression_keeps_separated_peaks_and_one_per_plateau():
    heat = torch.full((40, 60), -1.0)
    heat[10, 10], heat[12, 13], heat[30, 50] = 3.0, 2.0, 1.0  # (12, 13) lies within 5 px of (10, 10)
    heat[20:25, 25:35] = 0.5  # a plateau
    rows, cols = non_maximum_suppression(heat, 5.0)
    assert list(zip(rows.tolist(), cols.tolist()))[:2] == [(10, 10), (30, 50)]
    assert len(rows) == 3 and 20 <= int(rows[2]) < 25 and 25 <= int(cols[2]) < 35
    assert len(non_maximum_suppression(torch.full((10, 10), -0.5), 3.0)[0]) == 0


def test_linear_svm_separates_and_reaches_the_optimum():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(200, 5, generator=g, dtype=torch.float64)
    y = torch.where(x[:, 0] + 0.5 * x[:, 1] > 0.2, 1.0, -1.0)
    w, b, losses = fit_linear_svm(x, y, c=10.0, iterations=100)
    assert ((x @ w + b) * y > 0).float().mean() > 0.97
    assert losses[-1] <= losses[0]
    # The optimum: the gradient of the objective vanishes.
    w_, b_ = w.clone().requires_grad_(True), b.clone().requires_grad_(True)
    margin = torch.clamp(1 - y * (x @ w_ + b_), min=0)
    (0.5 * (w_ * w_).sum() + 10.0 * (margin * margin).sum()).backward()
    assert w_.grad.abs().max() < 1e-3 and b_.grad.abs() < 1e-3


def test_logistic_weights_are_fitted():
    g = torch.Generator().manual_seed(1)
    x = torch.randn(300, 3, generator=g)
    y = (2 * x[:, 1] - x[:, 2] + 0.3 * torch.randn(300, generator=g) > 0).float()
    w, b = fit_logistic(x, y)
    assert w[1] > 1.0 and w[2] < -0.5 and abs(float(w[0])) < 0.5


def test_trained_detector_finds_the_joints(trained):
    det, test = trained
    for use_context in (False, True):
        conf, tp, n = [], [], 0
        for grey, label in test:
            xy, c = det.detect(grey, use_context=use_context)
            m = match_joints(xy, c, label.joints, 0.02 * np.hypot(*grey.shape))
            conf += list(c)
            tp += list(m.is_tp)
            n += m.num_true
        assert average_precision(np.array(conf), np.array(tp), n) > 0.9


def test_training_statistics_and_csvm_as_plain_svm(trained):
    det, test = trained
    stats = det.training_stats
    assert {"root", "context_2", "context_3", "combination"} <= set(stats)
    assert len(stats["root"]["rounds"]) == 3  # initial fit, one hard-negative round, final refit
    assert stats["root"]["windows"][0] == 6 * 4 * 10  # 6 views of 4 joints in 10 images
    grey, _ = test[0]
    xy, conf = det.detect(grey, use_context=False)
    heat = det.heatmap(grey)
    rows, cols = (xy[:, 1] + 0.5).astype(int), (xy[:, 0] + 0.5).astype(int)
    np.testing.assert_allclose(conf, heat[rows, cols], atol=1e-5)
    assert (conf > 0).all() and (np.diff(conf) <= 0).all()


def test_mask_drops_candidates_outside(trained):
    det, test = trained
    grey, _ = test[0]
    xy, _ = det.detect(grey)
    mask = np.zeros(grey.shape, bool)
    mask[:, : grey.shape[1] // 2] = True
    xy_masked, _ = det.detect(grey, mask=mask)
    assert len(xy_masked) == int((xy[:, 0] + 0.5 < grey.shape[1] // 2).sum())


def test_state_round_trip(trained):
    det, test = trained
    again = JointDetector.from_state(det.to_state())
    grey, _ = test[1]
    for a, b in zip(det.detect(grey), again.detect(grey)):
        np.testing.assert_array_equal(a, b)
    state = det.to_state()
    state["config"]["window"] = 48
    with pytest.raises(LinknetError, match="does not match"):
        JointDetector.from_state(state)
    with pytest.raises(LinknetError, match="no context"):
        JointDetector("svm").detect(grey, use_context=True)


def test_training_is_deterministic():
    rng = np.random.default_rng(9)
    data = [toy_drawing(rng, 160, 120, 3) for _ in range(3)]
    config = JointConfig(negatives_per_image=10, hard_negatives_per_image=10, epochs=10)
    a, b = (train_joint_detector([g for g, _ in data], [lb for _, lb in data], config, FeatureConfig(), seed=5)
            for _ in range(2))
    torch.testing.assert_close(a.weight, b.weight, rtol=0, atol=0)


def test_rescaled_copies_carry_their_labels():
    from linknet.vision.joints import rescaled_copies

    rng = np.random.default_rng(2)
    grey, label = toy_drawing(rng)
    label = dataclasses.replace(label, extra_points=np.array([[100.0, 50.0]]))
    images, labels, origin = rescaled_copies([grey, grey], [label, label], (1.0, 0.5, 1.5))
    assert origin == [0, 0, 0, 1, 1, 1] and images[0] is grey and labels[0] is label
    for im, lb, f in zip(images[:3], labels[:3], (1.0, 0.5, 1.5)):
        assert im.shape == (round(240 * f), round(320 * f)) and (lb.width, lb.height) == (im.shape[1], im.shape[0])
        np.testing.assert_allclose(lb.joints, label.joints * f)
        np.testing.assert_allclose(lb.extra_points, [[100 * f, 50 * f]])
        rows, cols = (lb.joints[:, 1] + 0.5).astype(int), (lb.joints[:, 0] + 0.5).astype(int)
        ring = lb.joints[:, None] + 6 * f * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])[None]
        on_ring = im[(ring[..., 1]).astype(int), (ring[..., 0]).astype(int)]
        assert (on_ring.mean(axis=1) < im[rows, cols] - 0.3).all()  # the pin rings moved with the joints
    # only the kinds named are rescaled; the others join once, as they are
    sketch = dataclasses.replace(label, kind="sketch")
    images, labels, origin = rescaled_copies([grey, grey], [dataclasses.replace(label, kind="textbook"), sketch],
                                             (0.5, 1.0, 1.5), kinds=("textbook", "render"))
    assert origin == [0, 0, 0, 1] and images[3] is grey and labels[3] is sketch


def test_training_at_several_scales_adds_every_copy():
    rng = np.random.default_rng(9)
    data = [toy_drawing(rng, 160, 120, 3) for _ in range(3)]
    config = JointConfig(negatives_per_image=10, hard_negatives_per_image=10, epochs=10, scales=(1.0, 0.8))
    det = train_joint_detector([g for g, _ in data], [lb for _, lb in data], config, FeatureConfig(), seed=5)
    assert det.training_stats["root"]["windows"][0] == 6 * 3 * 3 * 2
    with pytest.raises(LinknetError, match="scales"):
        train_joint_detector([g for g, _ in data], [lb for _, lb in data], dataclasses.replace(config, scales=(0.0,)),
                             FeatureConfig(), seed=5)
