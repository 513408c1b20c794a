"""Tests of linknet.data.datasets: split plans, SPEC output, determinism, the cache."""

import dataclasses
import os

import numpy as np
import pytest

from linknet.config import Config, DataConfig, GeneratorConfig, RenderConfig
from linknet.data.datasets import cached_split, generate_split, split_plan, split_subsets
from linknet.data.labels import load_dataset, read_label
from linknet.data.render import FAMILIES, SKETCHERS, TEST_FAMILIES, TEST_SKETCHERS
from linknet.errors import LinknetError
from linknet.fileio import load_rgb


def test_split_sizes_and_subsets():
    config = Config()
    plan = split_plan("textbook", config)
    assert len(plan) == 135 and len({n for n, _ in plan}) == 135
    counts = {f: sum(s == f for _, s in plan) for f in FAMILIES}
    assert set(counts) == set(FAMILIES) and max(counts.values()) - min(counts.values()) <= 1
    sketch = split_plan("sketch", config)
    assert len(sketch) == 250
    assert all(sum(s == k for _, s in sketch) == 10 for k in SKETCHERS)
    train, test = split_subsets("textbook")
    assert test == TEST_FAMILIES and len(test) == 3 and set(train) | set(test) == set(FAMILIES)
    assert not set(train) & set(test)
    train, test = split_subsets("sketch")
    assert test == TEST_SKETCHERS and len(train) == 22
    # a short split still covers the subsets evenly
    assert {s for _, s in split_plan("sketch", config, count=25)} == set(SKETCHERS)
    with pytest.raises(LinknetError):
        split_plan("photos", config)
    with pytest.raises(LinknetError):
        split_plan("textbook", config, count=0)


def small_config(tmp_path, **render) -> Config:
    return Config(data=DataConfig(cache_dir=str(tmp_path / "cache")),
                  render=RenderConfig(textbook_count=4, sketchers=2, sketches_per_sketcher=2, **render))


def test_generate_writes_a_valid_deterministic_spec_dataset(tmp_path):
    config = small_config(tmp_path)
    a = generate_split("textbook", tmp_path / "a", config, count=5, seed=3, progress=False)
    b = generate_split("textbook", tmp_path / "b", config, count=5, seed=3, progress=False)
    c = generate_split("textbook", tmp_path / "c", config, count=5, seed=4, progress=False)
    samples = load_dataset(a, check_images=True)
    assert len(samples) == 5
    for s in samples:
        label = read_label(a / "labels" / f"{s.name}.json")
        assert label.subset == s.name.rsplit("_", 1)[0] and label.kind in ("textbook", "render")
        assert label.linkage.mobility() == 1 and label.ground
        img = load_rgb(s.image_path)
        assert img.shape == (600, 800, 3)
        assert np.all((label.joints >= 0) & (label.joints <= [799, 599]))
        assert (b / "images" / f"{s.name}.png").read_bytes() == s.image_path.read_bytes()
        assert (b / "labels" / f"{s.name}.json").read_bytes() == (a / "labels" / f"{s.name}.json").read_bytes()
    assert any((c / "images" / f"{s.name}.png").read_bytes() != s.image_path.read_bytes() for s in samples)
    assert (a / "config.yaml").is_file() and (a / "dataset.json").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp folders left


def test_generate_sketch_split_and_replace_existing(tmp_path):
    config = small_config(tmp_path)
    out = generate_split("sketch", tmp_path / "s", config, progress=False)
    samples = load_dataset(out)
    assert [s.label.subset for s in samples] == ["sketcher01"] * 2 + ["sketcher02"] * 2
    assert all(s.label.kind == "sketch" for s in samples)
    out = generate_split("sketch", tmp_path / "s", config, count=1, progress=False)
    assert len(load_dataset(out)) == 1  # the old folder was replaced whole


def test_cached_split_regenerates_only_on_config_change(tmp_path):
    config = small_config(tmp_path)
    first = cached_split("textbook", config)
    stamp = first / "dataset.json"
    mtime = os.stat(stamp).st_mtime_ns
    again = cached_split("textbook", config)
    assert again == first and os.stat(stamp).st_mtime_ns == mtime
    # a config that does not touch data generation keeps the cache
    other_stage = dataclasses.replace(config, train=dataclasses.replace(config.train, seed=9))
    assert cached_split("textbook", other_stage) == first
    changed = dataclasses.replace(config, generator=GeneratorConfig(margin=60.0))
    moved = cached_split("textbook", changed)
    assert moved != first and (moved / "dataset.json").is_file()
    reseeded = dataclasses.replace(config, data=dataclasses.replace(config.data, seed=1))
    assert cached_split("textbook", reseeded) not in (first, moved)
    assert len(load_dataset(moved)) == 4


@pytest.mark.parametrize("split,indices", [("textbook", range(0, 135, 17)), ("sketch", range(0, 250, 41))])
def test_generated_mechanisms_are_drawn_on_their_labels(split, indices):
    from test_render import assert_labels_on_ink

    from linknet.data.datasets import make_sample

    config = Config()
    plan = split_plan(split, config)
    for k in indices:
        rendering, mech = make_sample(split, k, plan[k][1], config, seed=0)
        assert rendering.style.family == plan[k][1]
        assert_labels_on_ink(rendering)
