"""Whole-mechanism inference on generated images with the shipped textbook model (issue 14).

Each image is drawn by the data engine from a fixed seed, in a training family's look with the
convention under test, and recognized as ``linknet recognize`` does (the exact search over the
calibrated candidates). The truth must be the top solution.
"""
import functools
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from linknet.data.labels import Label
from linknet.data.render import render
from linknet.data.render.styles import sample_style
from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct, solvable
from linknet.fileio import save_image
from linknet.interface.recognize import load_default_model, prepare_image
from linknet.mechanics.generator import random_mechanism
from linknet.pipeline import recognize_image


@functools.cache
def _recognized(family: str, seed: int, dashed_frame: bool = False):
    tmp_path = Path(tempfile.mkdtemp(prefix="linknet-inference-"))
    rng = np.random.default_rng([seed, 14])
    mech = random_mechanism(rng, family=family, partial_prob=0.0, extra_point_prob=0.0)
    style = sample_style("stick_diagram", rng)
    if dashed_frame:  # the frame a dashed line between the pivots, and no ground symbols
        style = replace(style, ground="none", frame_link_prob=1.0, frame_dash_prob=1.0)
    drawn = render(mech, style, rng)
    path = tmp_path / f"{family}_{seed}.png"
    save_image(path, drawn.image)
    rec = recognize_image(load_default_model("textbook"), prepare_image(path), seed=0)
    label = Label(image=path.name, width=800, height=600, linkage=drawn.linkage,
                  extra={"ground_ground_edges": [list(e) for e in drawn.ground_ground_edges]})
    return rec, drawn, scoring_truth(label), match_radius(800, 600)


@pytest.mark.parametrize("seed", [1, 7])
def test_a_four_bar_with_a_dashed_frame_and_no_ground_symbols(seed):
    rec, drawn, truth, radius = _recognized("fourbar-crank-rocker", seed, dashed_frame=True)
    assert drawn.ground_ground_edges and rec.result.engine == "exact"
    assert solution_correct(rec.solutions[0].linkage, truth, radius)  # the frame line is an edge of it


@pytest.mark.parametrize("seed", [1, 7])
def test_the_dashed_frame_is_the_frame(seed):
    # its two joints are the ground pivots of the answer, so the right link turns (seed 1: the
    # lowest link is another one; the dashes decide, linknet.structure.optimize.drawn_frame)
    rec, drawn, truth, radius = _recognized("fourbar-crank-rocker", seed, dashed_frame=True)
    top = rec.solutions[0]
    frame = drawn.linkage.joints[list(drawn.ground_ground_edges[0])]
    pivots = top.linkage.joints[list(top.linkage.ground)]
    assert len(pivots) == 2
    assert np.all(np.min(np.linalg.norm(pivots[:, None] - frame[None], axis=2), axis=1) <= radius)


@pytest.mark.parametrize("family, seed", [("watt1", 3), ("stephenson1", 2)])
def test_a_six_bar_is_ranked_first(family, seed):
    rec, _, truth, radius = _recognized(family, seed)
    assert solvable(rec.candidates, truth, radius)
    assert solution_correct(rec.solutions[0].linkage, truth, radius)
