"""Backdrops and motion traces of figures drawn by software (simulators, plotting tools).

Screenshots of linkage programs carry things a printed figure rarely does: a grid, axes with
ticks and numbers, legends, the traced path of a coupler point, the circle the crank pin sweeps,
ghosted earlier poses, and boxes or circles of a synthesis task. Paper backgrounds of sketches
(ruled, squared, dotted) are drawn here too, since they are the same kind of backdrop.
"""

from __future__ import annotations

import numpy as np

from linknet.data.render.styles import FigureStyle
from linknet.data.render.textbook import draw_linkage_bodies, draw_pin
from linknet.mechanics.generator import Mechanism
from linknet.mechanics.linkage import Linkage


def draw_grid(pen, style: FigureStyle, rng, width: int, height: int) -> None:
    step = style.grid_step
    ox, oy = rng.uniform(0, step), rng.uniform(0, step)
    xs, ys = np.arange(ox, width, step), np.arange(oy, height, step)
    c, w = style.grid_colour, 1.0
    if style.grid == "dots":
        for x in xs:
            for y in ys:
                pen.disc((x, y), 1.6, c)
        return
    if style.grid == "ruled":
        pen.segments(np.stack([np.zeros_like(ys), ys], 1), np.stack([np.full_like(ys, width), ys], 1), c, w)
        x = rng.uniform(50, 90)
        pen.segments(np.array([[x, 0.0]]), np.array([[x, height]]), (220, 120, 120), 1.2)
        return
    if style.grid in ("lines", "squares"):
        pen.segments(np.stack([xs, np.zeros_like(xs)], 1), np.stack([xs, np.full_like(xs, height)], 1), c, w)
        pen.segments(np.stack([np.zeros_like(ys), ys], 1), np.stack([np.full_like(ys, width), ys], 1), c, w)


def draw_axes_box(pen, linkage: Linkage, style: FigureStyle, rng, width: int, height: int) -> None:
    """A plotting tool's boxed axes with ticks and tick numbers around the mechanism."""
    lo, hi = linkage.joints.min(axis=0), linkage.joints.max(axis=0)
    x0 = max(min(lo[0] - rng.uniform(30, 70), width * 0.25), 45)
    y0 = max(min(lo[1] - rng.uniform(30, 70), height * 0.25), 8)
    x1 = min(max(hi[0] + rng.uniform(30, 70), width * 0.75), width - 10)
    y1 = min(max(hi[1] + rng.uniform(30, 70), height * 0.75), height - 30)
    ink = (30, 30, 30)
    pen.closed(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), ink, 1.0)
    unit = float(rng.choice([40.0, 50.0, 80.0, 100.0]))   # pixels per tick
    step = float(rng.choice([0.1, 0.2, 0.5, 1.0]))        # data units per tick
    # the data origin sits at a ground pivot or the first tick, as a plotting tool's would
    origin = linkage.joints[linkage.ground[0]] if linkage.ground else np.array([x0, y1])
    size = style.text_size
    kx = np.arange(np.ceil((x0 - origin[0]) / unit), np.floor((x1 - origin[0]) / unit) + 1)
    ky = np.arange(np.ceil((origin[1] - y1) / unit), np.floor((origin[1] - y0) / unit) + 1)
    for k in kx:
        x = origin[0] + k * unit
        pen.segments(np.array([[x, y1]]), np.array([[x, y1 - 5]]), ink, 1.0)
        pen.text((x, y1 + size), f"{round(k * step, 3) + 0.0:g}", "sans", size * 0.85, ink)
    for k in ky:
        y = origin[1] - k * unit
        pen.segments(np.array([[x0, y]]), np.array([[x0 + 5, y]]), ink, 1.0)
        pen.text((x0 - size * 1.4, y), f"{round(k * step, 3) + 0.0:g}", "sans", size * 0.85, ink)


def draw_axes_cross(pen, linkage: Linkage, style: FigureStyle, rng, width: int, height: int) -> None:
    """Axes through an origin (a ground pivot or the centre) with ticks, as in simulators."""
    g = linkage.ground[0] if linkage.ground and rng.random() < 0.7 else None
    o = linkage.joints[g] if g is not None else np.array([width / 2, height / 2]) + rng.uniform(-80, 80, 2)
    ink = (120, 120, 120) if style.family != "web_app" else (70, 140, 190)
    pen.segments(np.array([[0, o[1]], [o[0], 0]]), np.array([[width, o[1]], [o[0], height]]), ink, 1.0)
    step = rng.uniform(25, 60)
    t = np.arange(-20, 21) * step
    xs, ys = o[0] + t, o[1] + t
    xs, ys = xs[(xs > 0) & (xs < width)], ys[(ys > 0) & (ys < height)]
    pen.segments(np.stack([xs, np.full_like(xs, o[1] - 3)], 1), np.stack([xs, np.full_like(xs, o[1] + 3)], 1), ink, 1.0)
    pen.segments(np.stack([np.full_like(ys, o[0] - 3), ys], 1), np.stack([np.full_like(ys, o[0] + 3), ys], 1), ink, 1.0)


