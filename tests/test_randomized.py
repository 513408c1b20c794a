"""The randomized family of the data engine (issue 15): every choice drawn on its own."""

import numpy as np
from PIL import Image

from linknet.config import Config
from linknet.data.datasets import generate_randomized, randomized_samples
from linknet.data.labels import read_label
from linknet.data.render import randomized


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
