"""Make a recognized mechanism move: an animated GIF over the image and a CSV of joint paths.

Where it sits: after recognition (issue 6, "make it move"), behind ``linknet animate`` and
``linknet recognize --animate``. A solution's bodies and ground pivots, with a driving crank
(chosen automatically, or given as ``G,M``), are moved by :func:`linknet.mechanics.kinematics.simulate`:
loop closure solved from pose to pose on the drawing's assembly branch, so mechanisms that do not
decompose into dyads move too. A crank that turns fully loops; a rocker swings between its dead
points and back. Mechanisms with DOF 0 or 2, or locked in the drawn pose, are reported as such
(a :class:`~linknet.errors.LinknetError` naming the fault) and not animated.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from linknet.candidates import read_recognition
from linknet.errors import LinknetError
from linknet.fileio import atomic_write_bytes, check_outputs, load_rgb
from linknet.mechanics.kinematics import Motion, simulate
from linknet.mechanics.linkage import Linkage
from linknet.viz import draw_linkage

PATH_COLOUR = (0, 90, 255)


def parse_crank(text: str | None, path=None) -> tuple[int, int] | None:
    """``"G,M"`` (ground pivot, moving joint of the driving link) as a pair, or None."""
    if text is None:
        return None
    try:
        g, m = (int(v) for v in str(text).split(","))
    except ValueError:
        raise LinknetError(f"--crank takes 'G,M' (two joint indices), got {text!r}", path) from None
    return g, m


def check_crank(linkage: Linkage, crank: tuple[int, int] | None, source=None) -> tuple[int, int] | None:
    """Raise a one-line error unless ``crank`` is a link from a ground pivot of ``linkage``."""
    if crank is None:
        return None
    g, m = crank
    n = linkage.num_joints
    if not (0 <= g < n and 0 <= m < n):
        raise LinknetError(f"crank ({g}, {m}) names a joint that is not one of the solution's {n} "
                           "joints", source)
    if g not in linkage.ground and m in linkage.ground:
        g, m = m, g
    if g not in linkage.ground or m in linkage.ground or (min(g, m), max(g, m)) not in linkage.edges:
        raise LinknetError(f"crank ({g}, {m}) is not a link from a ground pivot to a moving joint "
                           f"(ground pivots: {list(linkage.ground)})", source)
    return g, m


def describe_motion(motion: Motion) -> str:
    """One line on how the mechanism moves: the crank, its range, dead points, branch changes."""
    if not motion.moving:
        return motion.message
    g, m = motion.crank
    if motion.full_rotation:
        text = f"crank {g}-{m} turns fully ({len(motion.angles)} poses)"
        if not motion.closed:
            text += "; after one turn it is not back in the drawn pose (it changes assembly branch)"
        return text
    lo, hi = np.degrees(motion.range)
    dead = ", ".join(f"{np.degrees(a):.1f}" for a in motion.dead_points)
    return (f"crank {g}-{m} rocks over {hi - lo:.1f} degrees ({lo:.1f} to {hi:.1f}); "
            f"dead points at {dead} degrees ({len(motion.angles)} poses)")


def motion_frames(motion: Motion, max_frames: int = 72) -> np.ndarray:
    """Pose indices of an animation, at most ``max_frames``: a loop for a full turn, there and
    back for a rocker (from one dead point to the other and back)."""
    t = len(motion.angles)
    per_sweep = max_frames if motion.full_rotation else max_frames // 2 + 1
    idx = np.unique(np.linspace(0, t - 1, max(2, min(t, per_sweep))).round().astype(int))
    if motion.full_rotation:
        return idx
    return np.concatenate([idx, idx[::-1][1:-1]])


def tracer_positions(linkage: Linkage, motion: Motion, extra_points, extra_point_bodies) -> np.ndarray:
    """Where each extra point (a tracer of :class:`~linknet.candidates.Solution`, on body
    ``extra_point_bodies[t]`` of ``linkage``) is in every pose of ``motion``: ``(poses, T, 2)``.
    A body is rigid, so a point keeps its coordinates in the frame of two of its joints."""
    points = np.asarray(extra_points, np.float64).reshape(-1, 2)
    out = np.zeros((len(motion.positions), len(points), 2))
    for t, (xy, b) in enumerate(zip(points, extra_point_bodies)):
        i, j = linkage.bodies[b][:2]
        u, d = linkage.joints[j] - linkage.joints[i], xy - linkage.joints[i]
        a, c = (u @ d) / (u @ u), (u[0] * d[1] - u[1] * d[0]) / (u @ u)  # d = a u + c u_perp
        start, along = motion.positions[:, i], motion.positions[:, j] - motion.positions[:, i]
        out[:, t] = start + a * along + c * np.stack([-along[:, 1], along[:, 0]], 1)
    return out


def render_frames(background: np.ndarray, linkage: Linkage, motion: Motion, max_side: int = 640,
                  max_frames: int = 72, tracers: np.ndarray | None = None) -> list[Image.Image]:
    """Frames of the mechanism moving over ``background``, with every moving joint's path traced
    (and each tracer's, ``tracers`` ``(poses, T, 2)`` from :func:`tracer_positions`, its
    coupler curve).

    Args:
        background: ``(H, W, 3)`` uint8, the image the linkage's coordinates refer to.
        linkage: the solution (edges and ground; its joints are the drawn pose).
        motion: its simulated motion (positions in the background's pixels).
        max_side: longer side of the GIF (larger backgrounds are scaled down).
        max_frames: poses shown per sweep.
    """
    h, w = background.shape[:2]
    s = min(1.0, max_side / max(h, w))
    size = (max(1, round(w * s)), max(1, round(h * s)))
    bg = np.asarray(Image.fromarray(background).resize(size, Image.Resampling.LANCZOS)) if s < 1 else background
    ground = set(linkage.ground)
    # the traced paths (coupler curves) are the same on every frame: draw them once
    paths = Image.new("RGBA", size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(paths)
    tracers = np.zeros((len(motion.positions), 0, 2)) if tracers is None else np.asarray(tracers)
    traced = [motion.positions[:, j] for j in range(linkage.num_joints) if j not in ground]
    for path in traced + [tracers[:, t] for t in range(tracers.shape[1])]:
        pts = [tuple(p) for p in path * s]
        draw.line(pts + (pts[:1] if motion.full_rotation else []), fill=PATH_COLOUR + (255,), width=1)
    frames, palette = [], None
    for k in motion_frames(motion, max_frames):
        pose = Linkage(motion.positions[k] * s, linkage.edges, linkage.ground)
        frame = Image.fromarray(draw_linkage(bg, pose, tracers[k] * s, label_joints=False)).convert("RGBA")
        frame = Image.alpha_composite(frame, paths).convert("RGB")
        # every frame shows the same colours: one adaptive palette (slow to find) serves them all
        palette = palette or frame.quantize(colors=128)
        frames.append(frame.quantize(palette=palette, dither=Image.Dither.NONE))
    return frames


def write_paths_csv(path: str | os.PathLike, motion: Motion) -> Path:
    """One row per pose, in crank-angle order: the angle (degrees), then x and y of every joint."""
    return atomic_write_bytes(path, paths_csv(motion))


def paths_csv(motion: Motion, tracers: np.ndarray | None = None) -> bytes:
    """The CSV of :func:`write_paths_csv`, as bytes; with ``tracers`` ``(poses, T, 2)``, their
    x and y after the joints' (columns ``xt0, yt0, ...``)."""
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    n = motion.positions.shape[1]
    tracers = np.zeros((len(motion.positions), 0, 2)) if tracers is None else np.asarray(tracers)
    out.writerow(["crank_angle_deg"] + [f"{a}{j}" for j in range(n) for a in ("x", "y")]
                 + [f"{a}t{t}" for t in range(tracers.shape[1]) for a in ("x", "y")])
    for angle, pose, points in zip(motion.angles, motion.positions, tracers):
        out.writerow([f"{np.degrees(angle):.6f}"] + [f"{v:.6f}" for v in np.concatenate([pose.reshape(-1),
                                                                                       points.reshape(-1)])])
    return buf.getvalue().encode()


@dataclass(frozen=True, eq=False)
class Animation:
    """What :func:`animate_linkage` wrote, and the motion it drew."""

    gif_path: Path
    csv_path: Path
    motion: Motion

    @property
    def summary(self) -> str:
        return describe_motion(self.motion)


def animation_files(linkage: Linkage, background: np.ndarray, crank: tuple[int, int] | None = None,
                    steps: int = 360, source=None, duration_ms: int = 50,
                    max_frames: int = 72, extra_points=None, extra_point_bodies=()) -> tuple[bytes, bytes, Motion]:
    """What :func:`animate_linkage` writes, as ``(GIF bytes, CSV bytes, motion)``; nothing is
    written (a batch's workers hand the bytes to the client that writes them). ``extra_points``
    on ``extra_point_bodies``: a solution's tracers, moved with their bodies and traced."""
    crank = check_crank(linkage, crank, source)
    motion = simulate(linkage, crank=crank, steps=steps)
    motion.require_moving(source)
    tracers = tracer_positions(linkage, motion, np.zeros((0, 2)) if extra_points is None else extra_points,
                               extra_point_bodies)
    frames = render_frames(background, linkage, motion, max_frames=max_frames, tracers=tracers)
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=duration_ms, loop=0,
                   disposal=2)
    return buf.getvalue(), paths_csv(motion, tracers), motion


