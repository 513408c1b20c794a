"""Drawing primitives of the renderer: a supersampled canvas, pens, geometry helpers.

Every figure is drawn at ``scale`` times the output size with PIL's ImageDraw and box-filtered
down, which anti-aliases edges the way a rasterised vector figure or a scan is. Coordinates given
to a :class:`Canvas` are output pixels in the SPEC convention ((0, 0) is the centre of the
top-left output pixel), so labels need no conversion. A :class:`Pen` is the interface the figure
code draws through; the exact pen here draws what it is told, the sketch pen
(:mod:`linknet.data.render.sketch`) draws it as a hand would.
"""

from __future__ import annotations

import importlib.util
import os
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

Colour = tuple[int, int, int] | tuple[int, int, int, int]

# matplotlib ships DejaVu, STIX (Times-like) and Computer Modern faces: textbook typography
# without depending on the fonts of the machine.
FONT_FILES = {
    "sans": "DejaVuSans.ttf",
    "sans_bold": "DejaVuSans-Bold.ttf",
    "sans_oblique": "DejaVuSans-Oblique.ttf",
    "serif": "DejaVuSerif.ttf",
    "serif_bold": "DejaVuSerif-Bold.ttf",
    "serif_italic": "DejaVuSerif-Italic.ttf",
    "times": "STIXGeneral.ttf",
    "times_bold": "STIXGeneralBol.ttf",
    "times_italic": "STIXGeneralItalic.ttf",
    "cm": "cmr10.ttf",
    "cm_italic": "cmmi10.ttf",
    "mono": "DejaVuSansMono.ttf",
}


@lru_cache(maxsize=None)
def font(name: str, size: int) -> ImageFont.FreeTypeFont:
    """A TrueType face of matplotlib's bundled fonts at ``size`` pixels."""
    return ImageFont.truetype(os.path.join(_font_dir(), FONT_FILES[name]), max(int(size), 4))


@lru_cache(maxsize=1)
def _font_dir() -> str:
    # find_spec locates matplotlib's data without importing it (the import costs ~0.4 s)
    spec = importlib.util.find_spec("matplotlib")
    return os.path.join(os.path.dirname(spec.origin), "mpl-data", "fonts", "ttf")


