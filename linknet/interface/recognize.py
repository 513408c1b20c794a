"""Recognize users' images: any size or mode in, SPEC section 2 JSON and an overlay PNG out.

Where it sits: the user's end of the pipeline (issue 6), behind ``linknet recognize``. Each image
is brought to the working scale the detectors were trained at (the longer side 800 px, the
paper's 800 x 600 figures), recognized and mapped back to the input image's pixels by
:mod:`linknet.pipeline` (:func:`~linknet.pipeline.prepare_image`,
:func:`~linknet.pipeline.recognize_image`), so the JSON lands on the user's picture whatever its
size; this module only reads and writes the files. One bad file never stops the others: :func:`recognize_file` raises a one-line
:class:`~linknet.errors.LinknetError` naming the file and the fault, and the caller goes on.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
import torch
from PIL import Image

from linknet.candidates import Candidates, Solution
from linknet.config import config_from_dict, config_to_dict
from linknet.errors import LinknetError
from linknet.fileio import atomic_write_json, check_outputs, save_image
from linknet.mechanics.linkage import Linkage
from linknet.pipeline import (  # noqa: F401  (the image preparation lives in the pipeline; re-exported)
    MIN_INPUT_SIDE,
    MIN_WORKING_SIDE,
    WORKING_SIDE,
    PreparedImage,
    candidates_to_input,
    load_model,
    prepare_image,
    recognize_image,
)
from linknet.viz import draw_candidates, draw_linkage, side_by_side

#: Longer side of the overlay PNG (larger inputs are drawn scaled down).
MAX_OVERLAY_SIDE = 1600
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
STYLES = ("textbook", "sketch")


def shipped_checkpoint(style: str) -> Path:
    """The default model of a drawing style, shipped in ``linknet/models/``."""
    if style not in STYLES:
        raise LinknetError(f"unknown style {style!r} (choose {' or '.join(STYLES)})")
    return MODELS_DIR / f"{style}.pt"


def load_default_model(style: str):
    """The shipped model of ``style``, with a clear error where the installation lacks it."""

    path = shipped_checkpoint(style)
    if not path.is_file():
        raise LinknetError(f"the shipped {style} model is missing (train it with "
                           f"'python train.py --config configs/{style}.yaml' or pass --checkpoint)", path)
    return load_model(path)


def with_optimizer(model, overrides: dict | None):
    """The model with some ``optimizer`` settings changed (e.g. ``{"runs": 1}``), validated.

    The detectors' settings are fixed by training; the optimizer's are free at recognition time.
    """

    if not overrides:
        return model
    data = config_to_dict(model.config)
    data["optimizer"].update(overrides)
    config = config_from_dict(data, "--set")
    return dataclasses.replace(model, config=config)


def overlay(rgb: np.ndarray, cands: Candidates, linkage: Linkage, max_side: int = MAX_OVERLAY_SIDE) -> np.ndarray:
    """The overlay PNG: candidates (left) and the top solution (right) drawn over the image.

    Inputs larger than ``max_side`` are drawn scaled down (the picture only; the JSON keeps input
    pixels).
    """

    h, w = rgb.shape[:2]
    s = min(1.0, max_side / max(h, w))
    if s < 1.0:
        rgb = np.asarray(Image.fromarray(rgb).resize((max(1, round(w * s)), max(1, round(h * s))),
                                                     Image.Resampling.LANCZOS))
        cands = cands.scaled(s, s)
        linkage = Linkage(linkage.joints * s, linkage.edges, linkage.ground)
    return side_by_side(draw_candidates(rgb, cands), draw_linkage(rgb, linkage))


@dataclass(frozen=True, eq=False)
class RecognizedImage:
    """What :func:`recognize_file` wrote and found for one image (coordinates in input pixels)."""

    json_path: Path
    png_path: Path
    data: dict
    prepared: PreparedImage
    candidates: Candidates
    solutions: tuple[Solution, ...]
    seconds: float

    @property
    def top(self) -> Solution:
        return self.solutions[0]


def recognize_file(model, path: str | os.PathLike, out_dir: str | os.PathLike, seed: int = 0,
                   name: str | None = None, max_solutions: int | None = None) -> RecognizedImage:
    """Recognize one image; write ``out_dir/NAME.json`` (SPEC section 2) and ``out_dir/NAME.png``.

    Args:
        model: a :class:`linknet.pipeline.Model`.
        path: the image file.
        out_dir: where the two files go (created if needed).
        seed: the optimizer's seed (the same seed gives the same solutions).
        name: output stem (default: the image's stem).
        max_solutions: write at most this many solutions (default: every distinct solution of
            the final Pareto set, best first).

    Returns:
        :class:`RecognizedImage`.

    Raises:
        LinknetError: a bad image file (see :func:`prepare_image`), no linkage found in it, an
            output that would overwrite the image (checked before any work), or an ``out_dir``
            that cannot be written.
    """

    if max_solutions is not None and max_solutions < 1:
        raise ValueError(f"max_solutions must be at least 1, got {max_solutions}")
    out_dir = Path(out_dir)
    name = name or Path(path).stem
    check_outputs([(out_dir / f"{name}.json", path), (out_dir / f"{name}.png", path)], [path])
    t0 = time.perf_counter()
    prep = prepare_image(path)
    rec = recognize_image(model, prep, seed=seed)
    cands = rec.candidates
    solutions = tuple(rec.solutions)[:max_solutions]
    if not solutions:
        raise LinknetError(f"no linkage found ({cands.num_joints} joint candidates and "
                           f"{len(cands.edges)} connections survived detection)", path)
    data = rec.to_json(str(path), prep.width, prep.height, max_solutions)
    json_path = atomic_write_json(out_dir / f"{name}.json", data)
    png_path = save_image(out_dir / f"{name}.png", overlay(prep.rgb, cands, solutions[0].linkage))
    return RecognizedImage(json_path, png_path, data, prep, cands, solutions, time.perf_counter() - t0)


def default_workers(count: int) -> int:
    """Worker processes for ``count`` images: one per core this process may use, at most one
    per image."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(1, min(cores, count))


def recognize_files(model, paths, out_dir: str | os.PathLike, seed: int = 0,
                    max_solutions: int | None = None,
                    workers: int | None = None) -> Iterator[tuple[str, RecognizedImage | LinknetError]]:
    """:func:`recognize_file` for each image, in parallel worker processes.

    Yields ``(path, result)`` in input order as each image is done; ``result`` is the
    :class:`RecognizedImage`, or the :class:`LinknetError` naming the file when the image was bad
    (the others go on). An image whose output name (its stem) an earlier image of the call took
    is that error too. Each image's outputs equal those of :func:`recognize_file` alone: the
    workers run the same code on the same model, and each image's solutions depend only on it
    and ``seed``.

    Args:
        model: a :class:`linknet.pipeline.Model` or the path of a checkpoint (loaded once by
            each worker, or once here when the images are recognized in this process).
        paths: the image files.
        out_dir: where each image's two files go.
        seed, max_solutions: as for :func:`recognize_file`.
        workers: processes (default :func:`default_workers`); 1 recognizes the images here, one
            after another. Each worker uses one torch thread: the images, not the convolutions,
            share the cores.
    """
    paths = [os.fspath(p) for p in paths]
    taken: dict[str, str] = {}
    jobs, clashes = [], {}
    for i, path in enumerate(paths):
        name = Path(path).stem
        if name in taken:
            clashes[i] = LinknetError(f"its output name {name!r} is taken by {taken[name]} in this call "
                                      "(rename one of them)", path)
        else:
            taken[name] = path
            jobs.append((i, path))
    workers = default_workers(len(jobs)) if workers is None else max(1, min(int(workers), len(jobs)))
    if workers <= 1:
        if isinstance(model, (str, os.PathLike)):
            model = load_model(model)
        results = (_recognize_job(model, path, out_dir, seed, max_solutions) for _, path in jobs)
        pool = None
    else:
        # fork where there is one: the workers inherit the loaded model (and the start-up) instead
        # of importing linknet and torch again; the parent has run no torch threads to inherit
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        pool = context.Pool(workers, initializer=_worker_start, initargs=(model,))
        results = pool.imap(_worker_job, [(path, os.fspath(out_dir), seed, max_solutions) for _, path in jobs])
    # the pool starts here, not at the first result: before the caller starts any thread
    return _in_order(paths, clashes, results, pool)


def _in_order(paths, clashes, results, pool):
    try:
        done = iter(results)
        for i, path in enumerate(paths):
            yield path, clashes[i] if i in clashes else next(done)
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()


def _recognize_job(model, path, out_dir, seed, max_solutions):
    try:
        return recognize_file(model, path, out_dir, seed=seed, max_solutions=max_solutions)
    except LinknetError as e:
        return e


_WORKER_MODEL = None


def _worker_start(model) -> None:
    global _WORKER_MODEL
    torch.set_num_threads(1)
    _WORKER_MODEL = load_model(model) if isinstance(model, (str, os.PathLike)) else model


def _worker_job(job):
    return _recognize_job(_WORKER_MODEL, *job)
