"""One figure, back to front: the software backdrop and motion traces, then the textbook drawing
of the mechanism and its annotations (the conventions of :mod:`~linknet.data.render.textbook`).
It is the one place that joins the two, so neither imports the other's drawing of a figure."""

from __future__ import annotations

import numpy as np

from linknet.data.render import software
from linknet.data.render.styles import FigureStyle
from linknet.data.render.textbook import (
    body_colour,
    body_points,
    draw_angle,
    draw_axes_arrows,
    draw_caption,
    draw_crank_disc,
    draw_dimension,
    draw_frame_link,
    draw_ground,
    draw_letters,
    draw_link_lengths,
    draw_link_numbers,
    draw_linkage_bodies,
    draw_loop_arrows,
    draw_omega,
    draw_pin,
    draw_pin_arrows,
    draw_ref_lines,
    ground_direction,
)
from linknet.mechanics.generator import Mechanism
from linknet.mechanics.linkage import Linkage


def draw_figure(pen, mech: Mechanism, linkage: Linkage, extra: np.ndarray, style: FigureStyle,
                rng: np.random.Generator, width: int, height: int, motion=None,
                frame: tuple[int, int] | None = None) -> None:
    """Draw one mechanism figure in ``style`` through ``pen`` (see module docstring).

    ``motion``: None, or ``(positions (T, N, 2), closed)`` of the simulated crank motion, for
    the coupler curves and ghosted poses of software figures. ``frame``: two ground pivots
    joined by a drawn frame link (see :func:`frame_link`), or None.
    """
    software.draw_backdrop(pen, linkage, style, rng, width, height)
    if motion is not None:
        software.draw_motion(pen, mech, linkage, style, rng, *motion)
    if mech.partial is not None:
        partial = Mechanism(mech.partial, "partial", (0, 0))
        draw_linkage_bodies(pen, partial, mech.partial, np.zeros((0, 2)), style)
        for g in mech.partial.ground:
            draw_ground(pen, mech.partial.joints[g], ground_direction(mech.partial, g), style)
        for p in mech.partial.joints:
            draw_pin(pen, p, style)
    skip = ()
    crank_body = tuple(sorted(mech.crank))
    if (rng.random() < style.crank_disc_prob and crank_body in linkage.bodies
            and not any(set(eb) == set(crank_body) for eb in mech.extra_bodies)):
        if draw_crank_disc(pen, linkage, mech.crank, style, rng):
            skip = crank_body
    draw_linkage_bodies(pen, mech, linkage, extra, style, skip=skip)
    if frame is not None:
        draw_frame_link(pen, linkage.joints[frame[0]], linkage.joints[frame[1]], style, rng)
    for g in linkage.ground:
        draw_ground(pen, linkage.joints[g], ground_direction(linkage, g), style)
    for k, p in enumerate(linkage.joints):
        colour = style.ink
        if style.bar in ("line", "vector") and style.palette:
            incident = [i for i, (body, _) in enumerate(body_points(mech, linkage, extra)) if k in body]
            colour = body_colour(style, incident[0]) if incident else style.ink
        draw_pin(pen, p, style, colour)
    for p in extra:
        draw_pin(pen, p, style, radius=style.pin_radius * float(rng.uniform(0.7, 1.0)))
    if rng.random() < style.pin_arrows_prob:
        draw_pin_arrows(pen, linkage, style, rng)
    draw_letters(pen, linkage, extra, style, rng)
    if style.link_numbers:
        draw_link_numbers(pen, linkage, style, rng)
    if rng.random() < style.lengths_prob:
        draw_link_lengths(pen, linkage, style, rng)
    crank_g, crank_m = mech.crank
    sub = "2"
    if rng.random() < style.angle_prob:
        draw_angle(pen, linkage.joints[crank_g], linkage.joints[crank_m], style, rng, "θ" + sub)
    if rng.random() < style.omega_prob:
        draw_omega(pen, linkage.joints[crank_g], style, rng, "ω" + sub)
    if rng.random() < style.dimension_prob and linkage.edges:
        i, j = linkage.edges[int(rng.integers(len(linkage.edges)))]
        length = float(np.linalg.norm(linkage.joints[i] - linkage.joints[j]))
        text = str(rng.choice([f"{length / 40:.1f}", f"{length / 4:.0f}", "a", "b", "r₂", f"{length / 80:.2f} in"]))
        draw_dimension(pen, linkage.joints[i], linkage.joints[j], float(rng.uniform(25, 45) * rng.choice([-1, 1])),
                       text, style)
    if rng.random() < style.ref_lines_prob:
        draw_ref_lines(pen, linkage, style, rng)
    if rng.random() < style.loop_arrows_prob:
        draw_loop_arrows(pen, linkage, style, rng)
    if style.axes == "arrows":
        g = linkage.ground[0] if linkage.ground else 0
        origin = linkage.joints[g] + np.array([rng.uniform(-40, 40), rng.uniform(30, 60)])
        draw_axes_arrows(pen, origin, style, rng)
    if rng.random() < style.caption_prob:
        draw_caption(pen, style, rng, width, height, mech.family, linkage.joints)
    if rng.random() < style.legend_prob:
        software.draw_legend(pen, style, rng, width, height)
