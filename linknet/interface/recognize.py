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
import glob
import hashlib
import io
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np
from PIL import Image

from linknet.candidates import Candidates, Solution
from linknet.config import config_from_dict, config_to_dict
from linknet.errors import LinknetError
from linknet.interface import DEFAULT_STYLE, STYLES
from linknet.executor import JobFailed, SerialExecutor
from linknet.fileio import atomic_write_bytes, atomic_write_json, check_outputs, ensure_dir, to_pil
from linknet.mechanics.animate import animation_files, describe_motion
from linknet.mechanics.linkage import Linkage
from linknet.pipeline import (  # noqa: F401  (the image preparation lives in the pipeline; re-exported)
    MIN_INPUT_SIDE,
    MIN_WORKING_SIDE,
    WORKING_SIDE,
    PreparedImage,
    candidates_to_input,
    load_model,
    model_fingerprint,
    prepare_image,
    recognize_image,
)
from linknet.viz import draw_candidates, draw_linkage, side_by_side

#: Longer side of the overlay PNG (larger inputs are drawn scaled down).
MAX_OVERLAY_SIDE = 1600
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"


def shipped_checkpoint(style: str) -> Path:
    """The shipped model of a drawing style (:data:`STYLES`), in ``linknet/models/``."""
    if style not in STYLES:
        raise LinknetError(f"unknown style {style!r} (choose {', '.join(STYLES)})")
    return MODELS_DIR / f"{style}.pt"


def load_default_model(style: str = DEFAULT_STYLE):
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


def overlay(rgb: np.ndarray, cands: Candidates, linkage: Linkage, max_side: int = MAX_OVERLAY_SIDE,
            extra_points=None) -> np.ndarray:
    """The overlay PNG: candidates (left) and the top solution (right, with its tracers'
    ``extra_points`` as squares) drawn over the image.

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
        extra_points = None if extra_points is None else np.asarray(extra_points, np.float64) * s
    return side_by_side(draw_candidates(rgb, cands), draw_linkage(rgb, linkage, extra_points))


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


def _recognition(model, path, seed: int, max_solutions: int | None, data: bytes | None = None):
    """``(prepared image, candidates, solutions, SPEC JSON)`` of one image, nothing written."""
    if max_solutions is not None and max_solutions < 1:
        raise ValueError(f"max_solutions must be at least 1, got {max_solutions}")
    prep = prepare_image(path, data=data)
    rec = recognize_image(model, prep, seed=seed)
    cands = rec.candidates
    solutions = tuple(rec.solutions)[:max_solutions]
    if not solutions:
        raise LinknetError(f"no linkage found ({cands.num_joints} joint candidates and "
                           f"{len(cands.edges)} connections survived detection)", path)
    return prep, cands, solutions, rec.to_json(str(path), prep.width, prep.height, max_solutions)


def json_bytes(data) -> bytes:
    """A JSON document as every linknet result file holds it (what ``atomic_write_json`` writes)."""
    return (json.dumps(data, indent=1) + "\n").encode()


def png_bytes(image: np.ndarray) -> bytes:
    """An image as PNG, at zlib level 3: half the time of PIL's default 6 for a quarter more
    bytes (25 ms against 44 ms for a 1600 x 600 overlay)."""
    buf = io.BytesIO()
    to_pil(image).save(buf, format="PNG", compress_level=3)
    return buf.getvalue()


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

    out_dir = Path(out_dir)
    name = name or Path(path).stem
    check_outputs([(out_dir / f"{name}.json", path), (out_dir / f"{name}.png", path)], [path])
    t0 = time.perf_counter()
    prep, cands, solutions, data = _recognition(model, path, seed, max_solutions)
    json_path = atomic_write_bytes(out_dir / f"{name}.json", json_bytes(data))
    png_path = atomic_write_bytes(out_dir / f"{name}.png", png_bytes(overlay(prep.rgb, cands, solutions[0].linkage,
                                                                           extra_points=solutions[0].extra_points)))
    return RecognizedImage(json_path, png_path, data, prep, cands, solutions, time.perf_counter() - t0)


# --------------------------------------------------------------------------- batches

#: Image files a folder given to ``linknet recognize`` contributes (by suffix, any case).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".gif", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pbm")
#: Where a batch notes, per image, what made its outputs (see :func:`recognize_files`).
DONE_DIR = "records"


def expand_inputs(items: Iterable[str]) -> list[str]:
    """Image files from files, folders (their images, sorted; not recursive) and glob patterns
    (``**`` recursive), in the order given; a file named twice is kept once.

    Raises:
        LinknetError: a folder with no image, or a pattern that matches no file.
    """
    paths: list[str] = []
    for item in items:
        item = os.fspath(item)
        if Path(item).is_dir():
            found = sorted(str(p) for p in Path(item).iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
            if not found:
                raise LinknetError(f"folder holds no image file ({', '.join(IMAGE_SUFFIXES[:4])}, ...)", item)
        elif glob.has_magic(item) and not Path(item).exists():
            found = sorted(p for p in glob.glob(item, recursive=True) if Path(p).is_file())
            if not found:
                raise LinknetError("pattern matches no file", item)
        else:
            found = [item]  # a missing or bad file is that image's one-line error, later
        paths += found
    seen: set = set()
    return [p for p in paths if not (os.path.abspath(p) in seen or seen.add(os.path.abspath(p)))]


@dataclass(frozen=True)
class BatchSettings:
    """What a batch's outputs depend on besides the model and the image."""

    seed: int = 0
    max_solutions: int | None = None
    animate: bool = False
    crank: tuple[int, int] | None = None


