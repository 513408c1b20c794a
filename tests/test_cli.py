"""The ``linknet`` command's recognize / animate / export: one line per bad input, the others
still processed, coordinates in the input's pixels, animations and pylinkage scripts; no output
ever overwrites an input, and every fault of the user's is one line (never a traceback)."""

import json
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from linknet.candidates import Candidates, Solution, recognition_json
from linknet.interface.cli import main
from linknet.mechanics.linkage import Linkage


def _png_header_only(path: Path, width: int, height: int) -> Path:
    """A PNG whose header claims ``width`` x ``height`` (and a token of pixel data)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))
                     + chunk(b"IEND", b""))
    return path


@pytest.fixture(scope="module")
def figure():
    """A generated four-bar figure (800 x 600) and its linkage."""
    from linknet.data.render import render
    from linknet.mechanics.generator import random_mechanism

    rng = np.random.default_rng(7)
    mech = random_mechanism(rng, family="fourbar-crank-rocker", partial_prob=0.0, extra_point_prob=0.0)
    r = render(mech, "capsule_classic", rng)
    return r.image, r.linkage


@pytest.fixture(scope="module")
def untrained_checkpoint(tmp_path_factory):
    """A real checkpoint of an untrained model: loads, finds nothing (for input-handling tests)."""
    from linknet.config import load_config
    from linknet.pipeline import Model, save_model
    from linknet.vision.bodies import BodyDetector
    from linknet.vision.joints import build_joint_detector

    cfg = load_config(overrides={"optimizer.runs": 1})
    model = Model(cfg, build_joint_detector(cfg.joints, cfg.features), BodyDetector("dg"))
    return save_model(model, tmp_path_factory.mktemp("ckpt") / "untrained.pt")


@pytest.fixture
def label_as_vision(monkeypatch, figure):
    """The vision stages (g1-h2) replaced by the figure's label, at working scale (800 x 600),
    plus two false joints and five false connections; the optimizer and all after it are real."""
    _, lk = figure
    n = lk.num_joints
    joints = np.concatenate([lk.joints, [[60.0, 60.0], [740.0, 70.0]]])
    false = {(0, 2): 0.3, (1, 3): 0.2, (3, n): 0.4, (1, n + 1): 0.3, (n, n + 1): 0.2}
    edges = sorted(set(lk.edges) | set(false))
    cands = Candidates(joints, np.r_[np.ones(n), 0.4, 0.3], edges, [false.get(e, 1.0) for e in edges])

    def fake(stages, grey):
        assert grey.shape == (600, 800)  # every input reaches the detectors at working scale
        return cands.joints, cands.joint_confidence, cands.edges, cands.edge_confidence
    monkeypatch.setattr("linknet.pipeline.vision_stages", fake)
    return lk


def _errors(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("linknet: error:")]


def test_bad_inputs_one_line_each_and_the_others_still_processed(tmp_path, capsys, figure, label_as_vision,
                                                                  untrained_checkpoint):
    rgb, lk = figure
    good = tmp_path / "good.png"
    Image.fromarray(rgb).resize((1600, 1200), Image.Resampling.LANCZOS).save(good)  # an upscaled copy
    (tmp_path / "empty.png").write_bytes(b"")
    whole = (tmp_path / "whole.png")
    Image.fromarray(rgb).save(whole)
    (tmp_path / "truncated.png").write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    (tmp_path / "notes.png").write_text("a shopping list, not a picture\n")
    _png_header_only(tmp_path / "huge.png", 20000, 20000)
    bad = {"missing.png": "no such file", "empty.png": "empty file", "truncated.png": "truncated",
           "notes.png": "not an image file", "huge.png": "image too large"}
    files = [str(tmp_path / n) for n in ("missing.png", "empty.png", "truncated.png", "notes.png", "huge.png")]
    out = tmp_path / "out"
    rc = main(["recognize", *files[:3], str(good), *files[3:], "--out", str(out),
               "--checkpoint", str(untrained_checkpoint), "--set", "optimizer.runs=1"])
    captured = capsys.readouterr()
    assert rc == 1
    errors = _errors(captured.err)
    assert len(errors) == len(bad) == len(captured.err.strip().splitlines())
    for name, fault in bad.items():  # in the order the workers finish (one per core by default)
        line, = [line for line in errors if line.startswith(f"linknet: error: {tmp_path / name}: ")]
        assert fault in line, line
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml", "good.json", "good.png", "records"]
    data = json.loads((out / "good.json").read_text())
    assert (data["image"], data["width"], data["height"]) == (str(good), 1600, 1200)
    top = data["solutions"][0]
    # coordinates are the input's pixels: the label's joints scaled by 2 (pixel centres aligned)
    expected = (lk.joints + 0.5) * 2 - 0.5
    joints = np.asarray(top["joints"])
    assert len(joints) == lk.num_joints
    assert np.abs(np.sort(joints, axis=0) - np.sort(expected, axis=0)).max() < 0.02
    cand = np.asarray(data["candidates"]["joints"])
    assert np.abs(cand[: lk.num_joints, :2] - expected).max() < 0.02
    assert f"{good}: 4 joints, 4 bodies" not in captured.out  # (3 bars and a frame: 3 bodies)
    assert f"{good}: 4 joints, 3 bodies, ground" in captured.out
    assert Image.open(out / "good.png").size[1] == 1200


def test_output_is_spec_section_2(tmp_path, capsys, figure, label_as_vision, untrained_checkpoint):
    rgb, lk = figure
    Image.fromarray(rgb).save(tmp_path / "f.png")
    assert main(["recognize", str(tmp_path / "f.png"), "--out", str(tmp_path / "o"),
                 "--checkpoint", str(untrained_checkpoint), "--set", "optimizer.runs=2"]) == 0
    data = json.loads((tmp_path / "o" / "f.json").read_text())
    assert {"image", "width", "height", "candidates", "solutions"} <= set(data)
    assert all(len(j) == 3 for j in data["candidates"]["joints"])
    assert all(len(e) == 3 and e[0] < e[1] for e in data["candidates"]["edges"])
    sols = data["solutions"]
    assert [s["rank"] for s in sols] == list(range(1, len(sols) + 1)) and len(sols) >= 5
    distinct = {frozenset(map(tuple, (np.asarray(s["joints"])[np.asarray(s["edges"])]).round(1).reshape(-1, 4)
                          .tolist())) for s in sols}
    assert len(distinct) == len(sols)
    for s in sols:
        assert set(s) >= {"rank", "joints", "edges", "bodies", "ground", "feasible", "objectives"}
        lk_s = Linkage(s["joints"], [tuple(e) for e in s["edges"]], s["ground"])
        assert [list(b) for b in lk_s.bodies] == s["bodies"]
        assert set(s["objectives"]) == {"joint_likelihood", "connection_likelihood", "residual_joints",
                                        "residual_connections", "feasibility"}
    top = sols[0]
    assert top["feasible"] and len(top["ground"]) == 2
    # the resolved config is written beside the outputs, with the --set override
    from linknet.config import config_to_dict, load_config
    from linknet.pipeline import load_model

    written = load_config(tmp_path / "o" / "config.yaml")
    assert written.optimizer.runs == 2
    expected = config_to_dict(load_model(untrained_checkpoint).config)
    expected["optimizer"]["runs"] = 2
    assert config_to_dict(written) == expected
    assert not [p for p in (tmp_path / "o").iterdir() if p.name.startswith(".")]  # no temp files left


def test_recognize_a_folder_on_two_workers_then_resume(tmp_path, capsys, figure, label_as_vision,
                                                      untrained_checkpoint):
    rgb, _ = figure
    (tmp_path / "figs").mkdir()
    for k in range(3):
        Image.fromarray(rgb).save(tmp_path / "figs" / f"f{k}.png")
    (tmp_path / "figs" / "notes.txt").write_text("not an image, and not picked up")
    argv = ["recognize", str(tmp_path / "figs"), "--out", str(tmp_path / "o"), "--checkpoint",
            str(untrained_checkpoint), "--set", "optimizer.runs=1", "--workers", "2"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "3 images in 2 local processes" in out and "3 done, 0 skipped" in out
    first = {p.name: p.read_bytes() for p in (tmp_path / "o").glob("f*.json")}
    assert sorted(first) == ["f0.json", "f1.json", "f2.json"]
    assert main(argv) == 0
    assert "0 done, 3 skipped" in capsys.readouterr().out
    (tmp_path / "o" / "f1.json").unlink()  # as a killed run leaves it: the image not finished
    assert main(argv[:-2]) == 0  # now in this process
    assert "1 done, 2 skipped" in capsys.readouterr().out
    assert main([*argv, "--force"]) == 0
    assert "3 done, 0 skipped" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in (tmp_path / "o").glob("f*.json")} == first


def test_recognize_and_animate_in_one_call(tmp_path, capsys, figure, label_as_vision, untrained_checkpoint):
    rgb, lk = figure
    Image.fromarray(rgb).save(tmp_path / "f.png")
    assert main(["recognize", str(tmp_path / "f.png"), "--out", str(tmp_path / "o"), "--animate",
                 "--checkpoint", str(untrained_checkpoint), "--set", "optimizer.runs=1"]) == 0
    out = capsys.readouterr().out
    assert "turns fully" in out and "f.gif" in out
    gif = Image.open(tmp_path / "o" / "f.gif")
    assert gif.n_frames > 10
    paths = np.loadtxt(tmp_path / "o" / "f.csv", delimiter=",", skiprows=1)
    assert paths.shape == (360, 1 + 2 * lk.num_joints)
    # the drawn pose is the first row, in the input's pixels
    top = json.loads((tmp_path / "o" / "f.json").read_text())["solutions"][0]
    assert np.abs(paths[0, 1:].reshape(-1, 2) - np.asarray(top["joints"])).max() < 0.01


def test_bad_crank_and_settings_are_one_line(tmp_path, capsys, untrained_checkpoint):
    Image.new("L", (800, 600), 255).save(tmp_path / "x.png")
    for argv, fault in ((["--crank", "a,b"], "--crank takes 'G,M'"),
                        (["--set", "joints.method=svm"], "only the optimizer's settings"),
                        (["--set", "optimizer.runs=two"], "optimizer.runs' must be an integer")):
        rc = main(["recognize", str(tmp_path / "x.png"), "--out", str(tmp_path / "o"),
                   "--checkpoint", str(untrained_checkpoint), *argv])
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1 and fault in err, err


def test_checkpoint_of_another_version(tmp_path, capsys, untrained_checkpoint):
    state = torch.load(untrained_checkpoint, weights_only=True)
    state["version"] = 0
    torch.save(state, tmp_path / "old.pt")
    Image.new("L", (800, 600), 255).save(tmp_path / "x.png")
    rc = main(["recognize", str(tmp_path / "x.png"), "--out", str(tmp_path / "o"), "--checkpoint",
               str(tmp_path / "old.pt")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert err[0].startswith(f"linknet: error: {tmp_path / 'old.pt'}: checkpoint version 0 does not match")


def test_subprocess_reports_without_traceback(tmp_path, untrained_checkpoint):
    Image.new("RGB", (1200, 900), "white").save(tmp_path / "blank.png")
    (tmp_path / "empty.jpg").write_bytes(b"")
    _png_header_only(tmp_path / "huge.png", 20000, 20000)
    files = [tmp_path / "blank.png", tmp_path / "missing.png", tmp_path / "empty.jpg", tmp_path / "huge.png"]
    proc = subprocess.run([sys.executable, "-m", "linknet", "recognize", *map(str, files), "--out",
                           str(tmp_path / "o"), "--checkpoint", str(untrained_checkpoint)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr  # (the message kept: this failed once, unexplained)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == len(files), proc.stderr
    # one line per input, in the order the workers finish (one per core by default)
    for f, fault in zip(files, ("no linkage found", "no such file", "empty file", "too large")):
        line, = [line for line in lines if line.startswith(f"linknet: error: {f}: ")]
        assert fault in line, line


def _recognition_file(folder: Path, linkage: Linkage, name: str) -> Path:
    cands = Candidates(linkage.joints, np.ones(linkage.num_joints))
    data = recognition_json(str(folder / f"{name}.png"), 800, 600, cands, [Solution(linkage, feasible=True)])
    path = folder / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


def test_animate_and_export_commands(tmp_path, capsys):
    pytest.importorskip("pylinkage")
    from linknet.mechanics.generator import random_mechanism

    watt = random_mechanism(np.random.default_rng(3), family="watt1", partial_prob=0.0, extra_point_prob=0.0)
    rec = _recognition_file(tmp_path, watt.linkage, "watt")
    assert main(["animate", str(rec), "--out", str(tmp_path / "w.gif"), "--frames", "12"]) == 0
    assert Image.open(tmp_path / "w.gif").n_frames == 12
    assert "turns fully" in capsys.readouterr().out and (tmp_path / "w.csv").is_file()
    assert main(["export", str(rec)]) == 0
    script = (tmp_path / "watt.pylinkage.py").read_text()
    namespace = {}
    exec(compile(script, "watt.pylinkage.py", "exec"), namespace)
    poses = list(namespace["linkage"].step(iterations=20))
    assert len(poses) == 20 and len(poses[0]) == watt.linkage.num_joints
    # Stephenson III needs a simultaneous solve: no pylinkage model, linknet still moves it
    st3 = random_mechanism(np.random.default_rng(1), family="stephenson3", partial_prob=0.0, extra_point_prob=0.0)
    rec3 = _recognition_file(tmp_path, st3.linkage, "st3")
    capsys.readouterr()
    assert main(["export", str(rec3)]) == 2
    err = capsys.readouterr().err
    assert "st3.json: not expressible in pylinkage" in err and len(err.strip().splitlines()) == 1
    assert main(["animate", str(rec3), "--out", str(tmp_path / "s.gif"), "--frames", "12"]) == 0
    assert "rocks over" in capsys.readouterr().out


def test_animate_reports_dof(tmp_path, capsys):
    truss = Linkage([[100, 400], [200, 250], [300, 400]], [(0, 1), (1, 2)], [0, 2])
    five_bar = Linkage([[200, 400], [230, 320], [400, 250], [560, 320], [600, 400]],
                       [(0, 1), (1, 2), (2, 3), (3, 4)], [0, 4])
    files = [_recognition_file(tmp_path, truss, "truss"), _recognition_file(tmp_path, five_bar, "five")]
    assert main(["animate", *map(str, files)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith(f"linknet: error: {files[0]}: the linkage has 0 degrees of freedom")
    assert err[1].startswith(f"linknet: error: {files[1]}: the linkage has 2 degrees of freedom")
    assert not list(tmp_path.glob("*.gif"))


# --------------------------------------------------------------------------- nothing given is lost

def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("linknet: error: "), err
    return err[0]


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("kind", ["png", "gif", "json", "csv"])
def test_no_output_overwrites_an_input(tmp_path, capsys, monkeypatch, figure, untrained_checkpoint, kind):
    """Each output kind aimed at an input (as given, through another spelling, through a symlink)
    is one line before any work, and every file is left as it was."""
    rgb, lk = figure
    folder = tmp_path / "inplace"
    folder.mkdir()
    Image.fromarray(rgb).save(folder / "fig.png")
    Image.fromarray(rgb).save(folder / "fig.gif")
    rec = _recognition_file(folder, lk, "rec")
    ckpt = ["--checkpoint", str(untrained_checkpoint)]
    monkeypatch.chdir(tmp_path)
    if kind == "png":  # the overlay OUT/NAME.png onto the image, the folder spelt another way
        argv, victim = ["recognize", "inplace/fig.png", "--out", "inplace/../inplace", *ckpt], "inplace/fig.png"
    elif kind == "gif":  # recognize --animate's OUT/NAME.gif onto a GIF input
        argv, victim = ["recognize", "inplace/fig.gif", "--out", "inplace", "--animate", *ckpt], "inplace/fig.gif"
    elif kind == "json":  # the animation onto its own recognition file
        argv, victim = ["animate", "inplace/rec.json", "--out", "inplace/rec.json"], "inplace/rec.json"
    else:  # OUT/NAME.csv is a symlink to the input image
        (tmp_path / "o").mkdir()
        (tmp_path / "o" / "fig.csv").symlink_to(folder / "fig.png")
        argv, victim = ["recognize", "inplace/fig.png", "--out", "o", "--animate", *ckpt], "inplace/fig.png"
    before = _tree(tmp_path)
    assert main(argv) == 2
    line = _one_error(capsys)
    assert line.startswith(f"linknet: error: {victim}: the output ") and "would overwrite this input" in line
    assert _tree(tmp_path) == before
    assert rec.is_file()


def test_export_and_animate_outputs_onto_their_inputs(tmp_path, capsys, figure):
    _, lk = figure
    rec = _recognition_file(tmp_path, lk, "rec")
    Image.new("RGB", (800, 600), "white").save(tmp_path / "paper.gif")
    before = _tree(tmp_path)
    for argv in (["export", str(rec), "--out", str(rec)],
                 ["animate", str(rec), "--out", str(tmp_path / "paper.gif"), "--image", str(tmp_path / "paper.gif")],
                 ["animate", str(rec), "--out", str(tmp_path / "rec.csv")]):  # GIF and CSV one file
        assert main(argv) == 2, argv
        line = _one_error(capsys)
        assert "would overwrite this input" in line or "would be written twice" in line, line
    assert _tree(tmp_path) == before
    assert main(["animate", str(rec), str(rec), "--out", str(tmp_path / "x.gif")]) == 2
    assert "--out names one GIF, for one input only" in _one_error(capsys)


def test_two_inputs_of_one_name_are_refused_before_work(tmp_path, capsys, figure, untrained_checkpoint):
    rgb, _ = figure
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        Image.fromarray(rgb).save(tmp_path / sub / "x.png")
    out = tmp_path / "out"
    assert main(["recognize", str(tmp_path / "a" / "x.png"), str(tmp_path / "b" / "x.png"), "--out", str(out),
                 "--checkpoint", str(untrained_checkpoint)]) == 2
    line = _one_error(capsys)
    assert line == (f"linknet: error: {out / 'x.json'}: would be written for both {tmp_path / 'a' / 'x.png'} "
                    f"and {tmp_path / 'b' / 'x.png'} (give the inputs different names, or separate --out folders)")
    assert not out.exists()


def _tiny_dataset(folder: Path, rgb: np.ndarray, lk: Linkage) -> Path:
    from linknet.data.labels import Label, write_label

    (folder / "images").mkdir(parents=True)
    Image.fromarray(rgb).save(folder / "images" / "a.png")
    write_label(folder / "labels" / "a.json", Label(image="images/a.png", width=800, height=600, linkage=lk))
    return folder


def _labelme_file(folder: Path, rgb: np.ndarray) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(rgb).save(folder / "lm.png")
    shapes = [{"label": "joint", "shape_type": "point", "points": [[100, 100]]},
              {"label": "ground", "shape_type": "point", "points": [[300, 100]]},
              {"label": "link", "shape_type": "line", "points": [[100, 100], [300, 100]]}]
    path = folder / "lm.json"
    path.write_text(json.dumps({"shapes": shapes, "imagePath": "lm.png", "imageWidth": 800, "imageHeight": 600}))
    return path


@pytest.mark.parametrize("command", ["recognize", "animate", "export", "generate", "show", "import-labelme"])
@pytest.mark.parametrize("place", ["an existing file", "under a file", "in /proc"])
def test_unwritable_out_is_one_line(tmp_path, capsys, figure, untrained_checkpoint, command, place):
    rgb, lk = figure
    somefile = tmp_path / "somefile"
    somefile.write_text("kept\n")
    folder_out = command in ("recognize", "generate", "import-labelme")
    if place == "an existing file":
        # a folder --out that is a file; a file --out that is a folder
        out, fault = (somefile, "exists and is not a folder") if folder_out else (tmp_path, "is a folder")
    elif place == "under a file":
        out, fault = somefile / "out" / ("" if folder_out else "x.gif"), "somefile"
    else:
        out, fault = Path("/proc/linknet-test/out") / ("" if folder_out else "x.gif"), "/proc/linknet-test"
    rec = _recognition_file(tmp_path, lk, "rec")
    Image.fromarray(rgb).save(tmp_path / "fig.png")
    inputs = {"recognize": [str(tmp_path / "fig.png"), "--checkpoint", str(untrained_checkpoint)],
              "animate": [str(rec)], "export": [str(rec)], "generate": ["--split", "textbook", "--count", "1"],
              "show": [str(_tiny_dataset(tmp_path / "ds", rgb, lk))],
              "import-labelme": [str(_labelme_file(tmp_path / "lm", rgb))]}[command]
    before = _tree(tmp_path)
    assert main([command, *inputs, "--out", str(out)]) == 2
    line = _one_error(capsys)
    assert fault in line and str(out).rstrip("/").split("/")[1] in line, line
    assert _tree(tmp_path) == before


def test_generate_never_replaces_a_folder_of_other_files(tmp_path, capsys):
    (tmp_path / "project").mkdir()
    (tmp_path / "project" / "thesis.tex").write_text("years of work\n")
    assert main(["generate", "--split", "textbook", "--count", "1", "--out", str(tmp_path / "project")]) == 2
    assert "is no generated dataset; generate replaces its --out folder whole" in _one_error(capsys)
    assert (tmp_path / "project" / "thesis.tex").read_text() == "years of work\n"


def test_generate_the_randomized_family(tmp_path, capsys):
    assert main(["generate", "--split", "randomized", "--out", str(tmp_path / "r")]) == 2
    assert "give --count" in _one_error(capsys)
    assert main(["generate", "--split", "randomized", "--count", "2", "--out", str(tmp_path / "r")]) == 0
    assert sorted(f.name for f in (tmp_path / "r" / "images").iterdir()) == ["randomized_00000.png",
                                                                            "randomized_00001.png"]
    assert main(["show", str(tmp_path / "r"), "--out", str(tmp_path / "sheet.png")]) == 0


def test_import_labelme_into_its_own_folder(tmp_path, capsys, figure):
    """--out the dataset the files came from: the image is kept in place, the label written beside."""
    rgb, _ = figure
    lm = _labelme_file(tmp_path / "ds" / "images", rgb)
    image = (tmp_path / "ds" / "images" / "lm.png").read_bytes()
    assert main(["import-labelme", str(lm), "--out", str(tmp_path / "ds")]) == 0
    assert (tmp_path / "ds" / "images" / "lm.png").read_bytes() == image
    assert json.loads((tmp_path / "ds" / "labels" / "lm.json").read_text())["image"] == "images/lm.png"
    # a LabelMe file where the label would go is an input: refused
    (tmp_path / "ds" / "labels" / "lm.json").unlink()
    lm2 = _labelme_file(tmp_path / "ds" / "labels", rgb)
    assert main(["import-labelme", str(lm2), "--out", str(tmp_path / "ds")]) == 2
    assert "would overwrite this input" in _one_error(capsys)


# --------------------------------------------------------------------------- one line per fault

def _corrupt(tmp_path, rgb):
    Image.fromarray(rgb).save(tmp_path / "whole.png")
    (tmp_path / "bad.png").write_bytes((tmp_path / "whole.png").read_bytes()[:3000])


def _labelme(tmp_path, rgb, shapes):
    (tmp_path / "bad.json").write_text(json.dumps({"shapes": shapes, "imagePath": "x.png", "imageWidth": 800,
                                                   "imageHeight": 600}))


FAULTS = {
    "corrupt image": (lambda t, rgb: _corrupt(t, rgb), ["recognize", "bad.png"], "bad.png: corrupt or truncated"),
    "non-image file": (lambda t, rgb: (t / "bad.png").write_text("a, b\n1, 2\n"), ["recognize", "bad.png"],
                       "bad.png: not an image file"),
    "unsupported format": (lambda t, rgb: (t / "bad.svg").write_text("<svg xmlns='http://www.w3.org/2000/svg'/>"),
                           ["recognize", "bad.svg"], "bad.svg: not an image file PIL can read"),
    "image too small": (lambda t, rgb: Image.new("L", (20, 20), 255).save(t / "bad.png"), ["recognize", "bad.png"],
                        "bad.png: image is 20 x 20: too small"),
    "image too thin": (lambda t, rgb: Image.new("L", (2000, 100), 255).save(t / "bad.png"), ["recognize", "bad.png"],
                       "bad.png: image is 2000 x 100: at working scale (800 x 40)"),
    "label not JSON": (lambda t, rgb: (_tiny_dataset(t / "ds", rgb, Linkage([[0, 0], [9, 9]], [(0, 1)])),
                                       (t / "ds" / "labels" / "a.json").write_text('{"image": "images/a.png",')),
                       ["show", "ds"], "ds/labels/a.json: not valid JSON"),
    "label malformed": (lambda t, rgb: (_tiny_dataset(t / "ds", rgb, Linkage([[0, 0], [9, 9]], [(0, 1)])),
                                        (t / "ds" / "labels" / "a.json").write_text(json.dumps(
                                            {"image": "images/a.png", "width": 800, "height": 600,
                                             "joints": 5, "edges": []}))),
                        ["show", "ds"], "ds/labels/a.json: 'joints' must be a list"),
    "labelme shape not an object": (lambda t, rgb: _labelme(t, rgb, [1, 2]), ["import-labelme", "bad.json"],
                                    "bad.json: shape 0 is not a JSON object"),
    "labelme points not numbers": (lambda t, rgb: _labelme(t, rgb, [{"shape_type": "point", "points": [["a", 1]]}]),
                                   ["import-labelme", "bad.json"], "bad.json: shape 0's 'points' must be"),
    "unknown --set key": (lambda t, rgb: Image.fromarray(rgb).save(t / "x.png"),
                          ["recognize", "x.png", "--set", "optimizer.speed=3"],
                          "--set: unknown config key 'optimizer.speed'"),
    "junk checkpoint": (lambda t, rgb: (Image.fromarray(rgb).save(t / "x.png"), (t / "junk.pt").write_text("junk")),
                        ["recognize", "x.png", "--checkpoint", "junk.pt"], "junk.pt: not a linknet checkpoint"),
    "checkpoint lacking keys": (None, ["recognize", "x.png", "--checkpoint", "lacks.pt"],
                                "lacks.pt: checkpoint config lacks optimizer.runs"),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_every_fault_is_one_line(tmp_path, capsys, monkeypatch, figure, untrained_checkpoint, fault):
    rgb, _ = figure
    make, argv, message = FAULTS[fault]
    if make is None:  # a checkpoint whose config lacks a key
        state = torch.load(untrained_checkpoint, weights_only=True)
        del state["config"]["optimizer"]["runs"]
        torch.save(state, tmp_path / "lacks.pt")
        Image.fromarray(rgb).save(tmp_path / "x.png")
    else:
        make(tmp_path, rgb)
    if argv[0] == "recognize" and "--checkpoint" not in argv:
        argv = [*argv, "--checkpoint", str(untrained_checkpoint)]
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--out", "out" if argv[0] != "show" else "sheet.png"]) in (1, 2)
    line = _one_error(capsys)
    assert line.startswith(f"linknet: error: {message}"), line


def test_shared_writers_name_an_unwritable_place(tmp_path, untrained_checkpoint):
    """train.py and evaluate.py write through these helpers: each fault is one LinknetError line."""
    from linknet.config import load_config, save_config
    from linknet.errors import LinknetError
    from linknet.fileio import atomic_write_json, check_outputs, ensure_dir, save_image
    from linknet.pipeline import load_model, save_model

    somefile = tmp_path / "somefile"
    somefile.write_text("kept\n")
    model = load_model(untrained_checkpoint)
    writers = {"json": lambda p: atomic_write_json(p, {"a": 1}), "config": lambda p: save_config(p, load_config()),
               "image": lambda p: save_image(p, np.zeros((4, 4), np.uint8)), "checkpoint": lambda p: save_model(model, p)}
    for name, write in writers.items():
        for path, fault in ((somefile / "run" / "x", f"{somefile} is a file"), (tmp_path, "is a folder"),
                            (Path("/proc/linknet-test/x"), "/proc/linknet-test: cannot create this folder")):
            with pytest.raises(LinknetError) as e:
                write(path)
            assert fault in str(e.value) and "\n" not in str(e.value), (name, str(e.value))
    with pytest.raises(LinknetError, match=f"{somefile}: exists and is not a folder"):
        ensure_dir(somefile)
    assert ensure_dir(tmp_path / "new" / "run").is_dir()
    assert somefile.read_text() == "kept\n"
    # the same file under another spelling, or through a hard link, is an input
    (tmp_path / "hard").hardlink_to(somefile)
    for spelling in (tmp_path / "new" / ".." / "somefile", tmp_path / "hard"):
        with pytest.raises(LinknetError, match="would overwrite this input"):
            check_outputs([(spelling, None)], [somefile])
    check_outputs([(tmp_path / "a.json", None), (tmp_path / "b.json", None)], [somefile])
