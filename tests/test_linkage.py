import numpy as np

from linknet.mechanics.linkage import Linkage, clique_matrix


def four_bar():
    return Linkage([[0, 0], [10, 30], [60, 35], [70, 0]], [(0, 1), (1, 2), (2, 3)], [0, 3])


def test_four_bar_bodies_and_mobility():
    lk = four_bar()
    assert lk.bodies == ((0, 1), (1, 2), (2, 3))
    assert lk.mobility() == 1


def test_ternary_link_is_one_body():
    # Watt-type six-bar pieces: a triangle is one rigid body, not three.
    lk = Linkage(np.zeros((3, 2)), [(0, 1), (1, 2), (0, 2)], [])
    assert lk.bodies == ((0, 1, 2),)


def test_drawn_frame_link_is_the_frame():
    lk = Linkage([[0, 0], [10, 30], [60, 35], [70, 0]], [(0, 1), (1, 2), (2, 3), (0, 3)], [0, 3])
    assert lk.mobility() == 1


def test_triangle_on_ground_is_a_structure():
    lk = Linkage([[0, 0], [10, 30], [20, 0]], [(0, 1), (1, 2)], [0, 2])
    assert lk.mobility() == 0


def test_clique_matrix():
    c = clique_matrix(4, ((0, 1), (1, 2, 3)))
    assert c.tolist() == [[1, 0], [1, 1], [0, 1], [0, 1]]


def test_subgraph_reindexes():
    sub = four_bar().subgraph([1, 2, 3])
    assert sub.edges == ((0, 1), (1, 2))
    assert sub.ground == (2,)
