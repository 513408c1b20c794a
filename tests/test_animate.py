import json

import numpy as np
import pytest
from PIL import Image

from linknet.candidates import Candidates, Solution, recognition_json
from linknet.errors import LinknetError
from linknet.mechanics.animate import animate_file, animate_linkage, motion_frames
from linknet.mechanics.export import dyad_order, to_pylinkage, to_pylinkage_script
from linknet.mechanics.kinematics import simulate
from linknet.mechanics.linkage import Linkage

CRANK_ROCKER = Linkage([[200, 400], [230, 330], [480, 250], [520, 400]], [(0, 1), (1, 2), (2, 3)], [0, 3])
# Stephenson III: a ternary coupler driving a dyad hung on a second ground pivot.
WATT_LIKE = Linkage([[200, 400], [240, 340], [450, 300], [500, 400], [380, 200], [650, 250], [700, 400]],
                    [(0, 1), (1, 2), (1, 4), (2, 4), (2, 3), (4, 5), (5, 6)], [0, 3, 6])


def _write_recognition(tmp_path, linkage, name="m"):
    cands = Candidates(linkage.joints, np.ones(linkage.num_joints))
    data = recognition_json(str(tmp_path / f"{name}.png"), 800, 600, cands, [Solution(linkage, feasible=True)])
    Image.new("RGB", (800, 600), "white").save(tmp_path / f"{name}.png")
    p = tmp_path / f"{name}.json"
    p.write_text(json.dumps(data))
    return p


def test_animation_gif_and_csv(tmp_path):
    anim = animate_file(_write_recognition(tmp_path, CRANK_ROCKER), tmp_path / "m.gif")
    im = Image.open(anim.gif_path)
    assert im.n_frames > 10 and im.size == (640, 480)
    assert anim.csv_path == tmp_path / "m.csv" and "turns fully" in anim.summary
    rows = (tmp_path / "m.csv").read_text().splitlines()
    assert rows[0].startswith("crank_angle_deg,x0,y0")
    path = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    # every pose keeps the bar lengths of the drawing
    pos = path[:, 1:].reshape(len(path), -1, 2)
    for i, j in CRANK_ROCKER.edges:
        lengths = np.linalg.norm(pos[:, i] - pos[:, j], axis=1)
        assert np.ptp(lengths) < 1e-4  # CSV is rounded to 1e-6 px


def test_a_coupler_point_moves_with_its_body_and_traces_its_curve(tmp_path):
    # a solution's extra point (a tracer) on the coupler 1-2: the animation moves it rigidly with
    # the coupler, draws its path and writes it after the joints in the CSV
    cands = Candidates(CRANK_ROCKER.joints, np.ones(4))
    coupler = CRANK_ROCKER.bodies.index((1, 2))
    solution = Solution(CRANK_ROCKER, feasible=True, extra_points=np.array([[380.0, 200.0]]),
                        extra_point_bodies=(coupler,))
    data = recognition_json(str(tmp_path / "m.png"), 800, 600, cands, [solution])
    Image.new("RGB", (800, 600), "white").save(tmp_path / "m.png")
    (tmp_path / "m.json").write_text(json.dumps(data))
    anim = animate_file(tmp_path / "m.json", tmp_path / "m.gif")
    rows = (tmp_path / "m.csv").read_text().splitlines()
    assert rows[0].endswith(",x3,y3,xt0,yt0")
    pos = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])[:, 1:].reshape(len(rows) - 1, -1, 2)
    tracer = pos[:, 4]
    for j in (1, 2):  # a point of the rigid coupler keeps its distances to the coupler's pins
        d = np.linalg.norm(tracer - pos[:, j], axis=1)
        assert np.ptp(d) < 1e-4 and d[0] == pytest.approx(np.linalg.norm([380.0, 200.0] - CRANK_ROCKER.joints[j]),
                                                          abs=1e-4)
    assert np.ptp(tracer[:, 0]) > 20  # and it moves: a coupler curve
    assert anim.motion.positions.shape[1] == 4


