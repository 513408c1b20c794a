"""Figures of a mechanism in the conventions of one :class:`FigureStyle`.

:func:`linknet.data.render.figure.draw_figure` draws, back to front: backdrop (grid, axes), ghosted
poses and traced coupler curves (software figures), the unlabelled partial mechanism, the bodies (binary links as
bars, ternary and larger links as plates), ground symbols, pins and tracer points, then the
annotations a textbook carries (letters, link numbers, dimension lines, angle arcs, omega
arrows, reference lines, a caption). It draws through a pen, so the same conventions serve clean
figures (:class:`ExactPen`) and sketches (:class:`linknet.data.render.sketch.SketchPen`).
"""

from __future__ import annotations

import numpy as np

from linknet.data.render.primitives import Canvas, arc_points, perp, rounded_outline, unit
from linknet.data.render.styles import FigureStyle
from linknet.mechanics.generator import Mechanism
from linknet.mechanics.linkage import Linkage

WHITE = (255, 255, 255)


class ExactPen:
    """Draws exactly what it is told on a :class:`Canvas` (printed and software figures)."""

    def __init__(self, canvas: Canvas, rng: np.random.Generator):
        self.canvas, self.rng = canvas, rng

    def stroke(self, points, colour, width: float) -> None:
        self.canvas.line(points, colour, width)

    def closed(self, points, colour, width: float) -> None:
        pts = np.asarray(points)
        self.canvas.line(np.concatenate([pts, pts[:1]]), colour, width, round_caps=False)

    def fill(self, points, colour, hatch_colour=None) -> None:
        self.canvas.polygon(points, fill=colour)

    def circle(self, centre, radius: float, colour, width: float) -> None:
        self.canvas.circle(centre, radius, outline=colour, width=width)

    def disc(self, centre, radius: float, colour) -> None:
        self.canvas.circle(centre, radius, fill=colour)

    def text(self, xy, s: str, face: str, size: float, colour) -> None:
        self.canvas.text(xy, s, face, size, colour)

    def segments(self, starts, ends, colour, width: float) -> None:
        self.canvas.segments(starts, ends, colour, width)


def dashed(pen, p, q, colour, width: float, dash: float, gap: float) -> None:
    p, q = np.asarray(p, float), np.asarray(q, float)
    length = float(np.linalg.norm(q - p))
    if length < 1e-6:
        return
    d = (q - p) / length
    t = np.arange(0.0, length, dash + gap)
    starts = p + d * t[:, None]
    ends = p + d * np.minimum(t + dash, length)[:, None]
    pen.segments(starts, ends, colour, width)


def arrowhead(pen, tip, direction, size: float, colour, filled: bool = True, width: float = 1.5) -> None:
    d = unit(direction)
    n = perp(d)
    tip = np.asarray(tip, float)
    base = tip - d * size
    pts = np.array([tip, base + n * size * 0.38, base - n * size * 0.38])
    if filled:
        pen.fill(pts, colour)
    else:
        pen.stroke([pts[1], tip, pts[2]], colour, width)


# --- naming ---------------------------------------------------------------------------------

def joint_names(linkage: Linkage, scheme: str | None, rng: np.random.Generator) -> list[str]:
    n = linkage.num_joints
    if scheme is None:
        return [""] * n
    if scheme == "P_numbers":
        return [f"P{k}" for k in range(n)]
    if scheme == "numbers":
        start = int(rng.integers(0, 2))
        return [str(k + start) for k in range(n)]
    letters = [chr(ord("A") + k) for k in range(26) if chr(ord("A") + k) not in "IO"]
    names, m, g = [], 0, 0
    ground = set(linkage.ground)
    for k in range(n):
        if scheme == "O_numbers" and k in ground:
            names.append(f"O{2 + 2 * g}" if g < 4 else f"O{g}")
            g += 1
        else:
            names.append(letters[m % len(letters)])
            m += 1
    return names


# --- parts ----------------------------------------------------------------------------------

def body_colour(style: FigureStyle, index: int):
    if style.palette:
        return tuple(style.palette[index % len(style.palette)])
    return style.ink


