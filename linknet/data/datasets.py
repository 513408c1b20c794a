"""The synthetic datasets: the paper's MECH135 and MECHS250 stand-ins, generated and cached.

Two splits, named as in the paper's evaluation:

- ``textbook``: 135 figures spread evenly over the textbook and software style families of
  :mod:`linknet.data.render`; three families are the designated test subsets, the rest train.
- ``sketch``: 10 sketches by each of 25 sketchers; three sketchers are the designated test
  subsets.

Image ``k`` of a split is drawn from a generator seeded by ``(seed, split, k)`` alone, so a
dataset is the same byte for byte on every run and any image can be regenerated on its own. A
generated split is a SPEC dataset (``images/``, ``labels/``) plus ``dataset.json`` (what made
it) and ``config.yaml`` (the resolved config); :func:`cached_split` keys it by a hash of
everything that decides its pixels, so it is regenerated exactly when that changes.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from linknet.config import Config, config_to_dict, save_config
from linknet.data import render
from linknet.data.render import randomized
from linknet.data.labels import Label, write_label
from linknet.errors import LinknetError
from linknet.fileio import atomic_write_json, read_json, save_image
from linknet.mechanics.generator import GENERATOR_VERSION, build, random_mechanism

SPLITS = ("textbook", "sketch")
# Bump when this module changes what a split contains (naming, seeding, the label fields).
DATA_VERSION = 1
_SPLIT_CODE = {"textbook": 135, "sketch": 250}
_PROBE_CODE = 36  # the probe sets' own random streams, apart from both splits
_RANDOMIZED_CODE = 48  # the randomized family's own random streams


def split_subsets(split: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(train_subsets, test_subsets)`` of a split: style families or sketchers."""
    r = render
    if split == "textbook":
        names, test = r.FAMILIES, r.TEST_FAMILIES
    elif split == "sketch":
        names, test = r.SKETCHERS, r.TEST_SKETCHERS
    else:
        raise LinknetError(f"unknown split {split!r} (known: {', '.join(SPLITS)})", "<split>")
    return tuple(n for n in names if n not in test), tuple(test)


def split_plan(split: str, config: Config, count: int | None = None) -> list[tuple[str, str]]:
    """``(name, subset)`` of every image of a split, in generation order.

    Subsets are interleaved (image k belongs to subset k mod S), so the first ``count`` images
    of a split cover all subsets as evenly as ``count`` allows.
    """
    r, rc = render, config.render
    if split == "textbook":
        subsets, total = r.FAMILIES, rc.textbook_count
    elif split == "sketch":
        if not 1 <= rc.sketchers <= len(r.SKETCHERS):
            raise LinknetError(f"render.sketchers must be 1..{len(r.SKETCHERS)}, got {rc.sketchers}", "<config>")
        subsets, total = r.SKETCHERS[:rc.sketchers], rc.sketchers * rc.sketches_per_sketcher
    else:
        raise LinknetError(f"unknown split {split!r} (known: {', '.join(SPLITS)})", "<split>")
    n = total if count is None else int(count)
    if n < 1:
        raise LinknetError(f"count must be at least 1, got {n}", "<count>")
    s = len(subsets)
    return [(f"{subsets[k % s]}_{k // s:03d}", subsets[k % s]) for k in range(n)]


def make_sample(split: str, index: int, subset: str, config: Config, seed: int):
    """Generate and draw image ``index`` of ``split``: ``(Rendering, Mechanism)``."""

    g = config.generator
    rng = np.random.default_rng([int(seed), _SPLIT_CODE[split], int(index)])
    mech = build(g, rng)
    rendering = render.render(mech, subset, rng, g.width, g.height, scale=config.render.supersample)
    return rendering, mech