def animate_linkage(linkage: Linkage, background: np.ndarray, gif_path: str | os.PathLike,
                    crank: tuple[int, int] | None = None, steps: int = 360, source=None,
                    duration_ms: int = 50, max_frames: int = 72, extra_points=None,
                    extra_point_bodies=()) -> Animation:
    """Simulate ``linkage`` and write ``gif_path`` and the CSV of joint paths beside it
    (``extra_points`` on ``extra_point_bodies``: tracers, as :func:`animation_files` takes them).

    Args:
        linkage: joints in ``background`` pixels, edges, ground pivots.
        background: ``(H, W, 3)`` uint8 image drawn under the mechanism.
        gif_path: the GIF; the CSV is the same path with suffix ``.csv``.
        crank: ``(g, m)`` driving link, or None to choose one (a full turn preferred).
        steps: poses per full crank turn in the CSV.
        source: the file named in errors.
        duration_ms: time each GIF frame is shown.
        max_frames: GIF frames per sweep (a rocker's GIF goes there and back).

    Raises:
        LinknetError: the mechanism does not move (DOF 0 or 2+, no crank, locked), ``crank``
            is not a link on a ground pivot, or the GIF and CSV would be one file (``gif_path``
            ending in ``.csv``) or overwrite ``source``. Nothing is written then.
    """
    gif_path = Path(gif_path)
    check_outputs([(gif_path, source), (gif_path.with_suffix(".csv"), source)], [source] if source else [])
    gif, csv_bytes, motion = animation_files(linkage, background, crank, steps, source, duration_ms, max_frames,
                                             extra_points, extra_point_bodies)
    csv_path = atomic_write_bytes(gif_path.with_suffix(".csv"), csv_bytes)
    atomic_write_bytes(gif_path, gif)
    return Animation(gif_path, csv_path, motion)