def with_alpha(colour, alpha: int):
    return tuple(colour[:3]) + ((int(alpha),) if alpha < 255 else ())


def draw_bar(pen, p, q, style: FigureStyle, colour, alpha: int = 255) -> None:
    p, q = np.asarray(p, float), np.asarray(q, float)
    if style.bar in ("line", "vector"):
        if style.bar == "vector":
            d = unit(q - p)
            gap = max(style.pin_radius, 1.0)
            pen.stroke([p + d * gap * 0.3, q - d * gap], with_alpha(colour, alpha), style.bar_width)
            arrowhead(pen, q, q - p, 4 * style.bar_width + 6, with_alpha(colour, alpha))
        else:
            pen.stroke([p, q], with_alpha(colour, alpha), style.bar_width)
        return
    if style.bar == "double":  # two parallel strokes bar_width apart (diagram editors' double lines)
        side = perp(unit(q - p)) * style.bar_width / 2
        for sign in (1.0, -1.0):
            pen.stroke([p + sign * side, q + sign * side], with_alpha(colour, alpha), style.line_width)
        return
    outline = rounded_outline(np.array([p, q]), style.bar_width / 2)
    if style.bar == "filled":
        fill = style.bar_fill if not style.palette else colour
        pen.fill(outline, with_alpha(fill, min(alpha, style.bar_alpha)))
        pen.closed(outline, with_alpha(style.ink, alpha), style.line_width)
    else:  # outlined capsule
        pen.fill(outline, with_alpha(WHITE, alpha))
        pen.closed(outline, with_alpha(colour, alpha), style.line_width)


def draw_plate(pen, points, style: FigureStyle, colour, alpha: int = 255) -> None:
    pts = np.asarray(points, float)
    if style.plate == "sticks" or (style.bar in ("line", "vector") and style.plate != "filled"
                                  and style.plate != "hatched" and style.plate != "outlined"):
        for a in range(len(pts)):
            for b in range(a + 1, len(pts)):
                draw_bar(pen, pts[a], pts[b], style, colour, alpha)
        return
    radius = style.corner_radius if style.bar in ("line", "vector") else max(style.bar_width / 2, style.corner_radius)
    outline = rounded_outline(pts, radius)
    if style.plate == "filled":
        fill = style.plate_fill
        pen.fill(outline, with_alpha(fill, min(alpha, style.plate_alpha)))
    elif style.plate == "hatched":
        pen.fill(outline, with_alpha(WHITE, alpha))
        hatch_polygon(pen, outline, with_alpha(colour, alpha), max(style.line_width * 0.7, 1.0),
                      spacing=float(pen.rng.uniform(7, 12)), angle=float(pen.rng.uniform(0.6, 1.2)))
    else:
        pen.fill(outline, with_alpha(WHITE, alpha))
    pen.closed(outline, with_alpha(colour if style.plate != "filled" or not style.palette else style.ink, alpha),
               max(style.line_width, 1.2) if style.bar not in ("line", "vector") else style.bar_width)


def hatch_polygon(pen, outline: np.ndarray, colour, width: float, spacing: float, angle: float) -> None:
    """Parallel hatching clipped to a convex outline."""
    d = np.array([np.cos(angle), np.sin(angle)])
    n = perp(d)
    proj = outline @ n
    starts, ends = [], []
    for c in np.arange(proj.min() + spacing / 2, proj.max(), spacing):
        # intersect the line {x : x.n = c} with the polygon's edges
        hits = []
        for k in range(len(outline)):
            a, b = outline[k], outline[(k + 1) % len(outline)]
            pa, pb = a @ n - c, b @ n - c
            if pa * pb < 0:
                hits.append(a + (b - a) * (pa / (pa - pb)))
        if len(hits) >= 2:
            hits = sorted(hits, key=lambda h: h @ d)
            starts.append(hits[0])
            ends.append(hits[-1])
    if starts:
        pen.segments(np.array(starts), np.array(ends), colour, width)


