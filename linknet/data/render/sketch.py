"""Hand-drawn strokes: the pen of a sketcher, and the sketch's paper marks.

A :class:`SketchPen` takes the same calls as the exact pen of printed figures and draws them as
a hand does: strokes wander slowly and tremble, bow, overshoot their ends, sometimes break and
are sometimes traced twice; a pencil's darkness and width follow the pressure; circles are
closed loops that overlap themselves, open loops or spirals; letters are distorted glyphs with
the sketcher's slant. Plates are outlined or hatched rather than filled. The parameters of the
hand (:class:`~linknet.data.render.styles.SketchHand`) are fixed per sketcher, so each sketcher has
one recognisable style, as the 25 students of MECHS250 do.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage

from linknet.data.render.primitives import Canvas, font, unit
from linknet.data.render.styles import SketchHand

WHITE = (255, 255, 255)


def _smooth_noise(rng: np.random.Generator, n: int, cycles: float) -> np.ndarray:
    """A smooth random signal of ``n`` samples with about ``cycles`` wiggles, in about [-1, 1]."""
    t = np.linspace(0.0, 1.0, n)
    out = np.zeros(n)
    for k in range(1, 4):
        f = cycles * k * rng.uniform(0.6, 1.4)
        out += np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi)) / k
    return out / 1.6


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """A polyline resampled at about ``spacing`` px along its length."""
    pts = np.asarray(points, float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    if total < 1e-9:
        return pts[:1].repeat(2, axis=0)
    n = max(int(total / spacing) + 1, 2)
    t = np.linspace(0.0, total, n)
    return np.stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])], axis=1)


class SketchPen:
    """Draws the figure's elements as one sketcher's hand would, on a :class:`Canvas`."""

    def __init__(self, canvas: Canvas, rng: np.random.Generator, hand: SketchHand, ink):
        self.canvas, self.rng, self.hand, self.ink = canvas, rng, hand, tuple(ink)

    # -- strokes --
    def _wander(self, pts: np.ndarray, closed: bool = False) -> np.ndarray:
        h, rng = self.hand, self.rng
        pts = resample(pts, 3.0)
        n = len(pts)
        if n < 3:
            return pts
        d = np.gradient(pts, axis=0)
        normal = unit(np.stack([-d[:, 1], d[:, 0]], axis=1))
        length = float(np.linalg.norm(pts[-1] - pts[0])) if not closed else n * 3.0
        cycles = max(length / 120.0, 0.5)
        off = h.wobble * _smooth_noise(rng, n, cycles) + h.jitter * ndimage.gaussian_filter1d(
            rng.standard_normal(n), 1.5) * 1.5
        if not closed:
            off += h.bow * length * np.sin(np.pi * np.linspace(0, 1, n)) * rng.choice([-1, 1]) * rng.uniform(0.3, 1.0)
        return pts + normal * off[:, None]

    def _ink_stroke(self, pts: np.ndarray, colour, width: float) -> None:
        """Lay ink along ``pts`` with the pressure varying: darker and wider where pressed."""
        h, rng = self.hand, self.rng
        n = len(pts)
        if n < 2:
            return
        press = 1.0 - h.pressure * 0.55 * (0.5 + 0.5 * _smooth_noise(rng, n, rng.uniform(0.5, 2.0)))
        # pressure fades in and out at the ends of a stroke
        ramp = np.minimum(1.0, np.minimum(np.arange(n), np.arange(n)[::-1]) / 3.0 + 0.6)
        press = np.clip(press * ramp, 0.25, 1.0)
        c = np.asarray(colour[:3], float)
        chunk = 4
        for k in range(0, n - 1, chunk):
            p = float(press[k])
            col = tuple(int(v) for v in (255 - (255 - c) * p))
            self.canvas.line(pts[k:k + chunk + 1], col, max(width * (0.6 + 0.4 * p), 0.8))

    def stroke(self, points, colour, width: float) -> None:
        h, rng = self.hand, self.rng
        pts = np.asarray(points, float)
        if len(pts) == 2 and h.overshoot > 0:
            d = unit(pts[1] - pts[0])
            pts = np.array([pts[0] - d * rng.uniform(0, h.overshoot), pts[1] + d * rng.uniform(0, h.overshoot)])
        path = self._wander(pts)
        if len(path) > 12 and rng.random() < h.gap_prob:
            cut = int(rng.integers(len(path) // 4, 3 * len(path) // 4))
            gap = int(rng.integers(1, 3))
            self._ink_stroke(path[:cut], colour, width)
            self._ink_stroke(path[cut + gap:], colour, width)
        else:
            self._ink_stroke(path, colour, width)
        if rng.random() < h.retrace_prob:
            again = self._wander(pts) + rng.normal(0, 0.8, 2)
            self._ink_stroke(again, colour, width * 0.8)

    def closed(self, points, colour, width: float) -> None:
        pts = np.asarray(points, float)
        over = max(int(len(pts) * self.rng.uniform(0.0, 0.15)), 1)
        self.stroke(np.concatenate([pts, pts[:over + 1]]), colour, width)

    def segments(self, starts, ends, colour, width: float) -> None:
        for a, b in zip(np.asarray(starts), np.asarray(ends)):
            self.stroke(np.array([a, b]), colour, width)

    def fill(self, points, colour, hatch_colour=None) -> None:
        pts = np.asarray(points, float)
        if tuple(colour[:3]) == WHITE:
            return  # nobody paints paper white by hand
        x, y = pts[:, 0], pts[:, 1]
        area = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
        if area < 600:  # arrowheads and small marks are filled in
            self.canvas.polygon(pts + self.rng.normal(0, 0.6, pts.shape), fill=tuple(colour[:3]))

    def circle(self, centre, radius: float, colour, width: float) -> None:
        h, rng = self.hand, self.rng
        c = np.asarray(centre, float)
        a0 = rng.uniform(0, 2 * np.pi)
        if h.circle == "spiral":
            turns = rng.uniform(1.5, 2.3)
            r = radius * np.linspace(rng.uniform(0.7, 0.9), rng.uniform(1.05, 1.2), 40)
        elif h.circle == "open":
            turns = 1.0 - rng.uniform(0.08, 0.2)
            r = np.full(40, radius)
        else:
            turns = 1.0 + rng.uniform(0.05, 0.25)
            r = np.full(40, radius)
        n = max(int(turns * 2 * np.pi * radius / 2.0), 16)
        t = np.linspace(a0, a0 + turns * 2 * np.pi * rng.choice([-1, 1]), n)
        rr = np.interp(np.linspace(0, 1, n), np.linspace(0, 1, len(r)), r)
        rr = rr * (1 + 0.08 * _smooth_noise(rng, n, turns * 2) * min(h.wobble, 2.0))
        ecc = 1 + rng.uniform(-0.12, 0.12)
        pts = c + np.stack([rr * np.cos(t) * ecc, rr * np.sin(t) / ecc], axis=1)
        self._ink_stroke(pts, colour, width)
        if h.circle == "double":
            pts2 = c + rng.normal(0, 0.8, 2) + np.stack([rr * 1.05 * np.cos(t + 0.5), rr * 1.05 * np.sin(t + 0.5)], 1)
            self._ink_stroke(pts2, colour, width * 0.8)

    def disc(self, centre, radius: float, colour) -> None:
        if tuple(colour[:3]) == WHITE:
            return
        c = np.asarray(centre, float) + self.rng.normal(0, 0.5, 2)
        r = radius * self.rng.uniform(0.8, 1.1)
        self.canvas.circle(c, r, fill=tuple(colour[:3]))
        # a dot drawn by hand is a small scribble: its edge is ragged
        t = np.linspace(0, 4 * np.pi, 30)
        pts = c + np.stack([np.cos(t), np.sin(t)], 1) * (r * np.linspace(0.3, 1.0, 30))[:, None]
        self.canvas.line(pts, tuple(colour[:3]), max(r * 0.5, 1.0))

    # -- handwriting --
    def text(self, xy, s: str, face: str, size: float, colour) -> None:
        h, rng = self.hand, self.rng
        scale = self.canvas.scale
        f = font("sans", int(size * scale * rng.uniform(0.9, 1.1)))
        l, t, r, b = f.getbbox(s, anchor="lt")
        pad = int(size * scale * 0.5)
        w, hh = r - l + 2 * pad, b - t + 2 * pad
        mask = Image.new("L", (w, hh), 0)
        ImageDraw.Draw(mask).text((pad - l, pad - t), s, font=f, fill=255, anchor="lt")
        m = np.asarray(mask, np.float32) / 255.0
        yy, xx = np.mgrid[0:hh, 0:w].astype(np.float32)
        amp = h.letter_wobble * scale
        # slant and a smooth random displacement: letters of one hand look alike but never equal
        dx = h.slant * (yy - hh / 2) + amp * ndimage.zoom(rng.standard_normal((3, 3)), (hh / 3, w / 3), order=1)[:hh, :w]
        dy = amp * ndimage.zoom(rng.standard_normal((3, 3)), (hh / 3, w / 3), order=1)[:hh, :w]
        warped = ndimage.map_coordinates(m, [yy + dy, xx + dx], order=1, mode="constant")
        self.canvas.paste_mask(warped, xy, colour)


def erased_marks(pen: SketchPen, linkage_points: np.ndarray, rng: np.random.Generator, count: int, width: float) -> None:
    """Faint strokes of an earlier, rubbed-out attempt near the mechanism."""
    lo, hi = linkage_points.min(axis=0) - 40, linkage_points.max(axis=0) + 40
    for _ in range(count):
        a = rng.uniform(lo, hi)
        b = a + rng.normal(0, 80, 2)
        g = int(rng.integers(205, 232))
        pen._ink_stroke(pen._wander(np.array([a, b])), (g, g, g), width * rng.uniform(1.5, 3.0))


def scribbles(pen: SketchPen, linkage_points: np.ndarray, rng: np.random.Generator, count: int, size: float) -> None:
    """Side notes of a sketch: short words, symbols and arrows away from the joints."""
    words = ["l1", "l2", "r", "θ", "ω", "x", "y", "AB", "in", "cm", "?", "link", "fixed", "=", "θ2", "30°"]
    lo, hi = linkage_points.min(axis=0) - 60, linkage_points.max(axis=0) + 60
    for _ in range(count):
        xy = rng.uniform(lo, hi)
        if np.min(np.linalg.norm(linkage_points - xy, axis=1)) < size * 1.6:
            continue
        if rng.random() < 0.7:
            pen.text(xy, str(rng.choice(words)), "sans", size * rng.uniform(0.6, 1.0), pen.ink)
        else:
            d = unit(rng.normal(0, 1, 2))
            pen.stroke(np.array([xy, xy + d * rng.uniform(25, 60)]), pen.ink, 1.5)
