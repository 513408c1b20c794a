"""``linknet serve``'s JSON API with the framework's test client: upload, every correction kind
re-solved with the corrections held fixed, motion, every export, and every bad input answered
with a 4xx and a one-line reason while the session goes on."""

import io
import json
import os
import struct
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

pytest.importorskip("fastapi", reason="the web extra is not installed")
from fastapi.testclient import TestClient  # noqa: E402

from linknet.data.labels import read_label  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.interface.web import session as web_session  # noqa: E402
from linknet.interface.web.app import create_app  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "linknet" / "examples"
SKETCH = (EXAMPLES / "sketch.png").read_bytes()


@pytest.fixture(scope="module")
def model():
    return load_default_model("sketch")


@pytest.fixture()
def client(model, tmp_path):
    return TestClient(create_app(model, tmp_path / "work"))


def upload(client, *files, status=200):
    r = client.post("/api/sessions", files=[("files", (name, data, "application/octet-stream")) for name, data in files])
    assert r.status_code == status, r.text
    return r.json()


def fix(client, sid, status=200, **body):
    r = client.post(f"/api/sessions/{sid}/corrections", json=body)
    assert r.status_code == status, r.text
    return r.json()


def top_edges(view):
    """The top answer's edges in session joint ids."""
    s = view["solutions"][0]
    cj = s["candidate_joints"]
    return {tuple(sorted((cj[i], cj[j]))) for i, j in s["edges"]}


def top_ground(view):
    s = view["solutions"][0]
    return {s["candidate_joints"][g] for g in s["ground"]}


