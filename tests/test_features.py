"""HOG features: the dense map against scikit-image's hog on one window, and its slicing."""

import numpy as np
import pytest
import torch
from PIL import Image, ImageDraw
from skimage.feature import hog

from linknet.vision.features import (
    HOG,
    blocks_from_votes,
    descriptor_length,
    hog_map,
    orientation_votes,
    window_descriptors,
)


def drawing(size=64, seed=0, horizontal_only=False):
    """Bars and a ring on white, white along the border (where scikit-image zeroes gradients)."""
    rng = np.random.default_rng(seed)
    im = Image.new("L", (size, size), 255)
    d = ImageDraw.Draw(im)
    if horizontal_only:
        for y in rng.integers(6, size - 6, 4):
            d.line((0, int(y), size - 1, int(y)), fill=0, width=2)  # no line ends: no other angle
    else:
        d.line((5, 10, size - 4, size - 14), fill=0, width=3)
        d.ellipse((20, 20, 44, 44), outline=0, width=2)
        d.line((8, 50, 40, 58), fill=90, width=2)
    grey = np.asarray(im, np.float64) / 255
    return grey


def skimage_hog(grey):
    return hog(grey, orientations=9, pixels_per_cell=(8, 8), cells_per_block=(2, 2), block_norm="L2-Hys")


def ours(grey, interpolate):
    m = hog_map(torch.tensor(grey)[None, None], interpolate=interpolate)
    return m.permute(0, 2, 3, 1).reshape(-1).numpy()


def test_descriptor_has_the_papers_1764_features():
    assert descriptor_length() == 1764
    assert hog_map(torch.rand(2, 1, 64, 64)).shape == (2, 36, 7, 7)
    assert descriptor_length(16, 2, 9, 128) == descriptor_length(24, 2, 9, 192) == 1764


def test_hard_binning_equals_skimage_hog():
    # Same gradient ([-1, 0, 1]), same bins, same L2-Hys: equal to float rounding (tolerance 1e-6).
    # The 2 px white border makes scikit-image's zeroed border gradients irrelevant.
    for seed in range(3):
        grey = drawing(seed=seed)
        grey[2:-2, 2:-2] += np.random.default_rng(seed).random((60, 60)) * 0.2
        np.testing.assert_allclose(ours(grey, interpolate=False), skimage_hog(grey), atol=1e-6)


def test_interpolated_binning_against_skimage():
    # Gradients exactly at a bin centre (90 degrees: horizontal strokes) vote into one bin either
    # way: equal within 1e-6.
    grey = drawing(horizontal_only=True)
    np.testing.assert_allclose(ours(grey, interpolate=True), skimage_hog(grey), atol=1e-6)
    # Elsewhere linear interpolation shares votes with the neighbouring bin, which scikit-image
    # does not do; the descriptors stay strongly correlated (stated tolerance: r > 0.75) but a
    # single entry can differ by up to 1 / sqrt(2) (an axis-aligned edge at 0 degrees is split
    # half-half between bins 0 and 8).
    grey = drawing()
    a, b = ours(grey, interpolate=True), skimage_hog(grey)
    assert np.corrcoef(a, b)[0, 1] > 0.75
    assert np.abs(a - b).max() < 0.75


def test_votes_interpolate_linearly_between_bin_centres():
    # A ramp with gradient direction 20 degrees lies on the boundary of bins 0 and 1: half each.
    theta = np.deg2rad(20.0)
    yy, xx = np.mgrid[0:16, 0:16].astype(np.float64)
    ramp = torch.tensor(0.01 * (np.cos(theta) * xx + np.sin(theta) * yy))[None, None]
    votes = orientation_votes(ramp, 9, interpolate=True)[0, :, 4:-4, 4:-4]
    magnitude = votes.sum(0)
    np.testing.assert_allclose(votes[0] / magnitude, 0.5, atol=1e-6)
    np.testing.assert_allclose(votes[1] / magnitude, 0.5, atol=1e-6)
    np.testing.assert_allclose(magnitude, 2 * 0.01, atol=1e-9)  # [-1, 0, 1]: twice the slope


def test_window_of_the_dense_map_equals_hog_of_the_crop():
    rng = np.random.default_rng(1)
    big = torch.tensor(rng.random((1, 1, 120, 150)))
    for stride in (8, 4, 2):
        dense = hog_map(big, stride=stride)
        for top, left in ((8, 24), (stride * 5, stride * 7), (stride * 3, stride)):
            # Inside the big image the window's border pixels have neighbours: a crop with 1 px
            # of gradient context (margin=1) is described exactly as in the dense map.
            crop = big[:, :, top - 1:top + 65, left - 1:left + 65]
            expected = hog_map(crop, margin=1).permute(0, 2, 3, 1).reshape(-1)
            got = window_descriptors(dense, torch.tensor([top // stride]), torch.tensor([left // stride]),
                                     stride=stride)[0]
            torch.testing.assert_close(got, expected)


def test_module_calls_the_function_and_checks_input():
    x = torch.rand(1, 1, 80, 72)
    torch.testing.assert_close(HOG(stride=4)(x), hog_map(x, stride=4))
    with pytest.raises(ValueError, match="B, 1, H, W"):
        hog_map(torch.rand(1, 3, 64, 64))
    with pytest.raises(ValueError, match="divisor"):
        blocks_from_votes(torch.rand(1, 9, 64, 64), cell=8, stride=3)
    with pytest.raises(ValueError, match="at least 16"):
        hog_map(torch.rand(1, 1, 10, 64))
