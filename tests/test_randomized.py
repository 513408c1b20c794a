"""The randomized family of the data engine (issue 15): every choice drawn on its own."""

from dataclasses import replace

import numpy as np
from PIL import Image

from linknet.config import Config
from linknet.data.datasets import generate_randomized, randomized_samples
from linknet.data.labels import read_label
from linknet.data.render import randomized, render
from linknet.mechanics.generator import build


def test_styles_draw_every_choice_but_the_held_out_conventions():
    styles = [randomized.random_style(np.random.default_rng(k)) for k in range(300)]
    assert {s.bar for s in styles} == set(randomized.BARS)  # never vector_loop's arrow bars
    assert {s.pin for s in styles} == set(randomized.PINS)
    assert {s.ground for s in styles} == set(randomized.GROUNDS)
    assert {s.plate for s in styles} == set(randomized.PLATES)
    assert all(s.bar_alpha == 255 for s in styles)  # never web_app's translucent bars
    widths = [s.line_width for s in styles]
    assert 0.5 <= min(widths) < 0.8 and 5.0 < max(widths) <= 8.0
    assert len({s.ink for s in styles}) > 250


def test_sizes_span_the_range_and_both_orientations():
    sizes = [randomized.image_size(np.random.default_rng(k)) for k in range(400)]
    longer = [max(w, h) for w, h in sizes]
    assert randomized.LONGER_SIDE[0] <= min(longer) < 400 and 1500 < max(longer) <= randomized.LONGER_SIDE[1]
    assert any(w > h for w, h in sizes) and any(h > w for w, h in sizes)
    assert all(max(w, h) / min(w, h) <= randomized.MAX_ASPECT + 0.01 for w, h in sizes)


def test_samples_are_seeded_and_labelled_inside_their_images():
    config = Config()
    first = list(randomized_samples(config, 3, seed=5))
    again = list(randomized_samples(config, 3, seed=5))
    for (name, subset, rendering, _), (_, _, twin, _) in zip(first, again):
        assert subset == randomized.FAMILY and name.startswith(randomized.FAMILY)
        assert np.array_equal(rendering.image, twin.image)
        h, w = rendering.image.shape[:2]
        joints = rendering.linkage.joints
        assert (joints >= 0).all() and (joints[:, 0] < w).all() and (joints[:, 1] < h).all()
    assert len({r.image.shape for _, _, r, _ in first}) == 3  # each its own size


def test_a_randomized_dataset_labels_each_image_with_its_own_size(tmp_path):
    out = generate_randomized(tmp_path / "randomized", Config(), 2, seed=3, progress=False)
    for k in range(2):
        label = read_label(out / "labels" / f"randomized_{k:05d}.json")
        with Image.open(out / label.image) as image:
            assert image.size == (label.width, label.height)
        assert label.subset == randomized.FAMILY and label.linkage.num_joints >= 4


def test_double_line_bars_and_lettered_discs_are_drawn():
    config = Config()
    rng = np.random.default_rng(7)
    mech = build(config.generator, rng)
    style = replace(randomized.random_style(np.random.default_rng(7)), bar="double", bar_width=10.0,
                    line_width=1.5, pin="lettered", pin_radius=12.0, pin_fill=(255, 255, 255), ink=(0, 0, 0),
                    palette=(), blur=0.0, noise=0.0, jpeg=0, skew_deg=0.0, perspective=0.0, lighting=0.0,
                    texture=0.0, speckles=0, paper=(255, 255, 255), grid="none", axes="none", letters=None,
                    link_numbers=False, lengths_prob=0.0, crank_disc_prob=0.0, pin_arrows_prob=0.0,
                    frame_link_prob=0.0, dimension_prob=0.0, angle_prob=0.0, omega_prob=0.0, caption_prob=0.0,
                    ref_lines_prob=0.0, loop_arrows_prob=0.0, curve_prob=0.0, ghosts=0, legend_prob=0.0,
                    distractor_prob=0.0)
    image = render(mech, style, rng).image.mean(axis=2)
    links = [body for body in mech.linkage.bodies if len(body) == 2]  # plates are filled across
    assert links
    for i, j in links:
        p, q = mech.linkage.joints[i], mech.linkage.joints[j]
        mid = (p + q) / 2
        n = np.array([-(q - p)[1], (q - p)[0]]) / np.linalg.norm(q - p)
        centre = image[int(round(mid[1])), int(round(mid[0]))]
        sides = [image[int(round(y)), int(round(x))] for x, y in (mid + 5 * n, mid - 5 * n)]
        assert centre > 200 and min(sides) < 128  # white between two dark strokes
    for x, y in mech.linkage.joints:  # a letter's ink inside each disc
        disc = image[int(y) - 6:int(y) + 7, int(x) - 6:int(x) + 7]
        assert disc.min() < 100
