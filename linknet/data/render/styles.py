"""Named drawing styles: textbook families, software families and the 25 sketchers.

A style is a frozen :class:`FigureStyle` of drawing conventions (how bars, plates, pins and
ground pivots look; which annotations appear; which paper and which artefacts). A *family* is a
fixed set of conventions standing in for one textbook or one program, sampled per image with
small variations by :func:`sample_style`; a *sketcher* is one person's fixed hand (a
:class:`SketchHand` drawn once from a seeded generator) plus the conventions that person uses.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class FigureStyle:
    """Drawing conventions of one figure (all sizes in output pixels at 800 x 600)."""

    family: str
    kind: str                      # textbook | render | sketch (the label's ``kind``)
    ink: RGB = (0, 0, 0)
    line_width: float = 2.0
    bar: str = "capsule"           # capsule | filled | line | vector | double
    bar_width: float = 12.0
    bar_fill: RGB = (255, 255, 255)
    bar_alpha: int = 255
    palette: tuple[RGB, ...] = ()  # one colour per body (cycled); empty: ink / bar_fill
    plate: str = "outlined"        # outlined | filled | hatched | sticks
    plate_fill: RGB = (200, 200, 200)
    plate_alpha: int = 255
    corner_radius: float = 8.0
    pin: str = "ring"              # ring | ring_dot | dot | double_ring | lettered | none
    pin_radius: float = 6.0
    pin_fill: RGB = (255, 255, 255)
    ground: str = "hatched_base"   # hatched_base | triangle | block | bearing | small_triangle | none
    ground_size: float = 22.0
    ground_colour: RGB | None = None
    letters: str | None = "letters"  # letters | O_numbers | P_numbers | numbers | None
    face: str = "serif"
    text_size: float = 18.0
    text_colour: RGB = (0, 0, 0)
    link_numbers: bool = False
    lengths_prob: float = 0.0
    crank_disc_prob: float = 0.0   # the crank drawn as a disc with lightening holes
    pin_arrows_prob: float = 0.0   # small rotation arrows around the pins
    frame_link_prob: float = 0.0   # a drawn frame link between two ground pivots (labelled)
    frame_dash_prob: float = 0.6   # how often a drawn frame link is dashed (else solid)
    dimension_prob: float = 0.0
    angle_prob: float = 0.0
    omega_prob: float = 0.0
    caption_prob: float = 0.0
    ref_lines_prob: float = 0.0
    loop_arrows_prob: float = 0.0
    axes: str = "none"             # none | arrows | box | cross
    grid: str = "none"             # none | lines | dots | squares
    grid_colour: RGB = (200, 200, 200)
    grid_step: float = 40.0
    curve_prob: float = 0.0
    curve_colour: RGB = (60, 170, 60)
    ghosts: int = 0
    legend_prob: float = 0.0
    distractor_prob: float = 0.0
    paper: RGB = (255, 255, 255)
    texture: float = 0.0
    blur: float = 0.0
    noise: float = 0.0
    jpeg: int = 0                  # JPEG quality, 0 = none
    skew_deg: float = 0.0
    perspective: float = 0.0       # corner jitter, fraction of the image size
    lighting: float = 0.0
    speckles: int = 0
    outside: RGB = (255, 255, 255)  # fill of pixels a warp uncovers


@dataclass(frozen=True)
class SketchHand:
    """How one sketcher's pen moves (see :class:`linknet.data.render.sketch.SketchPen`)."""

    wobble: float          # px amplitude of slow wander
    jitter: float          # px amplitude of fast tremor
    bow: float             # fraction of length a straight stroke bows
    overshoot: float       # px a stroke runs past its end
    gap_prob: float        # chance a stroke breaks into two
    retrace_prob: float    # chance a stroke is drawn again beside itself
    circle: str            # closed | open | spiral | double
    pressure: float        # 0 steady .. 1 strongly varying darkness / width
    slant: float           # handwriting shear
    letter_wobble: float   # px distortion of letters
    scribble_prob: float
    erase_prob: float