def draw_pin(pen, c, style: FigureStyle, colour=None, radius: float | None = None) -> None:
    colour = style.ink if colour is None else colour
    r = style.pin_radius if radius is None else radius
    w = max(style.line_width, 1.0)
    if style.pin == "none":
        # bare junction: the bars meet there; a dot of the bar's width closes the corner
        pen.disc(c, max(style.bar_width * 0.6, 1.5), colour)
        return
    if style.pin == "dot":
        pen.disc(c, r, colour)
        return
    pen.disc(c, r, style.pin_fill)
    pen.circle(c, r, colour, w)
    if style.pin == "lettered":  # a disc with a letter inside, the letter of no label
        pen.text(c, chr(ord("A") + int(pen.rng.integers(26))), style.face, r * 1.2, colour)
    elif style.pin == "ring_dot":
        pen.disc(c, max(r * 0.3, 1.3), colour)
    elif style.pin == "double_ring":
        pen.circle(c, r * 0.55, colour, w)


def ground_direction(linkage: Linkage, g: int) -> np.ndarray:
    """Where a ground symbol goes: down unless a link leaves the pivot downwards."""
    p = linkage.joints[g]
    dirs = [unit(linkage.joints[j if i == g else i] - p) for i, j in linkage.edges if g in (i, j)]
    cands = [np.array([0.0, 1.0]), np.array([-0.7071, 0.7071]), np.array([0.7071, 0.7071]),
             np.array([1.0, 0.0]), np.array([-1.0, 0.0]), np.array([0.0, -1.0])]
    for c, room in zip(cands, (0.85, 0.6, 0.6, 0.5, 0.5, 0.5)):
        if all(float(c @ d) < room for d in dirs):
            return c
    return min(cands, key=lambda c: max(float(c @ d) for d in dirs))


def draw_ground(pen, c, down, style: FigureStyle) -> None:
    if style.ground == "none":
        return
    c, down = np.asarray(c, float), unit(down)
    side = perp(down)
    s, r = style.ground_size, style.pin_radius
    ink = style.ground_colour or style.ink
    w = max(style.line_width, 1.0)
    hatch_w = max(w * 0.7, 0.9)
    rng = pen.rng

    def hatch(base_c, half):
        k = int(max(4, 2 * half / 5.5))
        t = np.linspace(-half, half, k)
        a = base_c + side * t[:, None]
        b = a + down * 0.45 * s - side * 0.35 * s
        pen.segments(a, b, ink, hatch_w)

    if style.ground == "hatched_base":
        base = c + down * (r + 2)
        pen.stroke([base - side * s * 0.8, base + side * s * 0.8], ink, w)
        hatch(base, s * 0.75)
        pen.stroke([c + down * r * 0.9, base], ink, w)
    elif style.ground in ("triangle", "small_triangle"):
        h = s * 0.9
        tri = np.array([c, c + down * h - side * h * 0.6, c + down * h + side * h * 0.6])
        if style.ground == "small_triangle":
            pen.closed(tri, ink, w)
            return
        pen.fill(tri, WHITE)
        pen.closed(tri, ink, w)
        base = c + down * h
        pen.stroke([base - side * h, base + side * h], ink, w)
        hatch(base, h * 0.9)
    elif style.ground == "block":
        top, h = c + down * (r + 1), s * 0.45
        box = np.array([top - side * s * 0.6, top + side * s * 0.6, top + side * s * 0.6 + down * h,
                        top - side * s * 0.6 + down * h])
        pen.fill(box, (235, 235, 235) if rng.random() < 0.5 else WHITE)
        pen.closed(box, ink, w)
        base = top + down * h
        pen.stroke([base - side * s, base + side * s], ink, w)
        hatch(base, s * 0.9)
    elif style.ground == "bearing":
        rr = max(r * 1.9, s * 0.5)
        base = c + down * rr * 0.75
        a0 = np.arctan2(-down[1], -down[0])
        arch = arc_points(c, rr, a0 - np.pi / 2, a0 + np.pi / 2)
        pts = np.concatenate([[base + side * rr * (1 if side @ (arch[0] - c) > 0 else -1)], arch,
                              [base + side * rr * (1 if side @ (arch[-1] - c) > 0 else -1)]])
        pen.fill(pts, WHITE)
        pen.stroke(pts, ink, w)
        pen.stroke([base - side * s * 1.1, base + side * s * 1.1], ink, w)
        hatch(base, s)