def draw_backdrop(pen, linkage: Linkage, style: FigureStyle, rng, width: int, height: int) -> None:
    if style.grid != "none":
        draw_grid(pen, style, rng, width, height)
    if style.axes == "box":
        draw_axes_box(pen, linkage, style, rng, width, height)
    elif style.axes == "cross":
        draw_axes_cross(pen, linkage, style, rng, width, height)
    if rng.random() < style.distractor_prob:
        # synthesis targets: a box or a circle around a pivot, in a contrasting colour
        for _ in range(int(rng.integers(1, 3))):
            c = linkage.joints[int(rng.integers(linkage.num_joints))] + rng.uniform(-30, 30, 2)
            s = rng.uniform(40, 90)
            colour = tuple(int(v) for v in rng.choice([(240, 120, 120), (60, 110, 200)]))
            pen.closed(np.array([[c[0], c[1]], [c[0] + s, c[1]], [c[0] + s, c[1] + s], [c[0], c[1] + s]]), colour, 1.8)


def tracer_paths(mech: Mechanism, positions: np.ndarray) -> list[np.ndarray]:
    """Paths ``(T, 2)`` of the tracer points, carried rigidly with their bodies.

    Each tracer's coordinates in the frame of the first two joints of its body are fixed; the
    frame's pose at every step gives the tracer's position then.
    """
    paths = []
    j0 = positions[0]
    for k, body in enumerate(mech.extra_bodies):
        if len(body) < 2 or k >= len(mech.extra_points):
            continue
        a, b = body[0], body[1]
        e = j0[b] - j0[a]
        L = np.linalg.norm(e)
        if L < 1e-9:
            continue
        u = e / L
        v = np.array([-u[1], u[0]])
        rel = mech.extra_points[k] - j0[a]
        s, t = rel @ u / L, rel @ v / L
        E = positions[:, b] - positions[:, a]
        V = np.stack([-E[:, 1], E[:, 0]], 1)
        paths.append(positions[:, a] + s * E + t * V)
    return paths


def draw_motion(pen, mech: Mechanism, linkage: Linkage, style: FigureStyle, rng, positions: np.ndarray,
                closed: bool) -> None:
    """Coupler curves and ghosted poses from simulated joint positions ``(T, N, 2)``.

    ``closed``: the crank turns fully round, so every path is a closed curve.
    """
    if rng.random() < style.curve_prob:
        width = float(rng.uniform(1.2, 2.2))
        paths = tracer_paths(mech, positions)
        moving = [j for j in range(linkage.num_joints) if j not in linkage.ground]
        picks = list(rng.choice(moving, size=min(len(moving), int(rng.integers(1, 4))), replace=False)) if moving else []
        paths += [positions[:, j] for j in picks]
        for path in paths:
            pen.stroke(np.concatenate([path, path[:1]]) if closed else path, style.curve_colour, width)
    if style.ghosts:
        steps = len(positions)
        for g in range(style.ghosts):
            t = int(rng.integers(1, steps))
            ghost = Linkage(positions[t], linkage.edges, linkage.ground)
            dummy = Mechanism(ghost, mech.family, mech.crank)
            draw_linkage_bodies(pen, dummy, ghost, np.zeros((0, 2)), style, alpha=int(rng.integers(50, 90)))
            for p in positions[t]:
                draw_pin(pen, p, style, colour=(170, 170, 170))


def draw_legend(pen, style: FigureStyle, rng, width: int, height: int) -> None:
    entries = list(rng.choice(["Fixed body", "Moving body", "Crank", "Coupler curve", "Input link", "Trajectory"],
                              size=int(rng.integers(2, 5)), replace=False))
    colours = list(style.palette) or [style.bar_fill, style.ink, style.curve_colour, (200, 60, 60)]
    x = width - rng.uniform(150, 190)
    y = rng.uniform(14, 40)
    size = style.text_size * 0.9
    for k, name in enumerate(entries):
        yy = y + k * size * 1.6
        pen.stroke([(x, yy), (x + 26, yy)], tuple(colours[k % len(colours)]), 6.0)
        pen.text((x + 34 + len(name) * size * 0.28, yy), name, "sans", size, (30, 30, 30))