def stick_diagram_sample(family: str, seed: int, dashed_frame: bool = False) -> tuple:
    """One 800 x 600 image of the mechanism family ``family`` in the stick-diagram look, no
    partial or extra points: ``(Rendering, Label)`` (the label's ``image`` a bare name). With
    ``dashed_frame`` the frame is a dashed line between the pivots and no ground symbol is drawn.
    The images of ``tests/test_inference.py`` and ``bench/study_inference_panel.py``."""
    rng = np.random.default_rng([int(seed), 14])
    mech = random_mechanism(rng, family=family, partial_prob=0.0, extra_point_prob=0.0)
    style = render.sample_style("stick_diagram", rng)
    if dashed_frame:
        style = replace(style, ground="none", frame_link_prob=1.0, frame_dash_prob=1.0)
    rendering = render.render(mech, style, rng)
    label = Label(image=f"{family}_{seed}.png", width=800, height=600, linkage=rendering.linkage,
                  extra={"ground_ground_edges": [list(e) for e in rendering.ground_ground_edges]})
    return rendering, label


def _label_extra(rendering, mech) -> dict:
    """Optional label keys: the mechanism family and, as in the real-world labels, the drawn
    frame links between ground pivots."""
    extra = {"mechanism": mech.family}
    if rendering.ground_ground_edges:
        extra["ground_ground_edges"] = [list(e) for e in rendering.ground_ground_edges]
    return extra


def _versions() -> dict:
    return {"data": DATA_VERSION, "render": render.RENDER_VERSION,
            "generator": GENERATOR_VERSION}


def split_key(split: str, config: Config, count: int | None = None, seed: int | None = None) -> dict:
    """Everything that decides a generated split's bytes."""
    return {"split": split, "seed": int(config.data.seed if seed is None else seed),
            "count": len(split_plan(split, config, count)),
            "generator": config_to_dict(config.generator), "render": config_to_dict(config.render),
            "versions": _versions()}


def split_hash(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]


def generate_split(split: str, out: str | os.PathLike, config: Config, count: int | None = None,
                   seed: int | None = None, progress: bool = True) -> Path:
    """Write a split as a SPEC dataset at ``out``, atomically (a finished folder or none).

    Args:
        split: ``textbook`` or ``sketch``.
        out: the dataset folder; an existing one is replaced.
        config: its ``generator``, ``render`` and ``data.seed`` apply.
        count: number of images (default: the split's size from ``config.render``).
        seed: dataset seed (default ``config.data.seed``).
        progress: show a tqdm progress bar.

    Returns:
        The path of the dataset folder.
    """

    seed = int(config.data.seed if seed is None else seed)
    plan = split_plan(split, config, count)
    samples = ((name, subset, *make_sample(split, index, subset, config, seed))
               for index, (name, subset) in enumerate(plan))
    return write_generated(out, samples, len(plan), config, split_key(split, config, count, seed),
                           f"generate {split}", progress)


def generate_probe_set(family: str, out: str | os.PathLike, config: Config, mechanisms: tuple[str, ...],
                       count: int, seed: int = 0, progress: bool = True) -> Path:
    """A SPEC dataset of ``count`` images of one probe family (:data:`render.PROBE_FAMILIES`,
    in no split), the mechanism families ``mechanisms`` in turn, for evaluation only."""
    if family not in render.PROBE_FAMILIES:
        raise LinknetError(f"unknown probe family {family!r} (known: {', '.join(render.PROBE_FAMILIES)})", "<family>")
    g = config.generator

    def samples():
        for index in range(count):
            rng = np.random.default_rng([int(seed), _PROBE_CODE, int(index)])
            mech = build(g, rng, mechanisms[index % len(mechanisms)])
            rendering = render.render(mech, family, rng, g.width, g.height, scale=config.render.supersample)
            yield f"{family}_{index:03d}", family, rendering, mech

    key = {"probe": family, "mechanisms": list(mechanisms), "count": int(count), "seed": int(seed),
           "generator": config_to_dict(g), "render": config_to_dict(config.render), "versions": _versions()}
    return write_generated(out, samples(), count, config, key, f"generate {family}", progress)


