import math

import numpy as np
import pytest
from PIL import Image, ImageDraw

from linknet.vision.geodesic import (
    INTENSITY_FLOOR,
    dash_reader,
    geodesic_features,
    geodesic_features_reference,
    octile_distance,
    segment_dashes,
    segment_ink,
)


def draw_toy_linkage(seed: int, width: int = 400, height: int = 300, false_joints: int = 4):
    """A grey figure of bars and pins: (grey (H, W), joints (N, 2), edges, candidates (N+F, 2)).

    A four-bar with a ternary coupler and a dyad, pins drawn as rings (white inside, as textbooks
    draw them), two hatched ground symbols and a caption; ``false_joints`` random points follow the
    true joints in ``candidates``.
    """
    rng = np.random.default_rng(seed)
    sx, sy = width / 800, height / 600
    joints = np.array([[200, 420], [560, 430], [260, 250], [520, 220], [390, 150], [650, 300],
                       [420, 330]], float)
    joints = (joints + rng.uniform(-20, 20, joints.shape)) * [sx, sy]
    edges = [(0, 2), (2, 3), (1, 3), (2, 4), (3, 4), (3, 5), (5, 6), (1, 6)]
    img = Image.new("L", (width, height), 255)
    draw = ImageDraw.Draw(img)
    r = max(3.0, 6 * sx)
    for i, j in edges:
        draw.line([tuple(joints[i]), tuple(joints[j])], fill=0, width=max(2, round(3 * sx)))
    for x, y in joints:
        draw.ellipse([x - r, y - r, x + r, y + r], outline=0, fill=255, width=2)
    for x, y in joints[:2]:
        draw.line([(x - 4 * r, y + 2.5 * r), (x + 4 * r, y + 2.5 * r)], fill=0, width=2)
        for t in np.arange(-4 * r, 4 * r, 1.3 * r):
            draw.line([(x + t, y + 2.5 * r), (x + t - r, y + 4 * r)], fill=0, width=1)
    draw.text((20 * sx, 30 * sy), "Fig. 1 four-bar", fill=0)
    grey = np.asarray(img, np.float32) / 255.0
    false = rng.uniform([0.1 * width, 0.1 * height], [0.9 * width, 0.9 * height], (false_joints, 2))
    return grey, joints, edges, np.concatenate([joints, false])


def test_blank_paper_is_the_worst_case():
    grey = np.ones((60, 80), np.float32)
    joints = np.array([[5.0, 5.0], [70.0, 5.0], [70.0, 50.0], [30.0, 40.0]])
    for scale in (1, 2):
        t, d = geodesic_features(grey, joints, scale=scale, near_radius=30)
        off = ~np.eye(4, dtype=bool)
        np.testing.assert_allclose(t[off], 1.0, atol=1e-12)
        np.testing.assert_allclose(d[off], 1.0, atol=1e-12)
        np.testing.assert_array_equal(np.diag(t), 0.0)
        np.testing.assert_array_equal(np.diag(d), 1.0)


def test_ink_line_costs_the_floor_and_a_bent_path_has_low_distance():
    grey = np.ones((50, 60), np.float32)
    grey[10, 5:56] = 0.0          # a straight bar from (5, 10) to (55, 10)
    grey[10:41, 55] = 0.0         # bent down to (55, 40)
    joints = np.array([[5.0, 10.0], [55.0, 10.0], [55.0, 40.0]])
    t, d = geodesic_features(grey, joints, scale=1)
    assert t[0, 1] == pytest.approx(INTENSITY_FLOOR)
    assert d[0, 1] == pytest.approx(1.0)
    # Along the L (50 + 30 px of ink, one diagonal step cutting the corner); straight across
    # white would cost the octile distance.
    along = 78 + math.sqrt(2)
    assert t[0, 2] == pytest.approx(INTENSITY_FLOOR * along / octile_distance([5, 10], [55, 40]))
    assert d[0, 2] == pytest.approx(octile_distance([5, 10], [55, 40]) / along)


def test_exact_mode_equals_one_full_image_search_per_joint():
    grey, _, _, cands = draw_toy_linkage(0, 300, 225, false_joints=3)
    t_ref, d_ref = geodesic_features_reference(grey, cands)
    t, d = geodesic_features(grey, cands, scale=1)
    np.testing.assert_allclose(t, t_ref, atol=1e-9)
    np.testing.assert_allclose(d, d_ref, atol=1e-9)
    np.testing.assert_array_equal(t, t.T)