# --- annotations ----------------------------------------------------------------------------

def label_directions(linkage: Linkage, k: int) -> list[np.ndarray]:
    """Directions to write joint ``k``'s letter, best first: the middles of the widest angular
    gaps between its links (and its ground symbol), so a letter sits in free space."""
    p = linkage.joints[k]
    dirs = [unit(linkage.joints[j if i == k else i] - p) for i, j in linkage.edges if k in (i, j)]
    if k in linkage.ground:
        dirs.append(ground_direction(linkage, k))
    if not dirs:
        return [np.array([0.7071, -0.7071])]
    a = np.sort(np.arctan2([d[1] for d in dirs], [d[0] for d in dirs]))
    gaps = np.diff(np.concatenate([a, [a[0] + 2 * np.pi]]))
    order = np.argsort(-gaps)
    out = []
    for g in order:
        for frac in (0.5, 0.3, 0.7):
            m = a[g] + gaps[g] * frac
            out.append(np.array([np.cos(m), np.sin(m)]))
    return out


def clear_of(points: np.ndarray, xy, radius: float) -> bool:
    return bool(np.all(np.linalg.norm(points - np.asarray(xy), axis=1) > radius))


def draw_letters(pen, linkage: Linkage, extra: np.ndarray, style: FigureStyle, rng) -> None:
    names = joint_names(linkage, style.letters, rng)
    if style.letters is None:
        return
    allpts = np.concatenate([linkage.joints, extra]) if len(extra) else linkage.joints
    size = style.text_size
    for k, name in enumerate(names):
        dist = style.pin_radius + size * (0.75 + 0.35 * (k in linkage.ground)) + 3
        for d in label_directions(linkage, k):
            xy = linkage.joints[k] + d * dist * (1.0 + 0.25 * abs(d[0]) * (len(name) > 1))
            if clear_of(allpts, xy, size * 0.7 + style.pin_radius):
                pen.text(xy, name, style.face, size, style.text_colour)
                break
    letters = "PQRSTUVW"
    for m, p in enumerate(extra):
        xy = p + np.array([1.0, -1.0]) * (style.pin_radius + size * 0.6)
        if style.letters is not None and clear_of(linkage.joints, xy, size * 0.7):
            pen.text(xy, letters[m % len(letters)], style.face, size, style.text_colour)


def draw_link_lengths(pen, linkage: Linkage, style: FigureStyle, rng) -> None:
    """Each link's length printed beside its middle, in the link's colour."""
    unit_px = rng.uniform(3.0, 12.0)
    for b, (i, j) in enumerate(linkage.edges):
        p, q = linkage.joints[i], linkage.joints[j]
        mid = (p + q) / 2 + perp(unit(q - p)) * style.text_size * 0.8 * rng.choice([-1, 1])
        if clear_of(linkage.joints, mid, style.text_size + style.pin_radius):
            colour = body_colour(style, next((k for k, body in enumerate(linkage.bodies) if i in body and j in body), 0))
            pen.text(mid, f"{np.linalg.norm(q - p) / unit_px:.1f}", style.face, style.text_size * 0.75, colour)


