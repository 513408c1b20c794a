"""Tests of linknet.data.render: every style draws every labelled joint on ink, exactly repeatable."""

import numpy as np
import pytest

from linknet.data.render import FAMILIES, SKETCHERS, TEST_FAMILIES, TEST_SKETCHERS, effects, render, style_kind
from linknet.data.render.primitives import Canvas, convex_hull, homography_points, rounded_outline
from linknet.data.render.styles import sample_style, sketcher
from linknet.mechanics.generator import Mechanism
from linknet.mechanics.linkage import Linkage


def fourbar() -> Mechanism:
    linkage = Linkage([[250, 420], [300, 300], [500, 260], [520, 420]], [(0, 1), (1, 2), (2, 3)], [0, 3])
    return Mechanism(linkage, "fourbar-crank-rocker", (0, 1), np.array([[420.0, 190.0]]), ((1, 2),))


def sixbar() -> Mechanism:
    """A Stephenson six-bar with a ternary plate (2, 3, 4) and a partial neighbour."""
    joints = [[200, 450], [240, 340], [420, 300], [480, 460], [560, 330], [650, 250], [700, 430]]
    edges = [(0, 1), (1, 2), (2, 3), (2, 4), (3, 4), (4, 5), (5, 6)]
    partial = Linkage([[60, 120], [110, 60], [160, 110]], [(0, 1), (1, 2)], [0])
    return Mechanism(Linkage(joints, edges, [0, 3, 6]), "stephenson3", (0, 1), partial=partial)


def ink_near(image: np.ndarray, point, radius: float, contrast: float = 60.0) -> bool:
    """Some pixel within ``radius`` of ``point`` is darker than the paper by ``contrast`` grey levels."""
    grey = image.astype(np.float32).mean(axis=2) if image.ndim == 3 else image.astype(np.float32)
    paper = np.percentile(grey, 90)
    h, w = grey.shape
    x, y = point
    x0, x1 = int(max(np.floor(x - radius), 0)), int(min(np.ceil(x + radius), w - 1))
    y0, y1 = int(max(np.floor(y - radius), 0)), int(min(np.ceil(y + radius), h - 1))
    yy, xx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    inside = (xx - x) ** 2 + (yy - y) ** 2 <= radius ** 2
    return bool(np.any(grey[y0:y1 + 1, x0:x1 + 1][inside] < paper - contrast))


def ring_of_ink(image: np.ndarray, point, inner: float, outer: float, sectors: int = 8,
                need: int = 6, contrast: float = 60.0) -> bool:
    """Ink in at least ``need`` of ``sectors`` angular sectors of the annulus around ``point``."""
    grey = image.astype(np.float32).mean(axis=2)
    paper = np.percentile(grey, 90)
    x, y = point
    r = int(np.ceil(outer)) + 1
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    d = np.hypot(xx, yy)
    sector = ((np.arctan2(yy, xx) + np.pi) / (2 * np.pi) * sectors).astype(int) % sectors
    ys, xs = np.clip(int(round(y)) + yy, 0, grey.shape[0] - 1), np.clip(int(round(x)) + xx, 0, grey.shape[1] - 1)
    dark = (grey[ys, xs] < paper - contrast) & (d >= inner) & (d <= outer)
    return len(np.unique(sector[dark])) >= need


def pin_drawn_at(r, p) -> bool:
    """The pin marker of the style is centred on ``p``: a centre mark, or a ring of ink around it."""
    style, rad = r.style, r.style.pin_radius
    if style.pin in ("dot", "none", "ring_dot"):
        return ink_near(r.image, p, 3.0)
    if style.kind == "sketch":  # loops, spirals, eccentric hand-drawn circles
        return ring_of_ink(r.image, p, 0.45 * rad - 1, 1.45 * rad + 2.5, need=5)
    return ring_of_ink(r.image, p, 0.6 * rad - 1.5, 1.15 * rad + 2.0, need=6)


def assert_labels_on_ink(r) -> None:
    for k, p in enumerate(r.linkage.joints):
        assert pin_drawn_at(r, p), f"{r.style.family}: no pin drawn at joint {k} ({p})"
    for k, p in enumerate(r.extra_points):
        assert pin_drawn_at(r, p), f"{r.style.family}: no pin drawn at extra point {k} ({p})"


@pytest.mark.parametrize("style", FAMILIES + SKETCHERS)
def test_every_style_draws_every_joint_on_ink(style):
    # one mechanism with everything: a ternary plate, a tracer point, a partial neighbour
    six = sixbar()
    mech = Mechanism(six.linkage, six.family, six.crank, np.array([[600.0, 200.0]]), ((4, 5),), six.partial)
    r = render(mech, style, np.random.default_rng(7))
    assert r.image.shape == (600, 800, 3) and r.image.dtype == np.uint8
    assert r.kind == style_kind(style)
    # the label is the mechanism's, plus a frame link where one was drawn between ground pivots
    added = set(r.linkage.edges) - set(mech.linkage.edges)
    assert set(mech.linkage.edges) <= set(r.linkage.edges) and added == set(r.ground_ground_edges)
    assert all(set(e) <= set(mech.linkage.ground) for e in added)
    assert r.linkage.ground == mech.linkage.ground and r.linkage.mobility() == 1
    assert len(r.extra_points) == len(mech.extra_points)
    assert_labels_on_ink(r)
    # the four-bar in another pose and seed, too
    assert_labels_on_ink(render(fourbar(), style, np.random.default_rng(8)))