class Canvas:
    """A white RGB image ``scale`` times larger than the output, drawn in output coordinates.

    Args:
        width, height: output size in pixels.
        scale: supersampling factor (2 or 3 anti-alias well).
        background: RGB of the empty canvas.
    """

    def __init__(self, width: int, height: int, scale: int = 2, background: Colour = (255, 255, 255)):
        self.width, self.height, self.scale = int(width), int(height), int(scale)
        self.image = Image.new("RGB", (self.width * self.scale, self.height * self.scale), background)
        # RGBA drawing mode blends colours with an alpha channel: translucent bars and ghosts.
        self.draw = ImageDraw.Draw(self.image, "RGBA")

    def px(self, points) -> list[tuple[float, float]]:
        """Output (SPEC) coordinates -> supersampled pixel-centre coordinates."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2) * self.scale + (self.scale - 1) / 2.0
        return [tuple(q) for q in p]

    def line(self, points, colour: Colour, width: float, round_caps: bool = True) -> None:
        pts = self.px(points)
        if len(pts) < 2:
            return
        w = max(int(round(width * self.scale)), 1)
        self.draw.line(pts, fill=colour, width=w, joint="curve" if len(pts) > 2 else None)
        if round_caps and w > 2:
            r = w / 2.0
            for x, y in (pts[0], pts[-1]):
                self.draw.ellipse([x - r, y - r, x + r, y + r], fill=colour)

    def segments(self, starts, ends, colour: Colour, width: float) -> None:
        """Many straight segments of one colour (hatching, ticks, grids)."""
        w = max(int(round(width * self.scale)), 1)
        for a, b in zip(self.px(starts), self.px(ends)):
            self.draw.line([a, b], fill=colour, width=w)

    def circle(self, centre, radius: float, fill: Colour | None = None, outline: Colour | None = None,
               width: float = 1.0) -> None:
        (x, y), r = self.px([centre])[0], radius * self.scale
        w = max(int(round(width * self.scale)), 1) if outline is not None else 0
        self.draw.ellipse([x - r, y - r, x + r, y + r], fill=fill, outline=outline, width=w)

    def polygon(self, points, fill: Colour | None = None, outline: Colour | None = None,
                width: float = 1.0) -> None:
        pts = self.px(points)
        if len(pts) < 3:
            return
        if fill is not None:
            self.draw.polygon(pts, fill=fill)
        if outline is not None:
            self.line(list(points) + [points[0]], outline, width, round_caps=False)

    def text(self, xy, s: str, face: str, size: float, colour: Colour, anchor: str = "mm",
             angle: float = 0.0) -> None:
        f = font(face, int(round(size * self.scale)))
        (x, y) = self.px([xy])[0]
        if angle == 0.0:
            self.draw.text((x, y), s, font=f, fill=colour, anchor=anchor)
            return
        # Rotated text: draw into a mask, rotate it, paste with the ink colour.
        l, t, r, b = self.draw.textbbox((0, 0), s, font=f, anchor="lt")
        mask = Image.new("L", (r + 4, b + 4), 0)
        ImageDraw.Draw(mask).text((2, 2), s, font=f, fill=255, anchor="lt")
        mask = mask.rotate(angle, resample=Image.BILINEAR, expand=True)
        self.image.paste(colour[:3], (int(x - mask.width / 2), int(y - mask.height / 2)), mask)

    def paste_mask(self, mask: np.ndarray, centre, colour: Colour) -> None:
        """Paste a float mask in [0, 1] (already at supersampled resolution) with ``colour``."""
        m = Image.fromarray((np.clip(mask, 0, 1) * 255).astype(np.uint8), "L")
        (x, y) = self.px([centre])[0]
        self.image.paste(colour[:3], (int(x - m.width / 2), int(y - m.height / 2)), m)

    def finish(self) -> np.ndarray:
        """Box-filter down to the output size: uint8 RGB ``(H, W, 3)``."""
        small = self.image.reduce(self.scale) if self.scale > 1 else self.image  # box filter
        return np.asarray(small)


# --- geometry -------------------------------------------------------------------------------

def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def perp(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def arc_points(centre, radius: float, a0: float, a1: float, step: float = 4.0) -> np.ndarray:
    """Points on a circular arc from angle ``a0`` to ``a1`` (radians, y down), ``(K, 2)``."""
    n = max(int(abs(a1 - a0) * max(radius, 1.0) / step) + 2, 3)
    t = np.linspace(a0, a1, n)
    return np.asarray(centre, dtype=np.float64) + radius * np.stack([np.cos(t), np.sin(t)], axis=1)


def convex_hull(points) -> np.ndarray:
    """Counter-clockwise (in y-down pixels: clockwise on screen) hull by the monotone chain."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points).reshape(-1, 2)})
    if len(pts) <= 2:
        return np.asarray(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-9:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-9:
            upper.pop()
        upper.append(p)
    return np.asarray(lower[:-1] + upper[:-1])


def rounded_outline(points, radius: float, step: float = 3.0) -> np.ndarray:
    """Outline of the convex hull of ``points`` grown by ``radius`` (Minkowski sum with a disc).

    Two points give a capsule (a bar with round ends), one point a circle.
    """
    hull = convex_hull(points)
    if len(hull) == 1:
        return arc_points(hull[0], radius, 0, 2 * np.pi, step)
    if len(hull) == 2:
        hull = np.asarray([hull[0], hull[1]])
    out = []
    n = len(hull)
    for k in range(n):
        prev, cur, nxt = hull[k - 1], hull[k], hull[(k + 1) % n]
        n_in = perp(unit(cur - prev)) if n > 2 else perp(unit(nxt - cur)) * -1
        n_out = perp(unit(nxt - cur))
        a0, a1 = np.arctan2(-n_in[1], -n_in[0]), np.arctan2(-n_out[1], -n_out[0])
        # the hull winds so that -perp points outwards; go the short way round each corner
        while a1 < a0:
            a1 += 2 * np.pi
        if a1 - a0 > np.pi * 1.0001 and n > 2:
            a1 -= 2 * np.pi
        out.append(arc_points(cur, radius, a0, a1, step))
    return np.concatenate(out)


def homography_points(h: np.ndarray, points) -> np.ndarray:
    """Map SPEC pixel coordinates through a 3 x 3 homography of pixel-centre coordinates."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    q = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ np.asarray(h).T
    return q[:, :2] / q[:, 2:3]