# --- textbook families: each stands in for one book's conventions --------------------------

TEXTBOOK_FAMILIES = ("capsule_classic", "grey_bars", "stick_diagram", "vector_loop",
                     "atlas_scan", "coloured_course", "plate_diagram")
SOFTWARE_FAMILIES = ("simulator", "plot_figure", "web_app")
FAMILIES = TEXTBOOK_FAMILIES + SOFTWARE_FAMILIES
TEST_FAMILIES = ("vector_loop", "plate_diagram", "web_app")
# Probe families: drawn on request only, in no split (they test one convention, never trained on).
# plot_dashed_frame: a plotting library's figure of a linkage, thin lines, small dot markers,
# the frame drawn as a dashed line between the pivots and no ground symbols.
PROBE_FAMILIES = ("plot_dashed_frame",)

SKETCHERS = tuple(f"sketcher{k:02d}" for k in range(1, 26))
TEST_SKETCHERS = ("sketcher04", "sketcher13", "sketcher22")

_BASES = {
    "plot_dashed_frame": FigureStyle(
        family="plot_dashed_frame", kind="render", ink=(31, 119, 180), bar="line", bar_width=1.5,
        line_width=1.5, plate="sticks", pin="dot", pin_radius=3.5, ground="none", letters=None,
        face="sans", text_size=12, frame_link_prob=1.0, frame_dash_prob=1.0, axes="box",
        grid="lines", grid_colour=(225, 225, 225), grid_step=50.0),
    "capsule_classic": FigureStyle(
        family="capsule_classic", kind="textbook", bar="capsule", bar_width=14, line_width=1.8,
        plate="outlined", pin="ring_dot", pin_radius=5.5, ground="hatched_base", letters="O_numbers",
        face="times_italic", text_size=20, dimension_prob=0.35, angle_prob=0.4, omega_prob=0.5,
        pin_arrows_prob=0.25,
        caption_prob=0.6, paper=(252, 251, 246), blur=0.5, noise=0.02, jpeg=85),
    "grey_bars": FigureStyle(
        frame_link_prob=0.15,
        family="grey_bars", kind="textbook", bar="filled", bar_width=16, line_width=1.5,
        bar_fill=(190, 190, 190), plate="filled", plate_fill=(215, 215, 215), pin="ring",
        pin_radius=5.0, ground="bearing", ground_size=24, letters="letters", face="sans",
        text_size=17, link_numbers=True, omega_prob=0.3, caption_prob=0.5, axes="arrows"),
    "stick_diagram": FigureStyle(
        frame_link_prob=0.2,
        family="stick_diagram", kind="textbook", bar="line", bar_width=4.0, line_width=2.0,
        plate="filled", plate_fill=(150, 150, 150), pin="dot", pin_radius=5.0, ground="triangle",
        ground_size=26, letters="letters", face="times", text_size=22, dimension_prob=0.5,
        angle_prob=0.5, omega_prob=0.4, caption_prob=0.5),
    "vector_loop": FigureStyle(
        frame_link_prob=0.4,
        family="vector_loop", kind="textbook", bar="vector", bar_width=3.0, line_width=2.0,
        palette=((190, 50, 30), (40, 140, 40), (30, 60, 220), (0, 0, 0), (120, 60, 160)),
        plate="sticks", pin="none", pin_radius=4.0, ground="block", ground_size=24,
        letters="letters", face="times_bold", text_size=24, angle_prob=0.8, omega_prob=0.5,
        ref_lines_prob=0.7, axes="arrows"),
    "atlas_scan": FigureStyle(
        frame_link_prob=0.4,
        family="atlas_scan", kind="textbook", bar="line", bar_width=2.6, line_width=2.0,
        plate="outlined", corner_radius=2, pin="double_ring", pin_radius=7.0, ground="none",
        letters="letters", face="times_bold", text_size=22, dimension_prob=0.4, caption_prob=0.8,
        grid="dots", grid_colour=(40, 40, 40), grid_step=34, paper=(246, 240, 222), texture=0.03,
        blur=0.9, noise=0.045, jpeg=45, skew_deg=1.5, speckles=250, outside=(250, 250, 250)),
    "coloured_course": FigureStyle(
        family="coloured_course", kind="textbook", bar="line", bar_width=2.5, line_width=2.0,
        palette=((140, 40, 220), (30, 150, 60), (30, 170, 190), (200, 40, 150), (30, 60, 220)),
        plate="sticks", pin="ring", pin_radius=7.0, ground="triangle", ground_size=18,
        letters="letters", face="times_bold", text_size=22, omega_prob=0.5, grid="squares",
        grid_colour=(170, 225, 235), grid_step=46),
    "plate_diagram": FigureStyle(
        family="plate_diagram", kind="textbook", bar="line", bar_width=2.2, line_width=2.0,
        palette=((30, 90, 200), (190, 50, 30), (90, 170, 60), (0, 0, 0), (110, 60, 150)),
        plate="filled", plate_fill=(150, 150, 150), pin="ring", pin_radius=9.0, ground="bearing",
        ground_size=26, letters="letters", face="times_bold", text_size=26, ref_lines_prob=0.6,
        loop_arrows_prob=0.7),
    "simulator": FigureStyle(
        family="simulator", kind="render", ink=(60, 100, 170), bar="line", bar_width=1.6,
        plate="filled", plate_fill=(210, 195, 160), plate_alpha=170, pin="ring", pin_radius=4.0,
        ground="small_triangle", ground_size=12, ground_colour=(80, 170, 60), letters="P_numbers",
        face="sans", text_size=13, text_colour=(30, 30, 30), axes="cross", curve_prob=0.9,
        curve_colour=(110, 190, 40), distractor_prob=0.5),
    "plot_figure": FigureStyle(
        family="plot_figure", kind="render", bar="filled", bar_width=18, line_width=1.2,
        bar_fill=(205, 205, 205), plate="filled", plate_fill=(225, 225, 225), pin="ring",
        pin_radius=3.5, ground="bearing", ground_size=20, letters=None, face="sans", text_size=13,
        axes="box", ghosts=0, legend_prob=0.3, curve_prob=0.3, curve_colour=(40, 90, 200),
        crank_disc_prob=0.3),
    "web_app": FigureStyle(
        family="web_app", kind="render", ink=(60, 60, 60), bar="filled", bar_width=15,
        line_width=1.2, bar_fill=(170, 220, 60), bar_alpha=210,
        palette=((170, 220, 60), (70, 130, 210), (240, 150, 60), (160, 110, 220)),
        plate="filled", plate_fill=(245, 150, 210), plate_alpha=190, pin="ring", pin_radius=5.5,
        ground="small_triangle", ground_size=14, letters="numbers", face="serif", text_size=15,
        grid="lines", grid_colour=(200, 225, 245), grid_step=70, axes="cross", curve_prob=0.7,
        curve_colour=(40, 120, 200), ghosts=0, legend_prob=0.3),
}