def test_structure_is_reported_not_animated(tmp_path):
    truss = Linkage([[100, 400], [200, 250], [300, 400]], [(0, 1), (1, 2)], [0, 2])
    with pytest.raises(LinknetError, match="0 degrees of freedom"):
        animate_file(_write_recognition(tmp_path, truss), tmp_path / "t.gif")
    assert not (tmp_path / "t.gif").exists()


def test_rocker_swings_back_and_forth():
    double_rocker = Linkage([[200, 400], [150, 250], [450, 200], [600, 400]], [(0, 1), (1, 2), (2, 3)], [0, 3])
    motion = simulate(double_rocker)
    assert motion.moving and not motion.full_rotation and len(motion.dead_points) == 2
    frames = motion_frames(motion)
    turn = int(np.argmax(frames))
    assert np.all(np.diff(frames[: turn + 1]) > 0) and np.all(np.diff(frames[turn:]) < 0)
    assert frames[turn] == len(motion.angles) - 1 and frames[0] == 0


def test_pylinkage_export_matches_linknet_motion():
    pytest.importorskip("pylinkage")
    pl_linkage, order = to_pylinkage(CRANK_ROCKER)
    poses = list(pl_linkage.step(iterations=30))
    lengths0 = CRANK_ROCKER.link_lengths()
    for pose in poses:
        pts = np.zeros((4, 2))
        for k, xy in zip(order, pose):
            pts[k] = xy
        lk = Linkage(pts, CRANK_ROCKER.edges, CRANK_ROCKER.ground)
        assert np.allclose(lk.link_lengths(), lengths0, atol=1e-6)
    script = to_pylinkage_script(CRANK_ROCKER)
    namespace = {}
    exec(compile(script, "export.py", "exec"), namespace)
    assert len(list(namespace["linkage"].step(iterations=5))) == 5


def test_dyad_order_and_non_dyadic():
    crank, steps = dyad_order(CRANK_ROCKER)
    assert crank == (0, 1) and steps == [(2, 3, 1)] or steps[0][0] == 2
    crank, steps = dyad_order(WATT_LIKE)
    assert len(steps) == WATT_LIKE.num_joints - 4


def test_two_degrees_of_freedom_is_reported_not_animated(tmp_path):
    five_bar = Linkage([[200, 400], [230, 320], [400, 250], [560, 320], [600, 400]],
                       [(0, 1), (1, 2), (2, 3), (3, 4)], [0, 4])
    with pytest.raises(LinknetError, match="2 degrees of freedom"):
        animate_file(_write_recognition(tmp_path, five_bar), tmp_path / "f.gif")
    assert not (tmp_path / "f.gif").exists() and not (tmp_path / "f.csv").exists()


def test_bad_crank_is_named(tmp_path):
    rec = _write_recognition(tmp_path, CRANK_ROCKER)
    with pytest.raises(LinknetError, match="m.json: crank \\(1, 2\\) is not a link from a ground pivot"):
        animate_file(rec, tmp_path / "m.gif", crank="1,2")
    with pytest.raises(LinknetError, match="not one of the solution's 4 joints"):
        animate_file(rec, tmp_path / "m.gif", crank="0,9")
    with pytest.raises(LinknetError, match="--crank takes 'G,M'"):
        animate_file(rec, tmp_path / "m.gif", crank="0-1")
    # the crank may be given either way round
    anim = animate_file(rec, tmp_path / "m.gif", crank="1,0", max_frames=8)
    assert anim.motion.crank == (0, 1)


def test_rocker_reports_its_dead_points(tmp_path):
    double_rocker = Linkage([[200, 400], [150, 250], [450, 200], [600, 400]], [(0, 1), (1, 2), (2, 3)], [0, 3])
    anim = animate_file(_write_recognition(tmp_path, double_rocker), tmp_path / "r.gif", max_frames=16)
    assert Image.open(anim.gif_path).n_frames == 2 * 9 - 2  # 9 poses there, 7 back between the ends
    assert "rocks over" in anim.summary and "dead points at" in anim.summary
    angles = np.loadtxt(anim.csv_path, delimiter=",", skiprows=1)[:, 0]
    lo, hi = np.degrees(anim.motion.range)
    assert np.isclose(angles.min(), lo, atol=1e-4) and np.isclose(angles.max(), hi, atol=1e-4)


