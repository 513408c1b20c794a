"""The randomized family: every drawing choice drawn independently for every image (issue 15).

The fixed families (:mod:`linknet.data.render.styles`) each stand for one book or one program: a
set of conventions that go together. Other people's drawings mix conventions in ways no family
does, so this family draws each choice on its own: the image's size (300-1600 px on the longer
side) and aspect (1:1.9 to 1.9:1), the line width (0.5-8 px), the ink and fill colours (dark,
pastel or grey), the pins (rings, dotted rings, dots, double rings, discs with a letter, bare
junctions), the bars (capsules, filled bars, lines, double lines), the plates (outlined, filled, hatched, translucent, a triangle
of bars), the ground (hatching, triangles, blocks, bearings, small triangles, a drawn frame link
or nothing), the lettering (face, size, colour, scheme), every kind of clutter the families draw
(dimensions, angles, captions, reference lines, axes, grids, coupler curves, ghost poses,
legends, distractor shapes) at independent rates, and the paper and photo effects (tint,
texture, blur, noise, JPEG, skew, perspective, uneven light, speckles).

What it never draws is the convention that defines a held-out family, so that those keep
testing generalisation (:data:`~linknet.data.render.styles.TEST_FAMILIES`): no arrow-headed vector
bars (``vector_loop``: there the bars are arrows and the pins bare arrowheads) and no
translucent filled bars (``web_app``'s look); the sketches are :mod:`linknet.data.render.sketch`'s
hands, none of them here.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from linknet.config import GeneratorConfig
from linknet.data.render.primitives import FONT_FILES
from linknet.data.render.styles import FigureStyle

FAMILY = "randomized"
REFERENCE_SIDE = 800.0  # the sizes of FigureStyle are given for 800 x 600
LONGER_SIDE = (300, 1600)
MAX_ASPECT = 1.9
BARS = ("capsule", "filled", "line", "double")  # never "vector" (vector_loop)
PLATES = ("outlined", "filled", "hatched", "sticks")
PINS = ("ring", "ring_dot", "dot", "double_ring", "lettered", "none")
GROUNDS = ("hatched_base", "triangle", "block", "bearing", "small_triangle", "none")
LETTERS = ("letters", "O_numbers", "P_numbers", "numbers", None)
AXES = ("none", "none", "arrows", "box", "cross")
GRIDS = ("none", "none", "lines", "dots", "squares")


def _colour(rng: np.random.Generator, kind: str) -> tuple[int, int, int]:
    """A dark, pastel, grey or any colour."""
    if kind == "dark":
        return tuple(int(v) for v in rng.integers(0, 110, 3))
    if kind == "pastel":
        return tuple(int(v) for v in rng.integers(150, 250, 3))
    if kind == "grey":
        g = int(rng.integers(120, 235))
        return (g, g, g)
    return tuple(int(v) for v in rng.integers(0, 256, 3))


def image_size(rng: np.random.Generator) -> tuple[int, int]:
    """``(width, height)``: the longer side uniform in :data:`LONGER_SIDE`, the aspect
    log-uniform up to :data:`MAX_ASPECT` either way."""
    longer = int(rng.integers(LONGER_SIDE[0], LONGER_SIDE[1] + 1))
    aspect = float(np.exp(rng.uniform(-np.log(MAX_ASPECT), np.log(MAX_ASPECT))))
    shorter = int(round(longer / max(aspect, 1 / aspect)))
    return (longer, shorter) if aspect >= 1 else (shorter, longer)


def random_style(rng: np.random.Generator, width: int = 800, height: int = 600) -> FigureStyle:
    """One image's conventions, each drawn on its own (module docstring); sizes in pixels of a
    ``width`` x ``height`` image."""
    s = max(width, height) / REFERENCE_SIDE
    p = rng.uniform
    ink = _colour(rng, "dark") if p() < 0.75 else _colour(rng, "any")
    bar = str(rng.choice(BARS))
    line_width = float(np.clip(np.exp(rng.uniform(np.log(0.5), np.log(8.0))), 0.5, 8.0))
    bar_width = float(p(max(line_width, 1.0), 8.0)) if bar == "line" else float(p(6.0, 24.0) * s)
    pin = str(rng.choice(PINS))
    pin_radius = float(p(7.0, 14.0) * s) if pin == "lettered" else float(p(2.0, 10.0) * s)
    fills = str(rng.choice(["grey", "pastel", "white"]))
    bar_fill = (255, 255, 255) if fills == "white" else _colour(rng, fills)
    palette: tuple = ()
    if p() < 0.3:
        palette = tuple(_colour(rng, str(rng.choice(["dark", "pastel", "any"]))) for _ in range(int(rng.integers(3, 6))))
    paper = (255, 255, 255) if p() < 0.6 else _colour(rng, "pastel") if p() < 0.3 else \
        tuple(int(v) for v in rng.integers(232, 256, 3))
    return FigureStyle(
        family=FAMILY, kind=str(rng.choice(["textbook", "render"])), ink=ink, line_width=line_width,
        bar=bar, bar_width=bar_width, bar_fill=bar_fill, bar_alpha=255, palette=palette,
        plate=str(rng.choice(PLATES)), plate_fill=_colour(rng, str(rng.choice(["grey", "pastel"]))),
        plate_alpha=int(rng.choice([255, 255, int(rng.integers(110, 230))])),
        corner_radius=float(p(0.0, 12.0) * s), pin=pin, pin_radius=pin_radius,
        pin_fill=(255, 255, 255) if p() < 0.8 else _colour(rng, "any"),
        ground=str(rng.choice(GROUNDS)), ground_size=float(p(10.0, 30.0) * s),
        ground_colour=None if p() < 0.7 else _colour(rng, "any"),
        letters=LETTERS[int(rng.integers(len(LETTERS)))], face=str(rng.choice(sorted(FONT_FILES))),
        text_size=float(p(10.0, 28.0) * s), text_colour=ink if p() < 0.7 else _colour(rng, "dark"),
        link_numbers=bool(p() < 0.2), lengths_prob=float(p(0, 0.5) * (p() < 0.4)),
        crank_disc_prob=float(p() < 0.15) * 0.5, pin_arrows_prob=float(p(0, 0.4) * (p() < 0.3)),
        frame_link_prob=float(p(0.0, 1.0)), frame_dash_prob=float(p(0.0, 1.0)),
        dimension_prob=float(p(0, 0.6) * (p() < 0.5)), angle_prob=float(p(0, 0.7) * (p() < 0.5)),
        omega_prob=float(p(0, 0.6) * (p() < 0.5)), caption_prob=float(p(0, 0.8) * (p() < 0.5)),
        ref_lines_prob=float(p(0, 0.7) * (p() < 0.3)), loop_arrows_prob=float(p(0, 0.5) * (p() < 0.15)),
        axes=str(rng.choice(AXES)), grid=str(rng.choice(GRIDS)), grid_colour=_colour(rng, "pastel"),
        grid_step=float(p(25.0, 80.0) * s), curve_prob=float(p(0, 0.9) * (p() < 0.4)),
        curve_colour=_colour(rng, "any"), ghosts=int(rng.choice([0, 0, 0, 1, 2, 3])),
        legend_prob=float(p(0, 0.5) * (p() < 0.3)), distractor_prob=float(p(0, 0.6) * (p() < 0.3)),
        paper=paper, texture=float(p(0.0, 0.05) * (p() < 0.3)), blur=float(p(0.0, 1.2) * (p() < 0.4)),
        noise=float(p(0.0, 0.05) * (p() < 0.4)), jpeg=int(rng.integers(30, 96)) if p() < 0.3 else 0,
        skew_deg=float(p(0.0, 2.0) * (p() < 0.2)), perspective=float(p(0.0, 0.04) * (p() < 0.15)),
        lighting=float(p(0.0, 0.3) * (p() < 0.2)), speckles=int(rng.integers(0, 300)) if p() < 0.2 else 0,
        outside=(255, 255, 255) if p() < 0.5 else _colour(rng, "grey"))


def generator_config(base: GeneratorConfig, width: int, height: int) -> GeneratorConfig:
    """``base`` for a ``width`` x ``height`` image: its pixel distances scaled with the longer side."""
    s = max(width, height) / REFERENCE_SIDE
    return replace(base, width=int(width), height=int(height), margin=base.margin * s,
                   min_joint_distance=base.min_joint_distance * s)