@pytest.mark.parametrize("style", ["capsule_classic", "vector_loop", "atlas_scan", "web_app", "sketcher02"])
def test_pins_are_drawn_exactly_at_the_labels(style, monkeypatch):
    """Every labelled joint and tracer point gets a pin marker centred on it (before any warp,
    whose label mapping is tested on its own below), and nothing else of the mechanism does."""
    import linknet.data.render.figure as figure

    centres = []
    real = figure.draw_pin

    def recording(pen, c, *args, **kwargs):
        centres.append(np.asarray(c, float))
        return real(pen, c, *args, **kwargs)

    monkeypatch.setattr(figure, "draw_pin", recording)
    mech = sixbar()
    mech = Mechanism(mech.linkage, mech.family, mech.crank, np.array([[600.0, 200.0]]), ((4, 5),), mech.partial)
    render(mech, style, np.random.default_rng(11))
    drawn = np.array(centres)
    expected = np.concatenate([mech.linkage.joints, mech.extra_points, mech.partial.joints])
    for p in expected:
        assert np.min(np.linalg.norm(drawn - p, axis=1)) < 1e-9
    # ghosted poses of software figures draw more pins; never fewer than the labels
    assert len(drawn) >= len(expected)


def test_frame_links_are_drawn_and_labelled():
    from dataclasses import replace

    import linknet.data.render.textbook as textbook

    style = replace(sample_style("stick_diagram", np.random.default_rng(0)), frame_link_prob=1.0)
    mech = sixbar()
    pair = textbook.frame_link(mech.linkage, style, np.random.default_rng(0))
    assert pair is not None and set(pair) <= set(mech.linkage.ground)
    r = render(mech, style, np.random.default_rng(1))
    assert len(r.ground_ground_edges) == 1
    (a, b), = r.ground_ground_edges
    # ink along the frame link's middle (dashed or solid: some pixel near the middle third)
    p, q = r.linkage.joints[a], r.linkage.joints[b]
    assert any(ink_near(r.image, p + t * (q - p), 4.0) for t in np.linspace(0.35, 0.65, 7))
    never = replace(style, frame_link_prob=0.0)
    assert render(mech, never, np.random.default_rng(1)).ground_ground_edges == ()


def test_render_is_deterministic_byte_for_byte():
    for style in ("atlas_scan", "web_app", "sketcher07"):
        a = render(sixbar(), style, np.random.default_rng(3)).image
        b = render(sixbar(), style, np.random.default_rng(3)).image
        c = render(sixbar(), style, np.random.default_rng(4)).image
        assert a.tobytes() == b.tobytes()
        assert a.tobytes() != c.tobytes()


def test_warped_labels_follow_the_image():
    # A photo-taking sketcher warps by perspective: the pins must move with the labels.
    photo = next(s for s in SKETCHERS if sketcher(s)[1].perspective > 0)
    r = render(fourbar(), photo, np.random.default_rng(0))
    assert not np.allclose(r.linkage.joints, fourbar().linkage.joints)
    assert_labels_on_ink(r)


def test_warp_moves_a_dot_where_the_homography_maps_it():
    img = np.full((120, 160, 3), 255, np.uint8)
    img[39:42, 59:62] = 0  # a 3 x 3 dot centred on pixel (60, 40)
    h = effects.homography_from_points(np.array([[0, 0], [159, 0], [159, 119], [0, 119]], float),
                                       np.array([[5, 3], [150, 8], [155, 115], [2, 112]], float))
    out = effects.warp(img, h, (255, 255, 255))
    ys, xs = np.nonzero(out.mean(axis=2) < 128)
    expected = homography_points(h, [[60.0, 40.0]])[0]
    assert np.hypot(xs.mean() - expected[0], ys.mean() - expected[1]) < 0.6


def test_canvas_uses_spec_pixel_centres():
    c = Canvas(40, 30, scale=3)
    c.circle((10.0, 20.0), 2.0, fill=(0, 0, 0))
    ys, xs = np.nonzero(c.finish().mean(axis=2) < 200)
    assert abs(xs.mean() - 10.0) < 0.2 and abs(ys.mean() - 20.0) < 0.2


def test_rounded_outline_is_the_grown_hull():
    pts = np.array([[0.0, 0.0], [100.0, 0.0], [40.0, 60.0], [40.0, 20.0]])
    hull = convex_hull(pts)
    assert len(hull) == 3  # the inner point is not on the hull
    outline = rounded_outline(pts, 10.0)
    # every outline point is 10 px from the triangle (distance to its nearest edge or corner)
    a, b = hull, np.roll(hull, -1, axis=0)
    d = []
    for p in outline:
        t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
        d.append(np.min(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1)))
    assert np.allclose(d, 10.0, atol=0.05)
    capsule = rounded_outline(np.array([[0.0, 0.0], [50.0, 0.0]]), 5.0)
    assert np.allclose(np.abs(capsule[:, 1]).max(), 5.0) and capsule[:, 0].min() == pytest.approx(-5.0)


def test_families_and_sketchers():
    assert len(FAMILIES) >= 8 and len(SKETCHERS) == 25
    assert set(TEST_FAMILIES) <= set(FAMILIES) and set(TEST_SKETCHERS) <= set(SKETCHERS)
    assert sum(style_kind(f) == "textbook" for f in FAMILIES) >= 6
    assert sum(style_kind(f) == "render" for f in FAMILIES) >= 2
    # a sketcher's hand is fixed; the 25 hands differ
    assert sketcher("sketcher03") == sketcher("sketcher03")
    assert len({sketcher(s)[0] for s in SKETCHERS}) == 25
    # a family keeps its conventions while its details vary per image
    a, b = sample_style("grey_bars", np.random.default_rng(0)), sample_style("grey_bars", np.random.default_rng(1))
    assert a.bar == b.bar == "filled" and a.bar_width != b.bar_width
    with pytest.raises(KeyError):
        sample_style("nope", np.random.default_rng(0))
