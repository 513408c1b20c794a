"""Recognize users' images: any size or mode in, SPEC section 2 JSON and an overlay PNG out.

Each image is brought to the working scale the detectors were trained at (the longer side 800 px,
the paper's 800 x 600), recognized, and its coordinates mapped back to the input image's pixels.
One bad file never stops the others: each failure is reported as one line, and the caller exits
non-zero when any failed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from linknet.candidates import Candidates, Solution, recognition_json
from linknet.errors import LinknetError
from linknet.fileio import atomic_write_json, open_image, pil_to_grey, save_image
from linknet.linkage import Linkage

WORKING_SIDE = 800
MODELS_DIR = Path(__file__).resolve().parent / "models"
STYLES = ("textbook", "sketch")


def shipped_checkpoint(style: str) -> Path:
    if style not in STYLES:
        raise LinknetError(f"unknown style {style!r} (choose {' or '.join(STYLES)})")
    return MODELS_DIR / f"{style}.pt"


@dataclass
class PreparedImage:
    path: Path
    rgb: np.ndarray        # (H, W, 3) uint8 at input size
    grey: np.ndarray       # (h, w) float32 at working scale
    scale: float           # working pixels per input pixel


def prepare_image(path: str | os.PathLike, working_side: int = WORKING_SIDE) -> PreparedImage:
    """Load any image PIL reads and resize it so its longer side is ``working_side``."""
    path = Path(path)
    image = open_image(path)
    w, h = image.size
    if min(w, h) < 32:
        raise LinknetError(f"image is too small ({w} x {h}); a linkage needs at least 32 px a side", path)
    grey_full = pil_to_grey(image)
    rgb = (np.repeat(grey_full[..., None], 3, 2) * 255 + 0.5).astype(np.uint8)
    if image.mode in ("RGB", "RGBA", "P", "CMYK", "YCbCr", "LAB", "HSV"):
        from linknet.fileio import load_rgb
        rgb = load_rgb(path)
    scale = working_side / max(w, h)
    g8 = Image.fromarray((grey_full * 255 + 0.5).astype(np.uint8))
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    grey = np.asarray(g8.resize(size, Image.Resampling.LANCZOS), np.float32) / 255.0
    return PreparedImage(path, rgb, grey, scale)


def to_input_pixels(solution: Solution, scale: float) -> Solution:
    lk = solution.linkage
    return Solution(Linkage(lk.joints / scale, lk.edges, lk.ground), solution.candidate_joints,
                    solution.feasible, solution.objectives)


def recognize_file(model, path: str | os.PathLike, out_dir: str | os.PathLike, seed: int = 0,
                   top: int | None = None) -> dict:
    """Recognize one image; write ``out_dir/NAME.json`` and ``out_dir/NAME.png``; return the JSON."""
    from linknet.pipeline import recognize
    from linknet.viz import draw_candidates, draw_linkage, side_by_side

    prep = prepare_image(path)
    rec = recognize(model, prep.grey, seed=seed)
    cands: Candidates = rec.candidates.scaled(1 / prep.scale, 1 / prep.scale)
    solutions = [to_input_pixels(s, prep.scale) for s in rec.solutions]
    if top is not None:
        solutions = solutions[:top]
    if not solutions:
        raise LinknetError(f"no linkage found ({cands.num_joints} joint candidates, "
                           f"{len(cands.edges)} connections survived detection)", path)
    out_dir = Path(out_dir)
    name = Path(path).stem
    data = recognition_json(str(path), prep.rgb.shape[1], prep.rgb.shape[0], cands, solutions)
    atomic_write_json(out_dir / f"{name}.json", data)
    picture = side_by_side(draw_candidates(prep.rgb, cands), draw_linkage(prep.rgb, solutions[0].linkage))
    save_image(out_dir / f"{name}.png", picture)
    return data
