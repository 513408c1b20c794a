"""The renderer of the data engine: a mechanism drawn as a textbook figure, a program's
screenshot or a hand sketch, with labels that stay exact.

``render(mechanism, style, rng)`` draws the mechanism (and its unlabelled partial neighbour),
composites the ink onto paper, then applies the style's scan or photo artefacts. A geometric warp
(scan skew, phone perspective) is applied to the labels through the same homography, so the
returned joints and tracer points are where the pins are in the returned image.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from linknet.data.render import effects
from linknet.data.render.figure import draw_figure
from linknet.data.render.primitives import Canvas, homography_points
from linknet.data.render.sketch import SketchPen, erased_marks, scribbles
from linknet.data.render.software import draw_grid
from linknet.data.render.styles import (
    FAMILIES,
    PROBE_FAMILIES,
    SKETCHERS,
    SOFTWARE_FAMILIES,
    TEST_FAMILIES,
    TEST_SKETCHERS,
    TEXTBOOK_FAMILIES,
    FigureStyle,
    SketchHand,
    sample_style,
    sketcher,
)
from linknet.data.render.textbook import ExactPen, frame_link
from linknet.mechanics.generator import Mechanism
from linknet.mechanics.kinematics import simulate
from linknet.mechanics.linkage import Linkage

__all__ = ["Rendering", "render", "FAMILIES", "PROBE_FAMILIES", "TEXTBOOK_FAMILIES", "SOFTWARE_FAMILIES", "TEST_FAMILIES",
           "SKETCHERS", "TEST_SKETCHERS", "RENDER_VERSION", "style_kind"]

# Bump when a change to the renderer changes its images: cached datasets are keyed on it.
RENDER_VERSION = 4


@dataclass(frozen=True, eq=False)
class Rendering:
    """A drawn figure and its exact labels.

    - ``image`` ``(H, W, 3)`` uint8 RGB.
    - ``linkage``: the mechanism's joints (after any warp), edges and ground.
    - ``extra_points`` ``(K, 2)``: tracer points drawn like pins (after any warp).
    - ``style``: the conventions it was drawn in; ``kind`` is the label's ``kind``.
    - ``ground_ground_edges``: edges of ``linkage`` that are a drawn frame link between two
      ground pivots (labelled, since the drawing shows them; listed as the real labels do).
    """

    image: np.ndarray
    linkage: Linkage
    extra_points: np.ndarray
    style: FigureStyle
    ground_ground_edges: tuple[tuple[int, int], ...] = ()

    @property
    def kind(self) -> str:
        return self.style.kind


def style_kind(name: str) -> str:
    """The label ``kind`` of a family or sketcher name."""
    if name in SKETCHERS:
        return "sketch"
    return "render" if name in SOFTWARE_FAMILIES + PROBE_FAMILIES else "textbook"


def _motion(mech: Mechanism, steps: int):
    """Simulated joint positions ``(T, N, 2)`` and whether the crank turns fully, or None."""

    motion = simulate(mech.linkage, mech.crank, steps=steps)
    if not motion.moving or len(motion.positions) < 3:
        return None
    return motion.positions, bool(motion.full_rotation)


def _warp(rng, image: np.ndarray, style: FigureStyle, points: np.ndarray, width: int, height: int):
    """A skew / perspective warp that keeps every labelled point well inside the image."""
    if style.skew_deg <= 0 and style.perspective <= 0:
        return image, np.eye(3)
    for _ in range(6):
        h = effects.random_homography(rng, width, height, style.skew_deg, style.perspective,
                                      scale=(1.0, 1.08) if style.perspective > 0 else (0.98, 1.0))
        if effects.homography_keeps_inside(h, points, width, height, margin=12.0):
            fill = style.outside if style.perspective > 0 else style.paper
            return effects.warp(image, h, fill), h
    return image, np.eye(3)


def render(mechanism: Mechanism, style: str | FigureStyle, rng: np.random.Generator,
           width: int = 800, height: int = 600, scale: int = 2,
           hand: SketchHand | None = None) -> Rendering:
    """Draw ``mechanism`` in ``style`` (a family or sketcher name, or a sampled style).

    Args:
        mechanism: the labelled mechanism (joints in pixels of a ``width`` x ``height`` image).
        style: a name of :data:`FAMILIES`, :data:`PROBE_FAMILIES` or :data:`SKETCHERS`, or a
            :class:`FigureStyle`
            (a sketch style then needs its ``hand``).
        rng: every random detail of this image is drawn from it.
        width, height: image size in pixels.
        scale: supersampling factor of the drawing.

    Returns:
        :class:`Rendering` with the image and the labels (warped with it).
    """
    if isinstance(style, str):
        if style in SKETCHERS:
            hand, style = sketcher(style)
        else:
            style = sample_style(style, rng)
    if style.kind == "sketch" and hand is None:
        raise ValueError("a sketch style needs its SketchHand")
    linkage = mechanism.linkage
    extra = np.asarray(mechanism.extra_points, float).reshape(-1, 2)
    canvas = Canvas(width, height, scale)
    frame = frame_link(linkage, style, rng)
    motion = None
    if style.curve_prob > 0 or style.ghosts:
        motion = _motion(mechanism, steps=48)
    if style.kind == "sketch":
        exact = ExactPen(canvas, rng)
        if style.grid != "none":
            draw_grid(exact, style, rng, width, height)  # the paper's printed lines
        pen = SketchPen(canvas, rng, hand, style.ink)
        if rng.random() < hand.erase_prob:
            erased_marks(pen, linkage.joints, rng, int(rng.integers(1, 5)), style.line_width)
        draw_figure(pen, mechanism, linkage, extra, replace(style, grid="none"), rng, width, height, None, frame)
        if rng.random() < hand.scribble_prob:
            scribbles(pen, linkage.joints, rng, int(rng.integers(1, 6)), style.text_size)
    else:
        draw_figure(ExactPen(canvas, rng), mechanism, linkage, extra, style, rng, width, height, motion, frame)
    ink = canvas.finish()

    if style.texture > 0 or style.speckles or style.paper != (255, 255, 255):
        layer = effects.paper(rng, height, width, style.paper, style.texture, fibre=style.texture * 0.3)
        img = effects.multiply(ink, layer)
        if style.speckles:
            img = effects.speckle(rng, img, style.speckles)
        img = effects.to_uint8(img)
    else:
        img = ink  # white paper: multiplying would change nothing
    points = np.concatenate([linkage.joints, extra]) if len(extra) else linkage.joints
    img, h = _warp(rng, img, style, points, width, height)
    if style.lighting > 0:
        img = effects.to_uint8(effects.lighting(rng, img.astype(np.float32) / 255.0, style.lighting))
    img = effects.blur(img, style.blur)
    if style.noise > 0:
        img = effects.to_uint8(effects.add_noise(rng, img.astype(np.float32) / 255.0, style.noise))
    if style.jpeg:
        img = effects.jpeg(img, style.jpeg)
    joints = homography_points(h, linkage.joints)
    extra_out = homography_points(h, extra) if len(extra) else np.zeros((0, 2))
    edges = linkage.edges + ((frame,) if frame else ())
    return Rendering(img, Linkage(joints, edges, linkage.ground), extra_out, style,
                     (tuple(sorted(frame)),) if frame else ())
