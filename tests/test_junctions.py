"""The drawing's straight strokes, and the strokes ending at a pin as fusion evidence."""
import numpy as np
from skimage.draw import line_aa

from linknet.vision import junctions
from linknet.vision.junctions import straight_strokes
from linknet.vision.learned import MAX_STROKE_ENDS, FusedJointDetector, stroke_ends


def _bars(segments, shape=(600, 800), width=2):
    grey = np.ones(shape, np.float32)
    for (x0, y0), (x1, y1) in segments:
        for off in range(-(width // 2), width - width // 2):
            rr, cc, val = line_aa(y0 + off, x0, y1 + off, x1)
            ok = (rr >= 0) & (rr < shape[0]) & (cc >= 0) & (cc < shape[1])
            grey[rr[ok], cc[ok]] = np.minimum(grey[rr[ok], cc[ok]], 1 - val[ok])
    return grey


def test_strokes_are_found_whole_and_counted_where_they_end():
    # a V whose two bars end at (400, 300), and an X of two bars crossing at (200, 400)
    grey = _bars([((400, 300), (250, 100)), ((400, 300), (650, 150)),
                  ((100, 300), (300, 500)), ((100, 500), (300, 300))])
    strokes = straight_strokes(grey)
    assert len(strokes) == 4
    for _, d, lo, hi in strokes:
        assert abs(np.hypot(*d) - 1) < 1e-9 and hi - lo > 200  # each bar one stroke, end to end
    ending = junctions.stroke_ends(grey, np.array([[400, 300], [200, 400], [325, 200], [600, 50]]), strokes)
    assert list(ending) == [2, 0, 0, 0]   # the V's apex; not the crossing, a bar's middle, paper
    assert list(junctions.stroke_ends(grey, np.array([[250, 100], [100, 300]]), strokes)) == [1, 1]  # bar ends
    assert junctions.stroke_ends(np.ones((60, 80), np.float32), np.zeros((3, 2))).tolist() == [0, 0, 0]


def test_a_fusion_of_four_weights_adds_the_strokes_ending_at_each_candidate():
    grey = _bars([((400, 300), (250, 100)), ((400, 300), (650, 150)), ((400, 300), (400, 550))])
    xy = np.array([[400.0, 300.0], [300.0, 400.0]])
    assert stroke_ends(grey, xy).tolist() == [3.0, 0.0] and MAX_STROKE_ENDS >= 3
    three = FusedJointDetector(None, None, (1.0, 0.5, -0.25))
    four = FusedJointDetector(None, None, (1.0, 0.5, -0.25, 0.75))
    assert not three.uses_strokes and four.uses_strokes
    h, n = np.array([0.2, 0.4]), np.array([1.0, -1.0])
    assert np.allclose(four.score(h, n, stroke_ends(grey, xy)), three.score(h, n) + 0.75 * np.array([3.0, 0.0]))