def _background_files(data: dict, json_path: Path) -> list[Path]:
    """Where the image a recognition file names may be: as given, or beside the JSON."""
    raw = str(data.get("image") or "")
    if not raw:
        return []
    named = Path(raw)
    return [named, json_path.parent / named, json_path.parent / named.name]


def _background(data: dict, json_path: Path, image: str | os.PathLike | None) -> np.ndarray:
    """The image a recognition file refers to (as given, or beside the JSON), or white paper."""
    if image is not None:
        return load_rgb(image)
    for candidate in _background_files(data, json_path):
        if candidate.is_file():
            background = load_rgb(candidate)
            if background.shape[:2] == (int(data["height"]), int(data["width"])):
                return background
    return np.full((int(data["height"]), int(data["width"]), 3), 255, np.uint8)


def animate_file(json_path: str | os.PathLike, gif_path: str | os.PathLike, crank=None,
                 rank: int = 1, image: str | os.PathLike | None = None, steps: int = 360,
                 max_frames: int = 72) -> Animation:
    """Animate solution ``rank`` of a recognizer output file (SPEC section 2).

    Args:
        json_path: ``NAME.json`` written by ``linknet recognize``.
        gif_path: the GIF to write (the CSV goes beside it).
        crank: ``"G,M"`` or ``(g, m)`` in the solution's joint indices, or None.
        rank: which solution (1 = top).
        image: draw over this image instead of the one the file names (found as given or beside
            the JSON; white paper where neither exists).
        steps: poses per full crank turn in the CSV.
        max_frames: GIF frames per sweep.

    Raises:
        LinknetError: as :func:`animate_linkage`, a malformed file, or a GIF or CSV path that is
            the JSON itself or the image drawn under the motion (checked before any work).
    """
    json_path = Path(json_path)
    data, _, solutions = read_recognition(json_path)
    gif_path = Path(gif_path)
    backgrounds = [image] if image is not None else [p for p in _background_files(data, json_path) if p.is_file()]
    check_outputs([(gif_path, json_path), (gif_path.with_suffix(".csv"), json_path)], [json_path, *backgrounds])
    if not 1 <= rank <= len(solutions):
        raise LinknetError(f"has {len(solutions)} solutions, no rank {rank}", json_path)
    solution = solutions[rank - 1]
    linkage = solution.linkage
    crank = parse_crank(crank, json_path) if isinstance(crank, str) or crank is None else tuple(crank)
    try:
        width, height = int(data["width"]), int(data["height"])
    except (KeyError, TypeError, ValueError):
        raise LinknetError("malformed recognition file (needs integer 'width' and 'height')", json_path) from None
    if width < 1 or height < 1:
        raise LinknetError(f"malformed recognition file (size {width} x {height})", json_path)
    return animate_linkage(linkage, _background(data, json_path, image), gif_path, crank=crank,
                           steps=steps, source=json_path, max_frames=max_frames,
                           extra_points=solution.extra_points, extra_point_bodies=solution.extra_point_bodies)
