"""Greedy foreground extraction h1 (section 5.1.2)."""

import numpy as np
import pytest
from PIL import Image, ImageDraw
from scipy import ndimage
from skimage.morphology import disk

from linknet.vision.foreground import (
    dilate_by_disk,
    filter_by_mask,
    foreground_mask,
    saturate_grey_levels,
    sobel_edges,
)


def figure(width=400, height=300, text=True, joints=((150, 120), (250, 110), (270, 190), (140, 200)),
           ring=6):
    """A four-bar loop with pins drawn as rings of radius ``ring``, and text in a corner."""
    im = Image.new("L", (width, height), 255)
    d = ImageDraw.Draw(im)
    joints = list(joints)
    for a, b in zip(joints, joints[1:] + joints[:1]):
        d.line([a, b], fill=0, width=3)
    for x, y in joints:
        d.ellipse([x - ring, y - ring, x + ring, y + ring], fill=255, outline=0, width=2)
    if text:
        for k in range(5):
            d.rectangle([10 + 12 * k, 10, 18 + 12 * k, 22], outline=60)
    return np.asarray(im, np.float32) / 255, np.array(joints, float)


def test_saturation_stretches_the_percentiles():
    grey = np.linspace(0.2, 0.8, 10000, dtype=np.float32).reshape(100, 100)
    out = saturate_grey_levels(grey, 0.01)
    assert out.min() == 0 and out.max() == 1
    assert np.mean(out == 0) == pytest.approx(0.01, abs=0.002)
    blank = np.ones((20, 20), np.float32)
    np.testing.assert_array_equal(saturate_grey_levels(blank), blank)


def test_edges_follow_strokes():
    grey, _ = figure()
    edges = sobel_edges(grey)
    assert edges[108:122, 200].any()  # along the top bar, which passes (200, 115)
    assert not edges[280:, 300:].any()  # blank paper


def test_foreground_keeps_the_linkage_and_drops_the_text():
    grey, joints = figure()
    mask = foreground_mask(grey)
    rows, cols = joints[:, 1].astype(int), joints[:, 0].astype(int)
    assert mask[rows, cols].all()
    assert not mask[8:25, 8:70].any()
    xy, conf = filter_by_mask(np.array([[150.0, 120.0], [20.0, 15.0]]), np.array([2.0, 1.0]), mask)
    np.testing.assert_array_equal(xy, [[150.0, 120.0]])
    np.testing.assert_array_equal(conf, [2.0])


def test_fill_holes_covers_the_inside_of_the_mechanism():
    grey, _ = figure(text=False)
    assert not foreground_mask(grey)[160, 205]
    assert foreground_mask(grey, fill_holes=True)[160, 205]


def test_dilation_scales_with_image_size():
    grey, _ = figure(text=False)
    small = foreground_mask(grey, dilate=7)
    big_grey = np.asarray(Image.fromarray((grey * 255).astype(np.uint8)).resize((800, 600)), np.float32) / 255
    big = foreground_mask(big_grey, dilate=7)
    # Same shape at twice the size: the mask area scales with the square of the size.
    assert big.sum() / small.sum() == pytest.approx(4.0, rel=0.15)


def test_blank_image_gives_an_empty_mask():
    assert not foreground_mask(np.ones((60, 80), np.float32)).any()
    with pytest.raises(ValueError, match="grey"):
        foreground_mask(np.ones((4, 4, 3)))


def test_small_holes_keep_the_centre_of_a_wide_pin_ring():
    """A ring wider than the dilation leaves a hole at the joint: the paper's rule drops the true
    joint, the small-hole fill keeps it; the loop's inside (a large hole) stays open."""
    grey, joints = figure(800, 600, False, ((300, 240), (500, 220), (540, 380), (280, 400)), ring=14)
    rows, cols = joints[:, 1].astype(int), joints[:, 0].astype(int)
    assert not foreground_mask(grey, small_holes=0)[rows, cols].any()
    mask = foreground_mask(grey)
    assert mask[rows, cols].all()
    assert not mask[310, 410]


def plotted(figure_grey: np.ndarray, other=(40, 40, 90, 90)) -> np.ndarray:
    """The figure drawn over plot axes crossing the image, ticks on them, with a second small
    drawing (a square) standing on the horizontal axis far from the figure."""
    im = Image.fromarray((figure_grey * 255).astype(np.uint8))
    d = ImageDraw.Draw(im)
    w, h = im.size
    d.line([(0, 160), (w, 160)], fill=0, width=1)
    d.line([(200, 0), (200, h)], fill=0, width=1)
    for x in range(10, w, 20):
        d.line([(x, 157), (x, 163)], fill=0, width=1)
    x0, y0, x1, y1 = other[0], 160 - other[3] + other[1], other[2], 160
    d.rectangle([x0, y0 - 30, x1, y1], outline=0, width=3)
    return np.asarray(im, np.float32) / 255


def test_rules_no_longer_join_a_second_drawing_to_the_figure():
    grey, joints = figure(text=False)
    grey = plotted(grey)
    rows, cols = joints[:, 1].astype(int), joints[:, 0].astype(int)
    paper = foreground_mask(grey, rules=0)
    assert paper[rows, cols].all() and paper[100, 40]  # the axes join the square to the figure
    mask = foreground_mask(grey)
    assert mask[rows, cols].all()  # the figure, which the axes cross, stays one region
    assert not mask[100, 40] and not mask[160, 380] and not mask[290, 200]


def test_rule_lines_are_the_long_rows_and_columns_only():
    from linknet.vision.foreground import rule_lines

    grey, _ = figure(text=False)
    assert not rule_lines(sobel_edges(grey)).any()  # a drawing's own bars are no rules
    rules = rule_lines(sobel_edges(plotted(grey)))
    rows, cols = np.nonzero(rules)
    assert rules[155:166, 300:390].any(axis=0).all() and rules[220:290, 195:206].any(axis=1).all()
    on_axes = (np.abs(rows - 160) <= 3) | (np.abs(cols - 200) <= 3)
    assert on_axes.all()  # the bars, which cross the axes, keep their edges; so do the ticks


@pytest.mark.parametrize("seed", range(4))
def test_disk_dilation_is_scipys_to_the_pixel(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((int(rng.integers(5, 300)), int(rng.integers(5, 300)))) > rng.uniform(0.6, 0.999)
    mask[0, -1] = mask[-1, 0] = True  # ink on the border
    for radius in (1, 2, 5, 7, 12):
        assert np.array_equal(dilate_by_disk(mask, radius), ndimage.binary_dilation(mask, structure=disk(radius)))


def test_holes_filled_is_scipys_fill_holes():
    from linknet.vision.foreground import holes_filled

    rng = np.random.default_rng(0)
    for _ in range(200):
        h, w = rng.integers(1, 30, 2)
        mask = rng.random((h, w)) < rng.uniform(0.2, 0.8)
        np.testing.assert_array_equal(holes_filled(mask), ndimage.binary_fill_holes(mask))
    ring = np.zeros((9, 9), bool)
    ring[2:7, 2:7], ring[3:6, 3:6] = True, False
    assert holes_filled(ring)[4, 4] and not holes_filled(ring)[0, 0]