@dataclass(frozen=True, eq=False)
class ImageOutputs:
    """One image's files (``{suffix: bytes}``), made by a worker and written by the client."""

    files: dict
    summary: str
    seconds: float
    note: str | None = None  # a part left out, e.g. why it was not animated


@dataclass(frozen=True)
class BatchImage:
    """How one image of a batch ended: ``status`` done, skipped (its outputs were there) or
    failed (``error`` says why, in one line naming the file)."""

    path: str
    status: str
    files: tuple[Path, ...] = ()
    summary: str = ""
    error: str | None = None
    seconds: float = 0.0


def recognition_outputs(shared, item) -> ImageOutputs | LinknetError:
    """The batch job: one image (``item``: its path as given and its bytes, or the error of
    reading them) with ``shared``:
    ``(model, BatchSettings)``. A user's mistake comes back as the error, not raised."""
    model, settings = shared
    path, data = item
    if isinstance(data, LinknetError):  # the client could not read the file
        return data
    t0 = time.perf_counter()
    try:
        prep, cands, solutions, rec = _recognition(model, path, settings.seed, settings.max_solutions, data)
        top = solutions[0].linkage
        files = {".json": json_bytes(rec),
                 ".png": png_bytes(overlay(prep.rgb, cands, top, extra_points=solutions[0].extra_points))}
        summary = (f"{top.num_joints} joints, {len(top.bodies)} bodies, ground {list(top.ground)}, "
                   f"{len(solutions)} solutions")
        note = None
        if settings.animate:
            try:
                files[".gif"], files[".csv"], motion = animation_files(
                    top, prep.rgb, settings.crank, source=path, extra_points=solutions[0].extra_points,
                    extra_point_bodies=solutions[0].extra_point_bodies)
                summary += f"; {describe_motion(motion)}"
            except LinknetError as e:
                note = f"{e} (not animated)"
    except LinknetError as e:
        return e
    return ImageOutputs(files, summary, time.perf_counter() - t0, note)


def batch_key(fingerprint: str, settings: BatchSettings, data: bytes) -> str:
    """What an image's outputs depend on: the model, the settings and the image's bytes."""
    digest = hashlib.sha256(f"{fingerprint}|{settings!r}|".encode())
    digest.update(data)
    return digest.hexdigest()


def _done_path(out_dir: Path, name: str) -> Path:
    return out_dir / DONE_DIR / f"{name}.json"


