import numpy as np

from linknet.candidates import Candidates
from linknet.mechanics.linkage import Linkage
from linknet.viz import draw_candidates, draw_linkage, heatmap_overlay, side_by_side


def test_drawings_mark_the_joints():
    img = np.ones((300, 400), np.float32)
    lk = Linkage([[50, 200], [100, 80], [300, 90], [350, 200]], [(0, 1), (1, 2), (2, 3)], [0, 3])
    out = draw_linkage(img, lk)
    assert out.shape == (300, 400, 3) and out.dtype == np.uint8
    # every body line passes through its midpoint in colour (not the faded grey background)
    for i, j in lk.edges:
        x, y = ((lk.joints[i] + lk.joints[j]) / 2).astype(int)
        r, g, b = out[y, x].astype(int)
        assert max(r, g, b) - min(r, g, b) > 60
    cands = Candidates(lk.joints, [1.0, 0.5, 2.0, 0.1], [[0, 1], [1, 2]], [0.3, 1.2])
    out = draw_candidates(img, cands)
    assert np.any(out[80, 100 - 12: 100 + 12] != out[5, 5])
    # a candidate read as a ground pivot gets a triangle under it; one read as none does not
    from dataclasses import replace

    marked = draw_candidates(img, replace(cands, ground_probability=np.full(cands.num_joints, 0.9)))
    unmarked = draw_candidates(img, replace(cands, ground_probability=np.full(cands.num_joints, 0.1)))
    x, y = cands.joints[0].astype(int)
    below = (slice(y + 12, y + 40), slice(x - 15, x + 16))
    assert np.any(marked[below] != out[below]) and np.array_equal(unmarked, out)


def test_heatmap_and_row():
    h = np.zeros((50, 60))
    h[20:30, 20:30] = 3.0
    out = heatmap_overlay(np.ones((50, 60)), h)
    assert out[25, 25].tolist() != out[2, 2].tolist()
    row = side_by_side(out, np.zeros((30, 20), np.uint8))
    assert row.shape == (50, 60 + 8 + 20, 3)
