"""bench/study_answer_kinds.py: each wrong first answer named by what it gets wrong."""
import numpy as np
import pytest

from bench.study_answer_kinds import kind
from linknet.candidates import Solution
from linknet.evaluation.metrics import Truth
from linknet.mechanics.linkage import Linkage

# a four-bar: pivots 0 and 1, coupler 2-3 with a coupler point (an extra point) at (150, 60)
JOINTS = np.array([[100.0, 200.0], [300.0, 200.0], [120.0, 100.0], [280.0, 110.0]])
EDGES = [(0, 2), (1, 3), (2, 3)]
TRUTH = Truth(Linkage(JOINTS, EDGES, (0, 1)), np.array([[200.0, 40.0]]), frozenset())
RADIUS = 8.0


def answer(joints, edges, ground) -> Solution:
    return Solution(Linkage(np.asarray(joints, float), edges, ground))


@pytest.mark.parametrize("joints, edges, ground, expected", [
    (JOINTS[[1, 0, 3, 2]] + 2.0, [(1, 3), (0, 2), (2, 3)], (0, 1), "right"),  # any order, within the radius
    (JOINTS, EDGES, (2, 3), "right"),  # the pivots are not scored
    (JOINTS, EDGES + [(0, 1)], (0, 1), "+frame"),
    (JOINTS, [(0, 2), (1, 3), (0, 3)], (0, 1), "edges"),
    (np.vstack([JOINTS, [[200.0, 40.0]]]), [(0, 2), (1, 3), (2, 4), (3, 4)], (0, 1), "tracer"),
    (np.vstack([JOINTS, [[200.0, 40.0]]]), [(0, 2), (2, 3), (3, 4)], (0, 4), "tracer pivot"),
    (JOINTS[:3], [(0, 2), (1, 2)], (0, 1), "joints"),
    (np.vstack([JOINTS, [[500.0, 500.0]]]), EDGES + [(3, 4)], (0, 1), "joints"),
])
def test_kinds(joints, edges, ground, expected):
    assert kind(answer(joints, edges, ground), TRUTH, RADIUS) == expected


def test_less_the_drawn_frame():
    truth = Truth(Linkage(JOINTS, EDGES + [(0, 1)], (0, 1)), np.zeros((0, 2)), frozenset())
    assert kind(answer(JOINTS, EDGES, (0, 1)), truth, RADIUS) == "-frame"
    assert kind(answer(JOINTS, EDGES + [(0, 1)], (0, 1)), truth, RADIUS) == "right"


def test_contact_sheet_of_wrong_answers(tmp_path):
    """--sheet: one tile (the label beside the answer) per wrong first answer, two a row."""
    from PIL import Image

    from bench.study_answer_kinds import contact_sheet
    from linknet.data.labels import Label, Sample
    from linknet.fileio import save_image

    image = tmp_path / "fig.png"
    save_image(image, np.full((240, 400, 3), 255, np.uint8))
    sample = Sample("fig", image, Label("fig.png", 400, 240, TRUTH.linkage))
    wrong = [("a", "edges", sample, answer(JOINTS, [(0, 2), (1, 3), (0, 3)], (0, 1)), 400, 240),
             ("b", "+frame", sample, answer(JOINTS / 2, EDGES + [(0, 1)], (0, 1)), 200, 120),
             ("c", "joints", sample, answer(JOINTS[:3], [(0, 2), (1, 2)], (0, 1)), 400, 240)]
    out = tmp_path / "sheet.png"
    contact_sheet(wrong, str(out), columns=2, width=300)
    sheet = Image.open(out)
    tile = 300  # each tile (two 400-px panels side by side) is shrunk to 300 px wide
    assert sheet.width == 2 * tile and sheet.height > 0
    assert np.asarray(sheet)[-5:, tile:].min() == 255  # the second row holds one tile, the rest paper
    contact_sheet([], str(tmp_path / "none.png"))
    assert not (tmp_path / "none.png").exists()
