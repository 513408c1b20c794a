"""Whole-mechanism inference on generated images with the shipped textbook model (issue 14).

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
def _recognized(family: str, seed: int, dashed_frame: bool = False):
    drawn, label = stick_diagram_sample(family, seed, dashed_frame)
    path = Path(tempfile.mkdtemp(prefix="linknet-inference-")) / label.image
    save_image(path, drawn.image)
    rec = recognize_image(load_default_model("textbook"), prepare_image(path), seed=0)
    return rec, drawn, scoring_truth(label), match_radius(label.width, label.height)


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


@pytest.mark.parametrize("family, seed", [("watt1", 0), ("stephenson1", 2)])
def test_a_six_bar_is_ranked_first(family, seed):
    rec, _, truth, radius = _recognized(family, seed)
    assert solvable(rec.candidates, truth, radius)
    assert solution_correct(rec.solutions[0].linkage, truth, radius)