@pytest.mark.parametrize("seed", [1, 2])
def test_bounded_search_stays_within_tolerance_of_the_reference(seed):
    """The stated tolerance: |dt| <= 0.08 on every pair; |dd| <= 0.02 on half, <= 0.06 on 90 %.

    The distance is the length of an argmin path: where two routes nearly tie, the coarse grid
    may take the other one, so a few pairs can differ more.
    """
    grey, _, _, cands = draw_toy_linkage(seed, 400, 300, false_joints=5)
    t_ref, d_ref = geodesic_features_reference(grey, cands)
    t, d = geodesic_features(grey, cands)
    iu = np.triu_indices(len(cands), 1)
    assert np.abs(t - t_ref)[iu].max() <= 0.08
    assert np.median(np.abs(d - d_ref)[iu]) <= 0.02
    assert np.quantile(np.abs(d - d_ref)[iu], 0.9) <= 0.06


def test_true_connections_are_cheaper_and_straighter_than_false_ones():
    grey, joints, edges, _ = draw_toy_linkage(3, 400, 300, false_joints=0)
    t, d = geodesic_features(grey, joints)
    true = np.zeros(t.shape, bool)
    for i, j in edges:
        true[i, j] = true[j, i] = True
    false = ~true & ~np.eye(len(joints), dtype=bool)
    assert t[true].mean() < t[false].mean()
    assert d[true].mean() > d[false].mean() + 0.1


def test_degenerate_inputs():
    grey = np.ones((20, 20))
    t, d = geodesic_features(grey, np.zeros((1, 2)))
    assert t.shape == d.shape == (1, 1)
    t, d = geodesic_features(grey, np.array([[3.0, 3.0], [3.2, 2.9]]))  # same pixel
    assert t[0, 1] == 1.0 and d[0, 1] == 1.0
    with pytest.raises(ValueError, match="grey"):
        geodesic_features(np.ones((4, 4, 3)), np.zeros((2, 2)))
    assert math.isclose(float(octile_distance([0, 0], [3, 4])), 4 + 3 * (math.sqrt(2) - 1))


def test_tinted_paper_counts_as_white():
    grey, _, _, cands = draw_toy_linkage(4, 300, 225, false_joints=2)
    t, d = geodesic_features(grey, cands)
    t_tint, d_tint = geodesic_features(0.85 * grey, cands)
    np.testing.assert_allclose(t_tint, t, atol=1e-9)
    np.testing.assert_allclose(d_tint, d, atol=1e-9)
    t_raw, _ = geodesic_features(0.85 * grey, cands, paper_white=False)
    assert np.triu(t_raw, 1).max() <= 0.85 + 1e-9 < np.triu(t, 1).max() + 1e-9


def test_passed_joints_of_exact_mode_equal_the_reference():
    grey, _, _, cands = draw_toy_linkage(0, 300, 225, false_joints=3)
    _, _, ref = geodesic_features_reference(grey, cands, through_radius=6.0)
    _, _, through = geodesic_features(grey, cands, scale=1, through=True, through_radius=6.0)
    assert through.shape == (len(cands),) * 3
    np.testing.assert_array_equal(through, ref)
    np.testing.assert_array_equal(through, through.transpose(1, 0, 2))
    k = np.arange(len(cands))
    assert not through[k, :, k].any() and not through[:, k, k].any()  # never its own ends


def test_a_path_through_a_shared_joint_passes_it():
    """Bars A-B and B-C meeting at pin B: the cheap A-C path runs through B, A-B's passes nothing."""
    grey = np.ones((120, 300))
    grey[58:62, 20:280] = 0.0
    joints = np.array([[30.0, 60.0], [150.0, 60.0], [270.0, 60.0], [150.0, 110.0]])
    for scale in (1, None):
        t, _, through = geodesic_features(grey, joints, scale=scale, through=True)
        assert through[0, 2].tolist() == [False, True, False, False]
        assert not through[0, 1].any() and not through[1, 2].any()
        assert not through[0, 3].any() or through[0, 3, 1]  # the off-line joint is passed by none
        assert not through[:, :, 3].any()
    t2, d2 = geodesic_features(grey, joints)
    np.testing.assert_array_equal(t2, t)  # asking for the passed joints changes nothing else