def _png(width, height) -> bytes:
    """A PNG whose header claims ``width`` x ``height``."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b""))


def test_upload_a_bundled_example_knows_its_label(client):
    v = upload(client, ("sketch.png", SKETCH))
    assert len(v["id"]) >= 22 and v["width"] == 800 and v["height"] == 600
    assert v["min_steps"] == 0 and v["correct"] and v["steps"] == 0
    assert 1 <= len(v["solutions"]) <= 5 and v["solutions"][0]["rank"] == 1
    r = client.get(f"/api/sessions/{v['id']}/image")
    assert r.status_code == 200 and Image.open(io.BytesIO(r.content)).size == (800, 600)
    assert client.get(f"/api/sessions/{v['id']}").json()["solutions"] == v["solutions"]


def test_every_correction_is_held_by_the_re_solve(client):
    v = upload(client, ("sketch.png", SKETCH))
    sid, truth_edges = v["id"], top_edges(v)
    joint = v["solutions"][0]["candidate_joints"][0]
    spot = next(j for j in v["joints"] if j["id"] == joint)
    # delete a joint: it is gone from candidates and answers; add it back where it was: the truth
    w = fix(client, sid, kind="delete_joint", joint=joint)
    assert joint not in {j["id"] for j in w["joints"]} and all(joint not in s["candidate_joints"] for s in w["solutions"])
    assert not w["correct"] and w["steps"] == 1
    w = fix(client, sid, kind="add_joint", x=spot["x"] + 3, y=spot["y"] - 2)
    assert w["correct"] and w["remaining_steps"] == 0 and top_edges(w) == truth_edges and w["steps"] == 2
    assert w["resolve_ms"] < 1000
    # remove a connection of the answer: no answer has it
    edge = sorted(truth_edges)[0]
    w = fix(client, sid, kind="remove_edge", i=edge[0], j=edge[1])
    assert all(edge not in {tuple(sorted((s["candidate_joints"][a], s["candidate_joints"][b]))) for a, b in s["edges"]}
               for s in w["solutions"])
    w = fix(client, sid, kind="add_edge", i=edge[1], j=edge[0])
    assert edge in top_edges(w) and w["correct"]
    # a connection the user adds (two joints of the answer not on one body) is in every answer
    cj = w["solutions"][0]["candidate_joints"]
    new = next(tuple(sorted((a, b))) for a in cj for b in cj if a < b and (a, b) not in truth_edges)
    w = fix(client, sid, kind="add_edge", i=new[0], j=new[1])
    assert all(new in {tuple(sorted((s["candidate_joints"][a], s["candidate_joints"][b]))) for a, b in s["edges"]}
               for s in w["solutions"])
    w = fix(client, sid, kind="undo")
    assert w["correct"] and w["steps"] == 4
    # move a joint: it lands where it was dropped, still in the answer
    w = fix(client, sid, kind="move_joint", joint=joint, x=spot["x"] + 6, y=spot["y"] + 4)
    moved = next(j for j in w["joints"] if j["id"] == joint)
    assert (moved["x"], moved["y"]) == (spot["x"] + 6, spot["y"] + 4) and joint in w["solutions"][0]["candidate_joints"]
    # ground: an unmarked pivot is ground in no answer; a marked joint is ground in every one
    pivot = sorted(top_ground(w))[0]
    w = fix(client, sid, kind="unmark_ground", joint=pivot)
    assert all(pivot not in {s["candidate_joints"][g] for g in s["ground"]} for s in w["solutions"])
    w = fix(client, sid, kind="mark_ground", joint=pivot)
    assert all(pivot in {s["candidate_joints"][g] for g in s["ground"]} for s in w["solutions"])
    assert w["step_log"] == ["delete_joint", "add_joint", "remove_edge", "add_edge", "move_joint",
                             "unmark_ground", "mark_ground"]


def test_a_new_joint_gets_the_body_detectors_connections(client):
    v = upload(client, ("sketch.png", SKETCH))
    sid = v["id"]
    a = v["solutions"][0]["joints"][0]
    b = v["solutions"][0]["joints"][1]
    # a joint in the middle of nowhere: accepted, held in (so the answer cannot be valid without edges)
    w = fix(client, sid, kind="add_joint", x=20.0, y=20.0)
    new = max(j["id"] for j in w["joints"])
    assert next(j for j in w["joints"] if j["id"] == new)["user"]
    assert w["steps"] == 1 and w["solutions"]
    # a point on a drawn bar between two pins: g2 scores its pairs like any candidate's
    w = fix(client, sid, kind="add_joint", x=(a[0] + b[0]) / 2, y=(a[1] + b[1]) / 2)
    assert w["steps"] == 2


def test_motion_and_exports(client, tmp_path):
    v = upload(client, ("sketch.png", SKETCH))
    sid = v["id"]
    m = client.get(f"/api/sessions/{sid}/motion").json()
    assert m["moving"] and "crank" in m["message"] and len(m["frames"]) >= 36
    assert np.asarray(m["frames"]).shape[1:] == (len(v["solutions"][0]["joints"]), 2)
    g, j = m["cranks"][-1]
    m2 = client.get(f"/api/sessions/{sid}/motion", params={"crank": f"{g},{j}"}).json()
    assert m2["crank"] == [g, j]
    r = client.get(f"/api/sessions/{sid}/motion", params={"crank": "0,0"})
    assert r.status_code == 400 and "crank" in r.json()["error"]
    out = {}
    for kind in ("json", "png", "gif", "csv", "py", "label"):
        r = client.get(f"/api/sessions/{sid}/export/{kind}")
        assert r.status_code == 200, (kind, r.text)
        out[kind] = r.content
    data = json.loads(out["json"])
    assert {"image", "width", "height", "candidates", "solutions"} <= set(data) and data["solutions"][0]["rank"] == 1
    assert Image.open(io.BytesIO(out["gif"])).n_frames > 10
    assert out["csv"].startswith(b"crank_angle_deg,x0,y0")
    assert b"import pylinkage" in out["py"]
    (tmp_path / "l.json").write_bytes(out["label"])
    label = read_label(tmp_path / "l.json")
    assert label.linkage.num_joints == len(v["solutions"][0]["joints"]) and label.image == "images/sketch.png"
    # the exported JSON is itself an upload: the same answers, no image needed
    w = upload(client, ("sketch.json", out["json"]))
    assert not w["has_image"] and w["solutions"][0]["edges"] == v["solutions"][0]["edges"]
    assert client.get(f"/api/sessions/{w['id']}/image").status_code == 404
    assert fix(client, w["id"], kind="delete_joint", joint=w["solutions"][0]["candidate_joints"][0])["steps"] == 1
    # with a label beside it the page knows the minimum too
    u = upload(client, ("sketch.json", out["json"]), ("truth.json", (EXAMPLES / "labels" / "sketch.json").read_bytes()))
    assert u["min_steps"] == 0 and u["correct"]
    # an answer's tracer (a coupler point on its first body) goes into the label, the CSV, the JSON
    top = data["solutions"][0]
    a, b = top["bodies"][0][:2]
    point = (np.asarray(top["joints"][a]) + np.asarray(top["joints"][b])) / 2 + [0.0, 12.0]
    top.update(extra_points=[point.round(2).tolist()], extra_point_bodies=[0])
    t = upload(client, ("traced.json", json.dumps(data).encode()))
    exported = {kind: client.get(f"/api/sessions/{t['id']}/export/{kind}").content for kind in ("json", "csv", "label")}
    assert json.loads(exported["json"])["solutions"][0]["extra_points"] == [point.round(2).tolist()]
    assert exported["csv"].splitlines()[0].endswith(b",xt0,yt0")
    (tmp_path / "t.json").write_bytes(exported["label"])
    assert read_label(tmp_path / "t.json").extra_points.round(2).tolist() == [point.round(2).tolist()]


def test_bad_inputs_are_one_line_4xx_and_lose_nothing(client, monkeypatch):
    v = upload(client, ("sketch.png", SKETCH))
    sid = v["id"]
    bad = {
        "notes.png": b"this is no image",
        "empty.png": b"",
        "cut.png": SKETCH[: len(SKETCH) // 3],
        "huge.png": _png(9000, 9000),
        "result.json": b'{"joints": 3}',
        "broken.json": b'{"candidates": [',
    }
    for name, data in bad.items():
        r = client.post("/api/sessions", files=[("files", (name, data, "application/octet-stream"))])
        assert 400 <= r.status_code < 500, (name, r.text)
        err = r.json()["error"]
        assert name in err and "\n" not in err and "Traceback" not in err, err
    monkeypatch.setattr(web_session, "MAX_UPLOAD_BYTES", 1000)
    r = client.post("/api/sessions", files=[("files", ("sketch.png", SKETCH, "image/png"))])
    assert r.status_code == 400 and "over the limit" in r.json()["error"]
    assert client.post("/api/sessions", files=[]).status_code == 400
    assert client.post("/api/sessions", files=[("files", ("a.json", (EXAMPLES / "labels" / "sketch.json").read_bytes(),
                                                           "application/json"))]).status_code == 400
    # corrections that name what does not exist
    for body in ({"kind": "delete_joint", "joint": 999}, {"kind": "move_joint", "joint": -1, "x": 1, "y": 1},
                 {"kind": "add_edge", "i": 0, "j": 0}, {"kind": "remove_edge", "i": 0, "j": 999},
                 {"kind": "add_joint", "x": 5000, "y": 5}, {"kind": "add_joint", "x": "left"},
                 {"kind": "explode"}, {"kind": "mark_ground", "joint": "x"}):
        r = client.post(f"/api/sessions/{sid}/corrections", json=body)
        assert r.status_code == 400 and "\n" not in r.json()["error"], (body, r.text)
    assert client.post(f"/api/sessions/{sid}/corrections", content=b"[not json").status_code == 400
    r = client.get(f"/api/sessions/{sid}/export/tar")
    assert r.status_code == 400 and "unknown export" in r.json()["error"]
    assert client.get(f"/api/sessions/{sid}/export/json", params={"rank": 99}).status_code == 400
    assert client.post(f"/api/sessions/{sid}/corrections", json={"kind": "undo"}).status_code == 400
    for unknown in ("nope", "A" * 24, "../../etc"):
        assert client.get(f"/api/sessions/{unknown}").status_code == 404
    # nothing done was lost: the session is as it was
    assert client.get(f"/api/sessions/{sid}").json()["solutions"] == v["solutions"]


def test_sessions_are_separate_survive_a_restart_and_are_cleaned_up(model, tmp_path):
    work = tmp_path / "work"
    client = TestClient(create_app(model, work))
    a = upload(client, ("sketch.png", SKETCH))
    b = upload(client, ("sketch.png", SKETCH))
    assert a["id"] != b["id"] and sorted(p.name for p in work.iterdir()) == sorted([a["id"], b["id"]])
    fix(client, a["id"], kind="delete_joint", joint=a["solutions"][0]["candidate_joints"][0])
    assert client.get(f"/api/sessions/{b['id']}").json()["steps"] == 0
    # a new server on the same work folder finds the session as it was left
    again = TestClient(create_app(model, work))
    assert again.get(f"/api/sessions/{a['id']}").json()["steps"] == 1
    # folders untouched for longer than the limit go at start
    old = time.time() - 13 * 3600
    for p in [work / b["id"], *(work / b["id"]).iterdir()]:
        os.utime(p, (old, old))
    (work / "not-a-session").mkdir()
    fresh = TestClient(create_app(model, work, max_age_hours=12))
    assert fresh.get(f"/api/sessions/{b['id']}").status_code == 404
    assert (work / a["id"]).is_dir() and (work / "not-a-session").is_dir()


def test_the_page_is_served_with_nothing_from_the_network(client):
    page = client.get("/").text
    assert "<svg" in page and "/static/app.js" in page
    for name in ("app.js", "app.css"):
        r = client.get(f"/static/{name}")
        assert r.status_code == 200
        assert "http://" not in r.text.replace("http://www.w3.org/2000/svg", "") and "https://" not in r.text


def test_the_serve_command_parses_and_binds_this_machine_by_default():
    from linknet.interface.cli import build_parser

    args = build_parser().parse_args(["serve", "--port", "8123"])
    assert args.func.__name__ == "_cmd_serve" and args.host == "127.0.0.1" and args.port == 8123


def _recognition(joints, edges, ground) -> bytes:
    from linknet.candidates import Candidates, Solution, recognition_json
    from linknet.mechanics.linkage import Linkage

    n = len(joints)
    cands = Candidates(joints, np.ones(n), edges, np.ones(len(edges)))
    sol = Solution(Linkage(joints, edges, ground), tuple(range(n)), True)
    return json.dumps(recognition_json("drawn.png", 800, 600, cands, [sol])).encode()


def test_dof_0_or_2_is_said_plainly_not_animated(client):
    five_bar = _recognition([[100, 400], [150, 250], [350, 200], [550, 250], [600, 400]],
                            [(0, 1), (1, 2), (2, 3), (3, 4)], [0, 4])
    v = upload(client, ("five_bar.json", five_bar))
    m = client.get(f"/api/sessions/{v['id']}/motion").json()
    assert not m["moving"] and m["dof"] == 2 and "2 degrees of freedom" in m["message"] and "frames" not in m
    r = client.get(f"/api/sessions/{v['id']}/export/gif")
    assert r.status_code == 400 and "degrees of freedom" in r.json()["error"]
    truss = _recognition([[100, 400], [300, 100], [500, 400]], [(0, 1), (0, 2), (1, 2)], [0, 2])
    m = client.get(f"/api/sessions/{upload(client, ('truss.json', truss))['id']}/motion").json()
    assert not m["moving"] and "0 degrees of freedom" in m["message"]


def test_without_the_web_extra_serve_says_so_in_one_line(monkeypatch, capsys):
    import sys

    from linknet.interface.cli import main

    monkeypatch.setitem(sys.modules, "uvicorn", None)  # import uvicorn now raises ImportError
    assert main(["serve", "--port", "8124"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("linknet: error: linknet serve needs the web extra") and "\n" not in err


def test_a_link_read_dashed_stays_a_frame_link_for_the_re_solve(tmp_path):
    # the recognizer marks pairs drawn dashed (Candidates.edge_frame); a correction's re-solve
    # must take them the same way, so the state keeps the mark (a user's own connection is free)
    from linknet.candidates import Candidates

    joints = [[100.0, 300.0], [140.0, 200.0], [300.0, 180.0], [320.0, 320.0]]
    edges = [(0, 1), (0, 3), (1, 2), (2, 3)]
    cands = Candidates(joints, np.ones(4), edges, np.ones(4), np.full(4, 0.9), np.full(4, 0.8),
                       [False, True, False, False])
    state = {"ground": {}}
    web_session._set_candidates(state, cands)
    session = web_session.Session(tmp_path, state, None)
    again, _, _ = session.candidates()
    assert again.edge_frame.tolist() == [False, True, False, False]
    state["edges"][1]["user"] = True
    assert session.candidates()[0].edge_frame.tolist() == [False, False, False, False]


def test_the_re_solve_scores_edges_as_the_recognizer_does(model, tmp_path):
    # the shipped sketch model scores each edge given its joints (optimizer.edge_evidence):
    # a correction's re-solve must too, from the same calibration; without a model, as stored
    from linknet.candidates import Candidates

    assert model.config.optimizer.edge_evidence == "conditional" and model.calibration.pairs_given_joints
    joints = [[100.0, 300.0], [140.0, 200.0], [300.0, 180.0], [320.0, 320.0]]
    edges = [(0, 1), (1, 2), (2, 3)]
    cands = Candidates(joints, np.ones(4), edges, [0.5, 1.0, 2.0], np.full(4, 0.9), np.full(3, 0.8))
    state = {"ground": {}}
    web_session._set_candidates(state, cands)
    again, _, _ = web_session.Session(tmp_path, state, model).candidates()
    assert again.edge_given_joints == pytest.approx(model.calibration.pairs_given_joints([0.5, 1.0, 2.0]))
    assert web_session.Session(tmp_path, state, None).candidates()[0].edge_given_joints is None



def test_the_re_solve_reads_the_ground_symbols_as_the_recognizer_does(model, tmp_path):
    # the model's ground detector gives each joint its probability of being a ground pivot;
    # the session keeps the recognizer's, reads a new or moved joint's from the drawing, and the
    # re-solve's candidates carry them (the exact search's ground evidence)
    from linknet.pipeline import ground_probabilities

    assert model.ground is not None
    session = web_session.Session.create(tmp_path / "s", [("sketch.png", SKETCH)], model)
    cands, alive, _ = session.candidates()
    xy = np.array([[session.state["joints"][k]["x"], session.state["joints"][k]["y"]] for k in alive])
    assert cands.ground_probability == pytest.approx(ground_probabilities(model, session.prepared(), xy), abs=1e-5)
    truth = read_label(EXAMPLES / "labels" / "sketch.json").linkage
    pivot = truth.joints[truth.ground[0]]
    free = truth.joints[[j for j in range(truth.num_joints) if j not in truth.ground][0]]
    k = alive[0]
    for place, more in ((pivot, True), (free, False)):  # a joint moved onto a drawn pivot, then off it
        session.correct("move_joint", joint=k, x=float(place[0]), y=float(place[1]))
        moved = session.candidates()[0].ground_probability[session.candidates()[1].index(k)]
        assert (moved > 0.5) == more
    # a reloaded session holds them too; without a model there are none
    again = web_session.Session.load(tmp_path / "s", model)
    assert again.candidates()[0].ground_probability == pytest.approx(session.candidates()[0].ground_probability)
    web_session._set_candidates(state := {"ground": {}}, cands)
    assert web_session.Session(tmp_path, state, None).candidates()[0].ground_probability == pytest.approx(
        cands.ground_probability)
