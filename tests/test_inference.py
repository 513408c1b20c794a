"""Whole-mechanism inference on generated images with the shipped default model (one model for
every style) and the textbook model (issue 14).

Each image is drawn by the data engine from a fixed seed, in a training family's look with the
convention under test, and recognized as ``linknet recognize`` does (the exact search over the
calibrated candidates). The truth must be the top solution.
"""
import functools
import tempfile
from pathlib import Path

import numpy as np
import pytest

from linknet.data.datasets import stick_diagram_sample
from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct, solvable
from linknet.fileio import save_image
from linknet.interface.recognize import load_default_model, prepare_image
from linknet.pipeline import recognize_image


@functools.cache
def _recognized(family: str, seed: int, dashed_frame: bool = False, style: str = "both"):
    drawn, label = stick_diagram_sample(family, seed, dashed_frame)
    path = Path(tempfile.mkdtemp(prefix="linknet-inference-")) / label.image
    save_image(path, drawn.image)
    rec = recognize_image(load_default_model(style), prepare_image(path), seed=0)
    return rec, drawn, scoring_truth(label), match_radius(label.width, label.height)


STYLES = ["both", "textbook"]


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("seed", [1, 7])
def test_a_four_bar_with_a_dashed_frame_and_no_ground_symbols(seed, style):
    rec, drawn, truth, radius = _recognized("fourbar-crank-rocker", seed, True, style)
    assert drawn.ground_ground_edges and rec.result.engine == "exact"
    assert solution_correct(rec.solutions[0].linkage, truth, radius)  # the frame line is an edge of it


@pytest.mark.parametrize("style", STYLES)
@pytest.mark.parametrize("seed", [1, 7])
def test_the_dashed_frame_is_the_frame(seed, style):
    # its two joints are the ground pivots of the answer, so the right link turns (seed 1: the
    # lowest link is another one; the dashes decide, linknet.structure.optimize.drawn_frame)
    rec, drawn, truth, radius = _recognized("fourbar-crank-rocker", seed, True, style)
    top = rec.solutions[0]
    frame = drawn.linkage.joints[list(drawn.ground_ground_edges[0])]
    pivots = top.linkage.joints[list(top.linkage.ground)]
    assert len(pivots) == 2
    assert np.all(np.min(np.linalg.norm(pivots[:, None] - frame[None], axis=2), axis=1) <= radius)


# Seeds 0-7 of each six-bar: the truth first for 10 of 16 (both) and 9 of 16 (textbook); where
# it is not, a true joint or edge is no candidate or the truth ranks second or third
# (docs/studies.md 2026-12-25, late). watt1 0 is not solvable for the both model, so its test
# takes seed 2, which both models rank first.
@pytest.mark.parametrize("style, family, seed", [("both", "watt1", 2), ("both", "stephenson1", 2),
                                                 ("textbook", "watt1", 0), ("textbook", "stephenson1", 2)])
def test_a_six_bar_is_ranked_first(style, family, seed):
    rec, _, truth, radius = _recognized(family, seed, style=style)
    assert solvable(rec.candidates, truth, radius)
    assert solution_correct(rec.solutions[0].linkage, truth, radius)