def randomized_samples(config: Config, count: int, seed: int = 0):
    """``count`` samples of the randomized family (:mod:`linknet.data.render.randomized`): each
    image's size, mechanism and every drawing choice drawn on its own; ``(name, subset,
    Rendering, Mechanism)`` as :func:`write_generated` takes them."""
    for index in range(count):
        rng = np.random.default_rng([int(seed), _RANDOMIZED_CODE, int(index)])
        width, height = randomized.image_size(rng)
        mech = build(randomized.generator_config(config.generator, width, height), rng)
        style = randomized.random_style(rng, width, height)
        rendering = render.render(mech, style, rng, width, height, scale=config.render.supersample)
        yield f"{randomized.FAMILY}_{index:05d}", randomized.FAMILY, rendering, mech


def randomized_key(config: Config, count: int, seed: int) -> dict:
    return {"randomized": int(count), "seed": int(seed), "generator": config_to_dict(config.generator),
            "render": config_to_dict(config.render), "versions": _versions()}


def generate_randomized(out: str | os.PathLike, config: Config, count: int, seed: int = 0,
                        progress: bool = True) -> Path:
    """A SPEC dataset of ``count`` images of the randomized family."""
    key = randomized_key(config, count, seed)
    return write_generated(out, randomized_samples(config, count, seed), count, config, key,
                           f"generate {randomized.FAMILY}", progress)


def cached_randomized(config: Config, count: int, seed: int, progress: bool = False) -> Path:
    """``count`` images of the randomized family of ``seed`` under ``config.data.cache_dir``,
    generated only when missing or out of date (as :func:`cached_split`)."""
    key = randomized_key(config, count, seed)
    path = Path(config.data.cache_dir) / f"{randomized.FAMILY}-{split_hash(key)}"
    if _stamped(path, key):
        return path
    return write_generated(path, randomized_samples(config, count, seed), count, config, key,
                           f"generate {randomized.FAMILY}", progress)


def _stamped(path: Path, key: dict) -> bool:
    """Whether ``path`` holds the generated dataset of ``key`` (its stamp intact and matching)."""
    stamp = path / "dataset.json"
    if stamp.is_file():
        try:
            return read_json(stamp).get("hash") == split_hash(key)
        except LinknetError:
            pass  # a damaged stamp: make it again
    return False


def write_generated(out: str | os.PathLike, samples, count: int, config: Config, key: dict, desc: str,
                    progress: bool = True) -> Path:
    """Write ``(name, subset, Rendering, Mechanism)`` samples as a SPEC dataset at ``out``,
    atomically (a finished folder or none; an existing one is replaced)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise LinknetError("exists and is not a folder", out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        (tmp / "images").mkdir(parents=True)
        (tmp / "labels").mkdir()
        for name, subset, rendering, mech in tqdm(samples, total=count, desc=desc, unit="img", disable=not progress):
            save_image(tmp / "images" / f"{name}.png", rendering.image, compress_level=1)
            height, width = rendering.image.shape[:2]
            label = Label(image=f"images/{name}.png", width=width, height=height,
                          linkage=rendering.linkage, subset=subset, kind=rendering.kind,
                          extra_points=rendering.extra_points, extra=_label_extra(rendering, mech))
            write_label(tmp / "labels" / f"{name}.json", label)
        save_config(tmp / "config.yaml", config)
        atomic_write_json(tmp / "dataset.json", {**key, "hash": split_hash(key)})
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        if out.exists():
            os.replace(out, old)
        os.replace(tmp, out)
        if old.exists():
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def cached_split(split: str, config: Config, progress: bool = False) -> Path:
    """The split under ``config.data.cache_dir``, generated only when missing or out of date.

    The folder is ``<cache_dir>/<split>-<hash>``, the hash covering the seed, the generator and
    render configs and the code versions, so a changed config gets its own folder.
    """
    key = split_key(split, config)
    path = Path(config.data.cache_dir) / f"{split}-{split_hash(key)}"
    if _stamped(path, key):
        return path
    return generate_split(split, path, config, progress=progress)