def _jitter(rng: np.random.Generator, value: float, rel: float) -> float:
    return float(value * rng.uniform(1 - rel, 1 + rel))


def sample_style(family: str, rng: np.random.Generator) -> FigureStyle:
    """The conventions of ``family`` with this image's details drawn from ``rng``."""
    if family not in _BASES:
        raise KeyError(f"unknown style family {family!r}; known: {', '.join(FAMILIES)}")
    s = _BASES[family]
    s = replace(
        s,
        bar_width=_jitter(rng, s.bar_width, 0.25), line_width=_jitter(rng, s.line_width, 0.2),
        pin_radius=_jitter(rng, s.pin_radius, 0.35), ground_size=_jitter(rng, s.ground_size, 0.2),
        text_size=_jitter(rng, s.text_size, 0.15), corner_radius=_jitter(rng, s.corner_radius, 0.4),
    )
    if family == "capsule_classic":
        s = replace(s, pin=str(rng.choice(["ring_dot", "ring"])), plate=str(rng.choice(["outlined", "hatched"])),
                    blur=float(rng.uniform(0, 0.8)), jpeg=int(rng.choice([0, 60, 85])))
    elif family == "grey_bars":
        g = int(rng.integers(150, 215))
        s = replace(s, bar_fill=(g, g, g), plate_fill=(g + 20, g + 20, g + 20),
                    ground=str(rng.choice(["bearing", "block"])))
    elif family == "stick_diagram":
        s = replace(s, text_colour=tuple(int(v) for v in rng.choice([(0, 0, 0), (0, 0, 0), (30, 60, 200), (40, 140, 40)])),
                    lengths_prob=0.2, ground=str(rng.choice(["triangle", "hatched_base"])),
                    plate=str(rng.choice(["filled", "hatched", "outlined"])), pin=str(rng.choice(["dot", "ring"])))
    elif family == "vector_loop":
        s = replace(s, palette=tuple(rng.permutation(np.asarray(s.palette)).tolist()))
    elif family == "atlas_scan":
        s = replace(s, grid=str(rng.choice(["dots", "none"])), ground=str(rng.choice(["none", "hatched_base"])),
                    blur=float(rng.uniform(0.5, 1.2)),
                    jpeg=int(rng.integers(30, 70)), skew_deg=float(rng.uniform(0.5, 2.0)))
    elif family == "coloured_course":
        s = replace(s, palette=tuple(rng.permutation(np.asarray(s.palette)).tolist()),
                    grid=str(rng.choice(["squares", "squares", "none"])), pin=str(rng.choice(["ring", "ring", "none"])))
        if s.pin == "none":  # thick round-capped coloured strokes meeting at bare junctions
            s = replace(s, bar_width=float(rng.uniform(3.5, 5.0)), lengths_prob=0.8, face="sans")
    elif family == "plate_diagram":
        s = replace(s, plate=str(rng.choice(["filled", "outlined"])))
    elif family == "simulator":
        s = replace(s, ink=tuple(int(v) for v in rng.choice([(60, 100, 170), (40, 40, 40), (30, 120, 200)])))
    elif family == "plot_figure":
        s = replace(s, ghosts=int(rng.choice([0, 0, 2, 3])), axes=str(rng.choice(["box", "box", "cross"])))
    elif family == "web_app":
        s = replace(s, ghosts=int(rng.choice([0, 0, 2])), grid=str(rng.choice(["lines", "squares"])))
    return s


