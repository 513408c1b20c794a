"""Make a recognized mechanism move: an animated GIF over the image and a CSV of joint paths.

The top solution's bodies and ground pivots, with a driving crank (chosen automatically, or given
as ``G,M``), are moved by :func:`linknet.kinematics.simulate`. A crank that turns fully loops; a
rocker swings between its dead points and back. Mechanisms with DOF 0 or 2, or that are locked in
the drawn pose, are reported as such and not animated.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from linknet.candidates import read_recognition
from linknet.errors import LinknetError
from linknet.fileio import atomic_write, atomic_write_bytes, load_rgb
from linknet.kinematics import Motion, simulate
from linknet.linkage import Linkage
from linknet.viz import draw_linkage

PATH_COLOUR = (0, 90, 255)


def parse_crank(text: str | None, path=None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        g, m = (int(v) for v in str(text).split(","))
    except ValueError:
        raise LinknetError(f"--crank takes 'G,M' (two joint indices), got {text!r}", path) from None
    return g, m


def motion_frames(motion: Motion, max_frames: int = 72) -> np.ndarray:
    """Pose indices of an animation: a loop for a full turn, there and back for a rocker."""
    t = len(motion.angles)
    idx = np.unique(np.linspace(0, t - 1, min(t, max_frames)).round().astype(int))
    if motion.full_rotation:
        return idx
    return np.concatenate([idx, idx[::-1][1:-1]])


def render_frames(background: np.ndarray, linkage: Linkage, motion: Motion, max_side: int = 640,
                  max_frames: int = 72) -> list[Image.Image]:
    """Frames of the mechanism moving over ``background``, with every moving joint's path traced."""
    h, w = background.shape[:2]
    s = min(1.0, max_side / max(h, w))
    size = (max(1, round(w * s)), max(1, round(h * s)))
    bg = np.asarray(Image.fromarray(background).resize(size, Image.Resampling.LANCZOS))
    moving = [j for j in range(linkage.num_joints) if j not in set(linkage.ground)]
    frames = []
    for k in motion_frames(motion, max_frames):
        pose = Linkage(motion.positions[k] * s, linkage.edges, linkage.ground)
        frame = Image.fromarray(draw_linkage(bg, pose, label_joints=False))
        draw = ImageDraw.Draw(frame)
        for j in moving:
            path = motion.positions[:, j] * s
            draw.line([tuple(p) for p in path] + ([tuple(path[0])] if motion.full_rotation else []),
                      fill=PATH_COLOUR, width=1)
        frames.append(frame.convert("P", palette=Image.Palette.ADAPTIVE, colors=128))
    return frames


def write_paths_csv(path: str | os.PathLike, motion: Motion) -> Path:
    """One row per pose: crank angle (degrees), then x and y of every joint."""
    buf = io.StringIO()
    out = csv.writer(buf)
    n = motion.positions.shape[1]
    out.writerow(["crank_angle_deg"] + [f"{a}{j}" for j in range(n) for a in ("x", "y")])
    for angle, pose in zip(motion.angles, motion.positions):
        out.writerow([f"{np.degrees(angle):.4f}"] + [f"{v:.4f}" for v in pose.reshape(-1)])
    return atomic_write_bytes(path, buf.getvalue().encode())


def animate_linkage(linkage: Linkage, background: np.ndarray, gif_path: str | os.PathLike,
                    crank: tuple[int, int] | None = None, steps: int = 180, source=None,
                    duration_ms: int = 60) -> tuple[Path, Path, Motion]:
    """Simulate ``linkage`` and write ``gif_path`` and the CSV beside it."""
    motion = simulate(linkage, crank=crank, steps=steps)
    motion.require_moving(source)
    frames = render_frames(background, linkage, motion)
    gif_path = Path(gif_path)
    atomic_write(gif_path, lambda f: frames[0].save(f, format="GIF", save_all=True, append_images=frames[1:],
                                                    duration=duration_ms, loop=0, disposal=2))
    csv_path = write_paths_csv(gif_path.with_suffix(".csv"), motion)
    return gif_path, csv_path, motion


def animate_file(json_path: str | os.PathLike, gif_path: str | os.PathLike, crank=None,
                 rank: int = 1, image: str | os.PathLike | None = None) -> Path:
    """Animate solution ``rank`` of a recognizer output file (SPEC section 2)."""
    data, _, solutions = read_recognition(json_path)
    if not 1 <= rank <= len(solutions):
        raise LinknetError(f"has {len(solutions)} solutions, no rank {rank}", json_path)
    linkage = solutions[rank - 1].linkage
    crank = parse_crank(crank, json_path) if isinstance(crank, str) or crank is None else tuple(crank)
    source = Path(image) if image else Path(data.get("image", ""))
    if source.is_file():
        background = load_rgb(source)
    else:
        background = np.full((int(data["height"]), int(data["width"]), 3), 255, np.uint8)
    gif, _, _ = animate_linkage(linkage, background, gif_path, crank=crank, source=json_path)
    return gif