def draw_link_numbers(pen, linkage: Linkage, style: FigureStyle, rng) -> None:
    """Link numbers (the frame is 1), sometimes circled, sometimes as a call-out: a circled
    label off to the side with a leader line to its link."""
    callout = rng.random() < 0.35
    for b, body in enumerate(linkage.bodies):
        pts = linkage.joints[list(body)]
        anchor = mid = pts.mean(axis=0)
        if len(body) == 2:
            n = perp(unit(pts[1] - pts[0])) * rng.choice([-1, 1])
            mid = mid + n * (style.bar_width / 2 + style.text_size * (0.8 + 1.6 * callout))
        if clear_of(linkage.joints, mid, style.text_size + style.pin_radius):
            pen.text(mid, str(b + 2), style.face, style.text_size * 0.85, style.text_colour)
            if callout or rng.random() < 0.4:
                r = style.text_size * 0.7
                pen.circle(mid, r, style.text_colour, max(style.line_width * 0.6, 1.0))
                if callout and len(body) == 2:
                    pen.stroke([mid + unit(anchor - mid) * r, anchor + unit(mid - anchor) * style.bar_width],
                               style.text_colour, max(style.line_width * 0.6, 1.0))


def draw_dimension(pen, p, q, offset: float, text: str, style: FigureStyle) -> None:
    p, q = np.asarray(p, float), np.asarray(q, float)
    n = perp(unit(q - p)) * offset
    a, b = p + n, q + n
    w = max(style.line_width * 0.55, 0.8)
    ink = style.text_colour
    pen.stroke([p + n * 0.25, a + unit(n) * 5], ink, w)
    pen.stroke([q + n * 0.25, b + unit(n) * 5], ink, w)
    pen.stroke([a, b], ink, w)
    arrowhead(pen, a, a - b, 9, ink)
    arrowhead(pen, b, b - a, 9, ink)
    pen.text((a + b) / 2 + unit(n) * style.text_size * 0.6, text, style.face, style.text_size * 0.8, ink)