# --- sketchers ------------------------------------------------------------------------------

SKETCHER_SEED = 20_250  # fixes the 25 personal styles for every dataset seed

_INKS = ((40, 40, 40), (70, 70, 75), (95, 95, 100), (20, 30, 90), (15, 15, 15), (30, 60, 150))


def sketcher(name: str) -> tuple[SketchHand, FigureStyle]:
    """The fixed hand and conventions of sketcher ``name`` (``sketcher01`` .. ``sketcher25``)."""
    if name not in SKETCHERS:
        raise KeyError(f"unknown sketcher {name!r}")
    return sketcher_of_index(SKETCHERS.index(name), name)


def sketcher_of_index(k: int, name: str) -> tuple[SketchHand, FigureStyle]:
    """The hand and conventions of the ``k``-th sketcher of the sketcher distribution: 0-24 are
    :data:`SKETCHERS`; later ones are new hands, in no split (the style classifier's extra
    sketchers of ``bench/study_style_choice.py``)."""
    rng = np.random.default_rng([SKETCHER_SEED, k])
    medium = str(rng.choice(["pencil", "pen", "tablet"], p=[0.4, 0.3, 0.3]))
    hand = SketchHand(
        wobble=float(rng.uniform(0.5, 3.0)), jitter=float(rng.uniform(0.1, 0.6)),
        bow=float(rng.uniform(0.0, 0.03)), overshoot=float(rng.uniform(0.0, 10.0)),
        gap_prob=float(rng.uniform(0.0, 0.3)), retrace_prob=float(rng.uniform(0.0, 0.5)),
        circle=str(rng.choice(["closed", "open", "spiral", "double"])),
        pressure=float(rng.uniform(0.1, 0.9) if medium == "pencil" else rng.uniform(0.0, 0.3)),
        slant=float(rng.uniform(-0.35, 0.15)), letter_wobble=float(rng.uniform(0.5, 2.5)),
        scribble_prob=float(rng.uniform(0.0, 0.6)), erase_prob=float(rng.uniform(0.0, 0.5) if medium == "pencil" else 0.0),
    )
    photo = medium != "tablet" and rng.random() < 0.75
    paper_kind = str(rng.choice(["none", "ruled", "squares", "dots"], p=[0.4, 0.3, 0.2, 0.1]))
    ink = _INKS[int(rng.integers(len(_INKS)))] if medium != "pencil" else (
        (int(rng.integers(60, 110)),) * 3)
    tint = (255, 255, 255) if not photo else tuple(int(v) for v in rng.integers(225, 250, 3))
    style = FigureStyle(
        family=name, kind="sketch", ink=ink, line_width=float(rng.uniform(1.4, 4.5)),
        bar=str(rng.choice(["line", "line", "line", "capsule"])), bar_width=float(rng.uniform(10, 16)),
        palette=((200, 40, 40), (30, 110, 200), (40, 150, 60), ink) if (medium == "tablet" and rng.random() < 0.4) else (),
        plate=str(rng.choice(["sticks", "outlined", "hatched"])),
        pin=str(rng.choice(["ring", "ring", "dot", "ring_dot"])), pin_radius=float(rng.uniform(4, 9)),
        ground=str(rng.choice(["hatched_base", "triangle", "bearing", "triangle"])),
        ground_size=float(rng.uniform(16, 30)),
        letters=str(rng.choice(["letters", "O_numbers", "P_numbers", "none"])),
        text_size=float(rng.uniform(16, 28)), text_colour=ink, link_numbers=bool(rng.random() < 0.3),
        dimension_prob=float(rng.uniform(0, 0.3)), frame_link_prob=float(rng.uniform(0.0, 0.5)), angle_prob=float(rng.uniform(0, 0.5)),
        omega_prob=float(rng.uniform(0, 0.4)), axes=str(rng.choice(["none", "none", "arrows"])),
        grid={"none": "none", "ruled": "ruled", "squares": "squares", "dots": "dots"}[paper_kind],
        grid_colour=tuple(int(v) for v in rng.choice([(150, 180, 220), (190, 190, 190), (170, 210, 200)])),
        grid_step=float(rng.uniform(26, 45)), paper=tint,
        texture=float(rng.uniform(0.01, 0.05)) if medium != "tablet" else 0.0,
        blur=float(rng.uniform(0.4, 1.2)) if photo else 0.0, noise=float(rng.uniform(0.01, 0.04)) if photo else 0.0,
        jpeg=int(rng.integers(50, 90)) if photo else 0, skew_deg=float(rng.uniform(1, 5)) if photo else 0.0,
        perspective=float(rng.uniform(0.01, 0.035)) if photo else 0.0,
        lighting=float(rng.uniform(0.1, 0.45)) if photo else 0.0,
        outside=tuple(int(v) for v in rng.integers(40, 120, 3)),
    )
    if style.letters == "none":
        style = replace(style, letters=None)
    if style.bar == "line":  # a drawn line is as wide as the sketcher's stroke
        style = replace(style, bar_width=style.line_width * float(rng.uniform(1.0, 1.4)))
    return hand, style