def test_background_found_beside_the_json(tmp_path, monkeypatch):
    rec = _write_recognition(tmp_path, CRANK_ROCKER)
    Image.new("RGB", (800, 600), (250, 0, 0)).save(tmp_path / "m.png")
    monkeypatch.chdir(tmp_path.parent)  # the JSON names the image as given, relative to nowhere now
    data = json.loads(rec.read_text())
    data["image"] = "m.png"
    rec.write_text(json.dumps(data))
    anim = animate_file(rec, tmp_path / "m.gif", max_frames=4)
    first = np.asarray(Image.open(anim.gif_path).convert("RGB"))
    assert first[5, 5, 0] > 200 and first[5, 5, 1] < 180  # the red page, faded, not white paper


@pytest.mark.parametrize("family,seed", [("fourbar-crank-rocker", 3), ("watt1", 3), ("stephenson3", 1),
                                         ("jansen", 3)])
def test_generated_mechanisms_keep_their_bar_lengths(family, seed):
    from linknet.mechanics.generator import random_mechanism

    mech = random_mechanism(np.random.default_rng(seed), family=family, partial_prob=0.0, extra_point_prob=0.0)
    assert_moves_rigidly(simulate(mech.linkage, mech.crank))


def assert_moves_rigidly(motion):
    """Every bar keeps its drawn length within 1e-6 of it at every pose; ground stays put; the
    motion passes through the drawn pose (the assembly branch of the drawing)."""
    lk = motion.linkage
    assert motion.moving and len(motion.angles) > 20, motion.message
    e = np.asarray(lk.edges)
    pos = motion.positions
    lengths = np.linalg.norm(pos[:, e[:, 0]] - pos[:, e[:, 1]], axis=2)
    assert np.all(np.abs(lengths - lk.link_lengths()) <= 1e-6 * lk.link_lengths())
    assert np.allclose(pos[:, list(lk.ground)], lk.joints[list(lk.ground)])
    assert np.abs(pos[motion.drawn_index] - lk.joints).max() < 1e-9


def test_pylinkage_moves_a_six_bar_on_linknet_branch():
    pytest.importorskip("pylinkage")
    from linknet.mechanics.generator import random_mechanism

    mech = random_mechanism(np.random.default_rng(3), family="watt1", partial_prob=0.0, extra_point_prob=0.0)
    lk = mech.linkage
    pl_linkage, order = to_pylinkage(lk, crank=mech.crank)
    poses = np.zeros((90, lk.num_joints, 2))
    for t, pose in enumerate(pl_linkage.step(iterations=90)):
        poses[t, order] = pose
    motion = simulate(lk, mech.crank, steps=360)
    assert motion.full_rotation
    # every pylinkage pose is one of linknet's poses: the same motion on the same assembly branch
    nearest = np.abs(poses[:, None] - motion.positions[None]).max(axis=(2, 3)).min(axis=1)
    assert nearest.max() < 1e-6 * lk.link_lengths().min()


def test_outputs_never_overwrite_the_json_or_its_image(tmp_path):
    """The GIF and CSV are checked against the recognition file and the picture drawn under the
    motion (a GIF input recognized beside its JSON) before anything is simulated or written."""
    rec = _write_recognition(tmp_path, CRANK_ROCKER)
    data = json.loads(rec.read_text())
    data["image"] = "m.gif"  # recognize was given a GIF: the default NAME.gif is the input
    rec.write_text(json.dumps(data))
    Image.new("RGB", (800, 600), (250, 0, 0)).save(tmp_path / "m.gif")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    for gif, fault in ((tmp_path / "m.gif", "m.gif: the output .* would overwrite this input"),
                       (rec, "m.json: the output .* would overwrite this input"),
                       (tmp_path / "x.csv", "x.csv: would be written twice"),
                       (tmp_path, "is a folder, cannot write a file there")):
        with pytest.raises(LinknetError, match=fault):
            animate_file(rec, gif)
    with pytest.raises(LinknetError, match="would overwrite this input"):
        animate_linkage(CRANK_ROCKER, np.zeros((600, 800, 3), np.uint8), tmp_path / "m.gif", source=tmp_path / "m.gif")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