def test_segment_ink_reads_the_straight_line_not_the_cheapest_path():
    """A-B joined by a straight bar; A-C only by a bent ink path (cheap geodesic, blank segment)."""
    grey = np.ones((200, 300))
    grey[49:52, 20:281] = 0.0           # bar A-B along y = 50
    grey[50:151, 279:282] = 0.0         # then down to C: A-C is cheap but bent
    joints = np.array([[20.0, 50.0], [280.0, 50.0], [280.0, 150.0], [150.0, 51.0]])
    ink = segment_ink(grey, joints)
    assert ink[0, 1] == pytest.approx(INTENSITY_FLOOR) and ink[1, 2] == pytest.approx(INTENSITY_FLOOR)
    assert ink[0, 2] > 0.8               # the straight A-C line crosses paper
    assert ink[0, 3] == pytest.approx(INTENSITY_FLOOR)  # one pixel off the line still reads ink
    np.testing.assert_array_equal(ink, ink.T)
    assert np.all(np.diag(ink) == 0)
    t, _ = geodesic_features(grey, joints)
    assert t[0, 2] < 0.2                 # what the geodesic time alone would call connected
    assert segment_ink(grey, joints[:1]).shape == (1, 1)
    # A hollow capsule bar (two outlines 14 px apart, white inside) is drawn ink along its axis.
    capsule = np.ones((200, 300))
    capsule[93:95, 40:261] = capsule[107:109, 40:261] = 0.0
    hollow = segment_ink(capsule, np.array([[40.0, 100.0], [260.0, 100.0]]), radius=8)
    assert hollow[0, 1] == pytest.approx(INTENSITY_FLOOR)
    assert segment_ink(capsule, np.array([[40.0, 100.0], [260.0, 100.0]]), radius=1)[0, 1] == pytest.approx(1.0)
    # A pair closer than the two ends' radii is sampled whole.
    close = segment_ink(grey, np.array([[100.0, 50.0], [104.0, 50.0]]))
    assert close[0, 1] == pytest.approx(INTENSITY_FLOOR)


def _lines(ink: int = 0, width: int = 2):
    """Paper with a solid line, a dashed one (8 on, 5 off), a hatched strip, two wobbling strokes,
    a grid of strokes across a line and nothing: the ends ``{name: (a, b)}`` of a segment along each."""
    img = Image.new("L", (400, 300), 245)
    d = ImageDraw.Draw(img)
    d.line([(40, 50), (360, 50)], fill=ink, width=width)
    for x in range(40, 360, 13):
        d.line([(x, 120), (min(x + 8, 360), 120)], fill=ink, width=width)
    d.rectangle([40, 190, 360, 230], outline=ink)
    for x in range(40, 360, 10):  # hatching: thin strokes across the strip's middle line
        d.line([(x, 230), (x + 40, 190)], fill=ink, width=1)
    for x in range(40, 360, 10):  # a grid: strokes 4 px wide across the line y = 255, 10 px apart
        d.line([(x, 240), (x, 270)], fill=ink, width=4)
    # two pencil strokes wobbling 4 px about the line, crossing each other (a sketched bar)
    x = np.arange(40, 361)
    for phase in (0.0, np.pi):
        d.line(list(zip(x, 160 + 4.0 * np.sin(x / 9.0 + phase))), fill=ink, width=width)
    segments = {"solid": ((40, 50), (360, 50)), "dashed": ((40, 120), (360, 120)),
                "hatched": ((40, 210), (360, 210)), "wobbling": ((40, 160), (360, 160)),
                "grid": ((40, 255), (360, 255)), "paper": ((40, 285), (360, 285))}
    return np.asarray(img, np.float32) / 255.0, segments


@pytest.mark.parametrize("ink", [0, 170])  # black, and a light grey line
def test_segment_dashes_tell_a_dashed_line(ink):
    grey, segments = _lines(ink)
    dashed = dash_reader(grey)
    assert {name: dashed(a, b) for name, (a, b) in segments.items()} == {
        "solid": False, "dashed": True, "hatched": False, "wobbling": False, "grid": False, "paper": False}
    gaps, share, crossed = segment_dashes(grey, *segments["dashed"])
    assert gaps >= 20 and 0.5 < share < 0.75 and crossed == 0  # 8 of every 13 pixels
    assert segment_dashes(grey, *segments["solid"]) == (0, 1.0, 0.0)
    assert segment_dashes(grey, *segments["paper"]) == (0, 0.0, 0.0)
    # the grid passes as dashes but for its strokes, every one of which crosses the line
    gaps, share, crossed = segment_dashes(grey, *segments["grid"])
    assert gaps >= 20 and 0.3 < share < 0.6 and crossed == 1.0


def test_all_paths_of_a_search_read_at_once_as_one_by_one():
    from linknet.vision.geodesic import _passes, _path_length, _paths_read

    rng = np.random.default_rng(0)
    for _ in range(200):
        joints = rng.integers(0, 40, (int(rng.integers(2, 10)), 2))
        paths = [np.cumsum(rng.integers(-1, 2, (int(rng.integers(1, 30)), 2)), axis=0) + rng.integers(0, 40, 2)
                 for _ in range(int(rng.integers(1, 8)))]
        radius = rng.uniform(0, 6)
        lengths, through = _paths_read(paths, joints, radius)
        assert lengths.tolist() == [_path_length(p) for p in paths]  # the same bits
        assert (through == np.stack([_passes(p, joints, radius) for p in paths])).all()