def draw_angle(pen, c, crank_end, style: FigureStyle, rng, name: str) -> None:
    c = np.asarray(c, float)
    v = np.asarray(crank_end, float) - c
    length = float(np.linalg.norm(v))
    ink = style.text_colour
    w = max(style.line_width * 0.6, 0.8)
    ref = c + np.array([length * rng.uniform(0.7, 1.1), 0.0])
    dashed(pen, c, ref, ink, w, 7, 4)
    a1 = np.arctan2(v[1], v[0])
    r = length * rng.uniform(0.3, 0.5)
    arc = arc_points(c, r, 0.0, a1)
    pen.stroke(arc, ink, w)
    arrowhead(pen, arc[-1], arc[-1] - arc[-3], 8, ink)
    mid = arc[len(arc) // 2]
    pen.text(c + unit(mid - c) * (r + style.text_size * 0.7), name, style.face, style.text_size * 0.85, ink)


def draw_omega(pen, c, style: FigureStyle, rng, name: str) -> None:
    c = np.asarray(c, float)
    r = style.pin_radius + rng.uniform(12, 24)
    a0 = rng.uniform(0, 2 * np.pi)
    span = rng.uniform(1.2, 1.7) * np.pi * rng.choice([-1, 1])
    arc = arc_points(c, r, a0, a0 + span)
    ink = tuple(int(v) for v in rng.choice([style.text_colour, (190, 50, 30)])) if style.kind == "textbook" else style.text_colour
    w = max(style.line_width * 0.8, 1.0)
    pen.stroke(arc, ink, w)
    arrowhead(pen, arc[-1], arc[-1] - arc[-3], 10, ink)
    pen.text(c + unit(arc[0] - c) * (r + style.text_size * 0.8), name, style.face, style.text_size * 0.85, ink)


def draw_caption(pen, style: FigureStyle, rng, width: int, height: int, family: str,
                 joints: np.ndarray) -> None:
    """A figure caption below the drawing, or a title above it, where the mechanism leaves room."""
    room_top = joints[:, 1].min() > style.text_size * 2.6 + 10
    room_bottom = joints[:, 1].max() < height - style.text_size * 1.5 - 30
    kinds = {"fourbar": "Four-bar linkage", "watt": "Watt six-bar linkage", "stephenson": "Stephenson six-bar linkage",
             "jansen": "Jansen linkage", "klann": "Klann linkage", "eight": "Eight-bar linkage"}
    title = next((v for k, v in kinds.items() if family.startswith(k)), "Planar linkage")
    words = ["in the position shown", "with crank 2 driving", "kinematic diagram", "(schematic)", ""]
    text = f"Fig. {int(rng.integers(1, 12))}.{int(rng.integers(1, 40))}  {title} {rng.choice(words)}".strip()
    if not (room_top or room_bottom):
        return
    if room_top and (rng.random() < 0.3 or not room_bottom):
        pen.text((width / 2 + rng.uniform(-40, 40), rng.uniform(18, 30)), f"Analysis of the {title}", style.face,
                 style.text_size * 1.2, style.text_colour)
        return
    y = height - rng.uniform(14, 24)
    pen.text((width / 2 + rng.uniform(-60, 60), y), text, style.face, style.text_size * 0.8, style.text_colour)


def draw_ref_lines(pen, linkage: Linkage, style: FigureStyle, rng) -> None:
    ink = style.text_colour
    w = max(style.line_width * 0.5, 0.8)
    for p in linkage.joints:
        if rng.random() < 0.6:
            a = p - np.array([rng.uniform(30, 90), 0.0])
            b = p + np.array([rng.uniform(60, 130), 0.0])
            dashed(pen, a, b, ink, w, 3, 3)
            arrowhead(pen, b, b - a, 8, ink, filled=False, width=w)


def draw_loop_arrows(pen, linkage: Linkage, style: FigureStyle, rng) -> None:
    n = int(rng.integers(1, 4))
    lo, hi = linkage.joints.min(axis=0), linkage.joints.max(axis=0)
    for _ in range(n):
        c = rng.uniform(lo, hi)
        if not clear_of(linkage.joints, c, 45):
            continue
        r = rng.uniform(14, 22)
        a0 = rng.uniform(0, 2 * np.pi)
        arc = arc_points(c, r, a0, a0 + 1.6 * np.pi * rng.choice([-1, 1]))
        pen.stroke(arc, style.ink, max(style.line_width * 0.7, 1.0))
        arrowhead(pen, arc[-1], arc[-1] - arc[-3], 8, style.ink)


def draw_axes_arrows(pen, origin, style: FigureStyle, rng) -> None:
    origin = np.asarray(origin, float)
    L = rng.uniform(50, 110)
    w = max(style.line_width * 0.7, 1.0)
    ink = style.text_colour
    for d, name in ((np.array([1.0, 0.0]), "x"), (np.array([0.0, -1.0]), "y")):
        end = origin + d * L
        pen.stroke([origin, end], ink, w)
        arrowhead(pen, end, d, 10, ink)
        pen.text(end + d * 12 + perp(d) * 8, name, style.face, style.text_size * 0.8, ink)


# --- the whole figure -----------------------------------------------------------------------

def body_points(mech: Mechanism, linkage: Linkage, extra: np.ndarray) -> list[tuple[tuple[int, ...], np.ndarray]]:
    """Each body's joints plus the tracer points rigidly attached to it."""
    out = []
    for body in linkage.bodies:
        pts = [linkage.joints[list(body)]]
        for k, eb in enumerate(mech.extra_bodies):
            if len(extra) > k and set(eb) == set(body):
                pts.append(extra[k:k + 1])
        out.append((body, np.concatenate(pts)))
    # tracers on a body the clique list does not name exactly (subset of a larger clique)
    for k, eb in enumerate(mech.extra_bodies):
        if len(extra) > k and not any(set(eb) == set(b) for b, _ in out):
            host = next((i for i, (b, _) in enumerate(out) if set(eb) <= set(b)), None)
            if host is not None:
                out[host] = (out[host][0], np.concatenate([out[host][1], extra[k:k + 1]]))
    return out


def draw_crank_disc(pen, linkage: Linkage, crank: tuple[int, int], style: FigureStyle, rng) -> bool:
    """The crank as a disc about its ground pivot with lightening holes (plotting tools draw
    wheels so); the holes are pin-like circles that are not joints. False where it does not fit."""
    g, m = crank
    c = linkage.joints[g]
    radius = float(np.linalg.norm(linkage.joints[m] - c)) + style.pin_radius * 2.5
    others = [k for k in range(linkage.num_joints) if k not in (g, m)]
    if others and np.min(np.linalg.norm(linkage.joints[others] - c, axis=1)) < radius + style.pin_radius * 2:
        return False
    pen.fill(rounded_outline(c[None], radius), with_alpha(style.bar_fill, style.bar_alpha))
    pen.circle(c, radius, style.ink, style.line_width)
    a_m = np.arctan2(*(linkage.joints[m] - c)[::-1])
    n = int(rng.integers(3, 5))
    hole = radius * rng.uniform(0.18, 0.24)
    for k in range(n):
        a = a_m + (k + 0.5) * 2 * np.pi / n
        h = c + 0.55 * radius * np.array([np.cos(a), np.sin(a)])
        if clear_of(linkage.joints, h, hole + style.pin_radius + 4):
            pen.disc(h, hole, WHITE)
            pen.circle(h, hole, style.ink, style.line_width)
    return True


def draw_pin_arrows(pen, linkage: Linkage, style: FigureStyle, rng) -> None:
    """Small rotation arrows hugging some pins, as design sketches mark revolute pairs."""
    for p in linkage.joints:
        if rng.random() < 0.6:
            r = style.pin_radius + rng.uniform(4, 8)
            a0 = rng.uniform(0, 2 * np.pi)
            arc = arc_points(p, r, a0, a0 + rng.uniform(1.0, 1.6) * np.pi, step=2.0)
            pen.stroke(arc, style.ink, max(style.line_width * 0.8, 1.0))
            arrowhead(pen, arc[-1], arc[-1] - arc[-2], 7, style.ink, filled=False, width=style.line_width * 0.8)


def draw_linkage_bodies(pen, mech: Mechanism, linkage: Linkage, extra: np.ndarray, style: FigureStyle,
                        alpha: int = 255, skip: tuple[int, ...] = ()) -> None:
    """Every body of ``linkage`` (with its tracer points), plates under bars; ``skip``: a body
    (as a sorted joint tuple) drawn otherwise."""
    parts = body_points(mech, linkage, extra)
    # plates first so bars (drawn later) lie on top of them, as in printed figures
    order = sorted((i for i in range(len(parts)) if tuple(parts[i][0]) != tuple(skip)),
                   key=lambda i: -len(parts[i][1]))
    for i in order:
        body, pts = parts[i]
        colour = body_colour(style, i)
        if len(pts) == 2:
            draw_bar(pen, pts[0], pts[1], style, colour, alpha)
        else:
            draw_plate(pen, pts, style, colour, alpha)


def frame_link(linkage: Linkage, style: FigureStyle, rng) -> tuple[int, int] | None:
    """Two ground pivots to join by a drawn frame link, or None: the pair must not share a
    neighbour (that would merge bodies) and its line must pass clear of every other joint."""
    if len(linkage.ground) < 2 or rng.random() >= style.frame_link_prob:
        return None
    g = list(linkage.ground)
    pairs = [(a, b) for i, a in enumerate(g) for b in g[i + 1:] if (a, b) not in linkage.edges]
    rng.shuffle(pairs)
    graph = linkage.graph()
    for a, b in pairs:
        if set(graph[a]) & set(graph[b]):
            continue
        p, q = linkage.joints[a], linkage.joints[b]
        others = np.delete(linkage.joints, [a, b], axis=0)
        t = np.clip((others - p) @ (q - p) / max(float((q - p) @ (q - p)), 1e-9), 0, 1)
        if len(others) == 0 or np.min(np.linalg.norm(p + t[:, None] * (q - p) - others, axis=1)) > style.pin_radius + 12:
            return (a, b)
    return None


def draw_frame_link(pen, p, q, style: FigureStyle, rng) -> None:
    """The frame drawn between two ground pivots: dashed or solid, as books and students do."""
    w = max(style.line_width, 1.2)
    if rng.random() < style.frame_dash_prob:
        dashed(pen, p, q, style.ink, w, float(rng.uniform(6, 14)), float(rng.uniform(4, 8)))
    else:
        pen.stroke([p, q], style.ink, w)