def _is_done(out_dir: Path, name: str, key: str) -> tuple[Path, ...] | None:
    """The outputs of ``name`` where its record says they were made under ``key`` and each file
    is still the one written then; else None."""
    path = _done_path(out_dir, name)
    try:
        record = json.loads(path.read_bytes())
        if record.get("key") != key:
            return None
        files = tuple(out_dir / f for f in record["files"])
        for f, digest in zip(files, record["files"].values()):
            if hashlib.sha256(f.read_bytes()).hexdigest() != digest:
                return None
        return files
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def recognize_files(model, paths, out_dir: str | os.PathLike, settings: BatchSettings | None = None,
                    executor=None, force: bool = False) -> Iterator[BatchImage]:
    """Recognize many images; per image ``out_dir/NAME.json`` and ``NAME.png`` (and ``.gif``,
    ``.csv`` where ``settings.animate``), as :func:`recognize_file` writes them.

    Yields one :class:`BatchImage` per image as it ends (skipped ones first, then in the order
    the workers finish). The workers recognize; this process reads each image, sends its bytes,
    and writes what comes back, each file atomically, then ``out_dir/records/NAME.json``: the key
    of the model, settings and image bytes (:func:`batch_key`) and the hash of each file. An
    image whose record matches and whose files are unchanged is skipped unless ``force``; a
    killed batch run again therefore resumes where it stopped. Outputs do not depend on where
    they were made (the same bytes in this process, a pool or a cluster).

    Args:
        model: a :class:`linknet.pipeline.Model`, sent to each worker once.
        paths: image files (see :func:`expand_inputs` for folders and patterns).
        out_dir: the output folder (created).
        settings: :class:`BatchSettings` (default: seed 0, every solution, no animation).
        executor: from :func:`linknet.executor.make_executor` (default: this process).
        force: recognize every image again, whatever its record says.
    """
    settings = settings or BatchSettings()
    executor = executor or SerialExecutor()
    out_dir = ensure_dir(out_dir)
    paths = [os.fspath(p) for p in paths]
    fingerprint = model_fingerprint(model)
    taken: dict[str, str] = {}
    jobs: list[tuple[str, str, str]] = []  # (path, name, key)
    for path in paths:
        name = Path(path).stem
        if name in taken:
            yield BatchImage(path, "failed", error=str(LinknetError(
                f"its output name {name!r} is taken by {taken[name]} in this call (rename one of them)", path)))
            continue
        taken[name] = path
        try:
            key = batch_key(fingerprint, settings, _read(path))
        except LinknetError:
            key = None  # its job says why, in its turn
        done = None if force or key is None else _is_done(out_dir, name, key)
        if done is not None:
            yield BatchImage(path, "skipped", done)
        else:
            jobs.append((path, name, key))

    # each image to redo is read a second time here, as its job is sent (from the page cache):
    # holding the bytes from the check above would put the whole batch in memory
    def items():
        for path, _, _ in jobs:
            try:
                yield path, _read(path)
            except LinknetError as e:
                yield path, e

    for index, result in executor.map(recognition_outputs, (model, settings), items()):
        path, name, key = jobs[index]
        if isinstance(result, (LinknetError, JobFailed)):
            yield BatchImage(path, "failed", error=str(result) if isinstance(result, LinknetError)
                             else f"{path}: {result}")
            continue
        written = tuple(atomic_write_bytes(out_dir / f"{name}{suffix}", data)
                        for suffix, data in result.files.items())
        atomic_write_json(_done_path(out_dir, name), {
            "key": key, "files": {f"{name}{suffix}": hashlib.sha256(data).hexdigest()
                                  for suffix, data in result.files.items()}})
        yield BatchImage(path, "done", written, result.summary, f"{path}: {result.note}" if result.note else None,
                         result.seconds)


def _read(path: str) -> bytes:
    p = Path(path)
    if not p.exists():
        raise LinknetError("no such file", path)
    if p.is_dir():
        raise LinknetError("is a folder, expected an image file", path)
    try:
        return p.read_bytes()
    except OSError as e:
        raise LinknetError(f"cannot read ({e.strerror or type(e).__name__})", path) from None
