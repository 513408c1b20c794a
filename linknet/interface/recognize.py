"""Recognize users' images: any size or mode in, SPEC section 2 JSON and an overlay PNG out.

Where it sits: the user's end of the pipeline (issue 6), behind ``linknet recognize``. Each image
is brought to the working scale the detectors were trained at (the longer side 800 px, the
paper's 800 x 600 figures), recognized by :func:`linknet.pipeline.recognize`, and every
coordinate is mapped back to the input image's pixels, so the JSON lands on the user's picture
whatever its size. One bad file never stops the others: :func:`recognize_file` raises a one-line
:class:`~linknet.errors.LinknetError` naming the file and the fault, and the caller goes on.
"""

from __future__ import annotations

import dataclasses
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from linknet.candidates import Candidates, Solution, recognition_json
from linknet.config import config_from_dict, config_to_dict
from linknet.errors import LinknetError
from linknet.fileio import atomic_write_json, check_outputs, load_rgb, save_image
from linknet.mechanics.linkage import Linkage
from linknet.pipeline import load_model, recognize
from linknet.viz import draw_candidates, draw_linkage, side_by_side

#: Longer side of the image the detectors see (they were trained on 800 x 600 figures).
WORKING_SIDE = 800
#: Inputs smaller than this are icons, not drawings of a linkage.
MIN_INPUT_SIDE = 32
#: The shorter side at working scale must hold one 64 px detector window.
MIN_WORKING_SIDE = 64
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


@dataclass(frozen=True, eq=False)
class PreparedImage:
    """A user's image, as given and at working scale.

    - ``rgb`` ``(H, W, 3)`` uint8: the input, transparency flattened onto white (for drawing).
    - ``grey`` ``(h, w)`` float32 in [0, 1], 0 = ink: what the detectors see, longer side
      :data:`WORKING_SIDE`.
    - ``sx``, ``sy``: working pixels per input pixel along x and y (equal up to rounding).
    """

    path: Path
    rgb: np.ndarray
    grey: np.ndarray
    sx: float
    sy: float

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    def to_input(self, xy: np.ndarray) -> np.ndarray:
        """Working-scale points ``(K, 2)`` in input pixels (pixel centres map onto pixel centres)."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        return (xy + 0.5) / [self.sx, self.sy] - 0.5

    def to_working(self, xy: np.ndarray) -> np.ndarray:
        """Input-pixel points ``(K, 2)`` at working scale (the inverse of :meth:`to_input`)."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        return (xy + 0.5) * [self.sx, self.sy] - 0.5


def prepare_image(path: str | os.PathLike, working_side: int = WORKING_SIDE) -> PreparedImage:
    """Load any image PIL reads (PNG, JPEG, grey, RGB, RGBA, palette, 16-bit) and resize it so
    that its longer side is ``working_side``.

    The grey image is the luminance of the RGB one, as :func:`linknet.fileio.load_grey` gives
    for training images; an input already at working size is used unresampled.

    Raises:
        LinknetError: the file is missing, empty, not an image, truncated, too large to decode,
            or too small or thin to hold a linkage.
    """
    path = Path(path)
    with warnings.catch_warnings():
        # PIL warns of "decompression bombs" above 89 Mpx; fileio's own limit gives the one line
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        rgb = load_rgb(path)
    h, w = rgb.shape[:2]
    if min(w, h) < MIN_INPUT_SIDE:
        raise LinknetError(f"image is {w} x {h}: too small to hold a linkage (at least "
                           f"{MIN_INPUT_SIDE} px a side)", path)
    scale = working_side / max(w, h)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    if min(size) < MIN_WORKING_SIDE:
        raise LinknetError(f"image is {w} x {h}: at working scale ({size[0]} x {size[1]}) its shorter "
                           f"side is under {MIN_WORKING_SIDE} px, too small to hold a linkage", path)
    grey = Image.fromarray(rgb).convert("L")
    if grey.size != size:
        grey = grey.resize(size, Image.Resampling.LANCZOS)
    return PreparedImage(path, rgb, np.asarray(grey, np.float32) / 255.0, size[0] / w, size[1] / h)


def candidates_to_input(cands: Candidates, prep: PreparedImage) -> Candidates:
    return Candidates(prep.to_input(cands.joints), cands.joint_confidence, cands.edges, cands.edge_confidence)


def solution_to_input(solution: Solution, prep: PreparedImage) -> Solution:
    lk = solution.linkage
    return Solution(Linkage(prep.to_input(lk.joints), lk.edges, lk.ground), solution.candidate_joints,
                    solution.feasible, solution.objectives)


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
    rec = recognize(model, prep.grey, seed=seed)
    cands = candidates_to_input(rec.candidates, prep)
    solutions = tuple(solution_to_input(s, prep) for s in rec.solutions)[:max_solutions]
    if not solutions:
        raise LinknetError(f"no linkage found ({cands.num_joints} joint candidates and "
                           f"{len(cands.edges)} connections survived detection)", path)
    data = recognition_json(str(path), prep.width, prep.height, cands, list(solutions),
                            working_size=list(prep.grey.shape[::-1]))
    json_path = atomic_write_json(out_dir / f"{name}.json", data)
    png_path = save_image(out_dir / f"{name}.png", overlay(prep.rgb, cands, solutions[0].linkage))
    return RecognizedImage(json_path, png_path, data, prep, cands, solutions, time.perf_counter() - t0)
