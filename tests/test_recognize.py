"""linknet.interface.recognize: users' images of any mode and size in, input-pixel coordinates out; the
shipped models on generated figures and sketches."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from linknet.errors import LinknetError
from linknet.fileio import load_grey
from linknet.interface.recognize import (
    load_default_model,
    prepare_image,
    recognize_file,
    shipped_checkpoint,
    with_optimizer,
)


def _drawing(seed=0, family="fourbar-crank-rocker", style="capsule_classic"):
    """A generated figure: (RGB uint8 800 x 600, its linkage)."""
    from linknet.data.render import render
    from linknet.mechanics.generator import random_mechanism

    rng = np.random.default_rng(seed)
    mech = random_mechanism(rng, family=family, partial_prob=0.0, extra_point_prob=0.0)
    r = render(mech, style, rng)
    return r.image, r.linkage


@pytest.fixture(scope="module")
def drawing():
    return _drawing()


def _save_modes(rgb: np.ndarray, folder: Path) -> dict[str, Path]:
    """The same picture as PNG L / RGB / RGBA (transparent paper) / P / I;16 / LA and JPEG."""
    grey = Image.fromarray(rgb).convert("L")
    g = np.asarray(grey)
    out = {}
    for mode in ("L", "RGB", "P"):
        out[mode] = folder / f"m_{mode}.png"
        Image.fromarray(rgb).convert(mode).save(out[mode])
    # transparent paper whose hidden colour is black, as many drawing programs save it
    rgba = np.zeros(rgb.shape[:2] + (4,), np.uint8)
    rgba[..., 3] = 255 - g
    out["RGBA"] = folder / "m_RGBA.png"
    Image.fromarray(rgba, "RGBA").save(out["RGBA"])
    out["LA"] = folder / "m_LA.png"
    Image.fromarray(np.stack([g, np.full_like(g, 255)], -1), "LA").save(out["LA"])
    out["I;16"] = folder / "m_16.png"
    Image.fromarray(g.astype(np.uint16) * 257).save(out["I;16"])
    out["JPEG"] = folder / "m.jpg"
    Image.fromarray(rgb).save(out["JPEG"], quality=95)
    return out


def test_every_image_mode_gives_the_same_grey(tmp_path, drawing):
    rgb, _ = drawing
    reference = np.asarray(Image.fromarray(rgb).convert("L"), np.float32) / 255.0
    for mode, path in _save_modes(rgb, tmp_path).items():
        prep = prepare_image(path)
        assert prep.grey.shape == (600, 800) and prep.grey.dtype == np.float32, mode
        assert prep.rgb.shape == (600, 800, 3) and prep.rgb.dtype == np.uint8, mode
        assert (prep.sx, prep.sy) == (1.0, 1.0)
        diff = np.abs(prep.grey - reference)
        if mode == "RGBA":
            # alpha flattened onto white: ink = 1 - alpha, exactly the grey picture
            assert diff.max() <= 1.5 / 255, mode
        elif mode in ("JPEG", "P"):
            assert diff.mean() < 0.04, mode  # lossy: JPEG blocks, a dithered 216-colour palette
        else:
            assert diff.max() <= 1.5 / 255, mode
    # a training image at working size reaches the detectors unresampled, as in training
    Image.fromarray(rgb).save(tmp_path / "t.png")
    assert np.array_equal(prepare_image(tmp_path / "t.png").grey, load_grey(tmp_path / "t.png"))


@pytest.mark.parametrize("size", [(2000, 1500), (500, 375), (1003, 677), (480, 960)])
def test_resized_copies_map_back_to_input_pixels(tmp_path, drawing, size):
    rgb, linkage = drawing
    w, h = size
    path = tmp_path / "scaled.png"
    Image.fromarray(rgb).resize((w, h), Image.Resampling.LANCZOS).save(path)
    prep = prepare_image(path)
    assert max(prep.grey.shape) == 800 and prep.rgb.shape[:2] == (h, w)
    # the labelled joints, in the scaled copy's pixels (pixel centres map onto pixel centres)
    joints_in = (linkage.joints + 0.5) * [w / 800, h / 600] - 0.5
    working = prep.to_working(joints_in)
    assert np.allclose(prep.to_input(working), joints_in)
    if w * 3 == h * 4:  # the drawing's aspect: working scale is the drawing itself
        assert prep.grey.shape == (600, 800)
        assert np.abs(working - linkage.joints).max() < 1.0
        original = np.asarray(Image.fromarray(rgb).convert("L"), np.float32) / 255.0
        assert np.abs(prep.grey - original).mean() < 0.03
    else:
        s = 800 / max(w, h)
        assert prep.grey.shape == (round(h * s), round(w * s))
        assert np.allclose(working, (joints_in + 0.5) * s - 0.5, atol=0.01 * 800 / min(w, h))


def test_too_small_or_thin_images_are_refused(tmp_path):
    Image.new("L", (20, 20), 255).save(tmp_path / "tiny.png")
    Image.new("L", (5000, 200), 255).save(tmp_path / "strip.png")
    Image.new("L", (2000, 100), 255).save(tmp_path / "thin.png")
    with pytest.raises(LinknetError, match="tiny.png: image is 20 x 20"):
        prepare_image(tmp_path / "tiny.png")
    with pytest.raises(LinknetError, match="strip.png: image is 5000 x 200: at working scale \\(800 x 32\\)"):
        prepare_image(tmp_path / "strip.png")
    with pytest.raises(LinknetError, match="thin.png: image is 2000 x 100: at working scale \\(800 x 40\\)"):
        prepare_image(tmp_path / "thin.png")
    # an aspect of 12.5 still holds a 64 px detector window
    Image.new("L", (2000, 160), 255).save(tmp_path / "long.png")
    assert prepare_image(tmp_path / "long.png").grey.shape == (64, 800)


def test_optimizer_settings_change_and_are_validated():
    from linknet.config import load_config
    from linknet.pipeline import Model
    from linknet.vision.bodies import BodyDetector
    from linknet.vision.joints import build_joint_detector

    cfg = load_config()
    model = Model(cfg, build_joint_detector(cfg.joints, cfg.features), BodyDetector("dg"))
    fast = with_optimizer(model, {"runs": 1, "generations": 5})
    assert fast.config.optimizer.runs == 1 and fast.config.optimizer.generations == 5
    assert model.config.optimizer.runs == cfg.optimizer.runs and fast.joints is model.joints
    with pytest.raises(LinknetError, match="optimizer.runs' must be an integer"):
        with_optimizer(model, {"runs": "many"})
    with pytest.raises(LinknetError, match="unknown config key 'optimizer.speed'"):
        with_optimizer(model, {"speed": 3})


def test_unknown_style_and_missing_shipped_model(monkeypatch, tmp_path):
    with pytest.raises(LinknetError, match="unknown style 'photo'"):
        shipped_checkpoint("photo")
    monkeypatch.setattr("linknet.interface.recognize.MODELS_DIR", tmp_path)
    with pytest.raises(LinknetError, match="sketch.pt: the shipped sketch model is missing"):
        load_default_model("sketch")


# --------------------------------------------------------------------------- the shipped models
# linknet/models/{both,textbook,sketch}.pt are always committed: a missing one fails (never skips).

EXAMPLES = Path(__file__).resolve().parent.parent / "linknet" / "examples"


def _shipped_model(style: str):
    path = shipped_checkpoint(style)
    assert path.is_file(), (f"{path} is not shipped: train it with 'python train.py --config "
                            f"configs/{style}.yaml' and commit it")
    return load_default_model(style)


def _generated(family: str, seed: int, style: str):
    """A generated figure, seeded as linknet/examples/make_examples.py seeds its examples."""
    from linknet.data.render import render
    from linknet.mechanics.generator import random_mechanism

    rng = np.random.default_rng([seed, 6])
    mech = random_mechanism(rng, family=family, partial_prob=0.0, extra_point_prob=0.0)
    return mech, render(mech, style, rng)


def _correct_rank(solutions, linkage, width=800, height=600):
    from linknet.evaluation.metrics import match_radius, solution_correct

    radius = match_radius(width, height)
    return next((k for k, s in enumerate(solutions, 1) if solution_correct(s.linkage, linkage, radius)), None)


@pytest.mark.parametrize("name,style", [("fourbar", "textbook"), ("sketch", "sketch"), ("fourbar", "both"),
                                        ("sketch", "both")])
def test_shipped_model_recognizes_its_bundled_example(tmp_path, name, style):
    from test_animate import assert_moves_rigidly

    from linknet.data.labels import read_label
    from linknet.mechanics.kinematics import simulate

    label = read_label(EXAMPLES / "labels" / f"{name}.json")
    result = recognize_file(_shipped_model(style), EXAMPLES / f"{name}.png", tmp_path)
    assert _correct_rank(result.solutions, label.linkage) == 1
    # the five most probable mechanisms are written, best first (SPEC: "at least the top 5
    # where that many exist"); fewer only where the exact search proves no more are valid
    data = json.loads(result.json_path.read_text())
    written = data["solutions"]
    assert [s["rank"] for s in written] == list(range(1, len(result.solutions) + 1))
    if len(written) < 5:
        from linknet.candidates import Candidates
        from linknet.structure.exact import ExactSearch

        cands = Candidates.from_json(data["candidates"], probabilities=data["candidate_probabilities"])
        search = ExactSearch(cands, _shipped_model(style).config.optimizer.body_prior)
        assert len(search.solve(5)) == len(written) and not search.exhausted
    assert np.allclose(written[0]["joints"], result.top.linkage.joints)
    assert_moves_rigidly(simulate(result.top.linkage))


def test_shipped_model_joints_land_on_resized_copies(tmp_path):
    """The JSON's joints are the input's pixels: candidates found on a 2.5x and a 0.6x copy of a
    generated figure match its joints scaled (within 2 % of the copy's diagonal)."""
    from linknet.evaluation.metrics import match_radius, solvable
    from linknet.interface.recognize import candidates_to_input
    from linknet.pipeline import candidates

    model = _shipped_model("both")
    _, r = _generated("fourbar-crank-rocker", 3, "capsule_classic")
    for f in (2.5, 0.6):
        w, h = round(800 * f), round(600 * f)
        path = tmp_path / f"copy_{f}.png"
        Image.fromarray(r.image).resize((w, h), Image.Resampling.LANCZOS).save(path)
        prep = prepare_image(path)
        cands = candidates_to_input(candidates(model, prep.grey), prep)
        truth = r.linkage.transformed(np.array([[w / 800, 0, 0.5 * w / 800 - 0.5], [0, h / 600, 0.5 * h / 600 - 0.5]]))
        assert solvable(cands, truth, match_radius(w, h)), f


def test_shipped_model_finds_nothing_on_a_blank_page(tmp_path):
    Image.new("RGB", (1000, 700), (250, 248, 240)).save(tmp_path / "blank.png")
    with pytest.raises(LinknetError, match="blank.png: no linkage found"):
        recognize_file(_shipped_model("both"), tmp_path / "blank.png", tmp_path / "out")


@pytest.mark.parametrize("family,seed", [("watt1", 0), ("jansen", 0)])
def test_shipped_model_on_a_six_bar_and_a_jansen_leg(tmp_path, family, seed):
    """Recognized, then simulated: what is tested is the recognizer's own answer. The truth is
    not always among the solutions (the measured rates are in the issue's report), so it is not
    asserted; but the top solution is feasible (one degree of freedom, the optimizer's constraint
    objective at 1), and its simulation either moves with every bar keeping its length or says
    why it cannot move (the shipped model's top answer for the Jansen leg is locked: a joint held
    by two ground links); so does the recognized copy of the true mechanism wherever it is found."""
    from test_animate import assert_moves_rigidly

    from linknet.mechanics.kinematics import simulate

    _, r = _generated(family, seed, "capsule_classic")
    Image.fromarray(r.image).save(tmp_path / f"{family}.png")
    model = with_optimizer(_shipped_model("textbook"), {"runs": 1})  # not about accuracy
    result = recognize_file(model, tmp_path / f"{family}.png", tmp_path / "out")
    written = json.loads(result.json_path.read_text())["solutions"]
    assert len(written) == len(result.solutions) >= 1
    top = result.top
    assert top.feasible and written[0]["feasible"] and top.linkage.mobility() == 1, top.objectives
    motion = simulate(top.linkage, steps=180)
    if motion.moving:
        assert_moves_rigidly(motion)
    else:
        assert motion.status == "locked" and "cannot" in motion.message or "dead point" in motion.message
        assert len(motion.positions) <= 3 and np.abs(motion.positions - top.linkage.joints).max() < 1e-6 * 800
    rank = _correct_rank(result.solutions, r.linkage)
    if rank is not None and rank != 1:
        assert_moves_rigidly(simulate(result.solutions[rank - 1].linkage, steps=180))


@pytest.fixture(scope="module")
def tiny_model_and_figures(tmp_path_factory):
    """A small model trained on three generated figures (joint SVM, unsupervised bodies, a short
    optimizer), the three figures saved as PNG, and one path that is no image."""
    from linknet.config import load_config
    from linknet.data.datasets import make_sample
    from linknet.data.labels import Label
    from linknet.pipeline import train

    cfg = load_config(overrides={"joints.epochs": 5, "joints.hard_negative_rounds": 0, "bodies.method": "dg",
                                 "optimizer.runs": 1, "optimizer.population_factor": 10,
                                 "optimizer.generations": 5})
    folder = tmp_path_factory.mktemp("figures")
    greys, labels, paths = [], [], []
    for i in range(3):
        r, _ = make_sample("textbook", i, "capsule_classic", cfg, 0)
        paths.append(folder / f"figure{i}.png")
        Image.fromarray(r.image).save(paths[-1])
        greys.append(load_grey(paths[-1]))
        labels.append(Label(image=paths[-1].name, width=800, height=600, linkage=r.linkage,
                            extra_points=r.extra_points))
    return train(greys, labels, cfg), paths + [folder / "missing.png"]


def test_parallel_workers_write_what_the_serial_path_writes(tmp_path, tiny_model_and_figures):
    from linknet.executor import make_executor
    from linknet.interface.recognize import recognize_files

    model, paths = tiny_model_and_figures
    outputs = {}
    for workers in (1, 3):
        with make_executor(workers) as executor:
            results = {r.path: r for r in recognize_files(model, paths, tmp_path / str(workers), executor=executor)}
        assert sorted(results) == sorted(str(p) for p in paths)
        bad = results[str(paths[-1])]  # one bad file names itself and the others still go on
        assert bad.status == "failed" and bad.error.startswith(str(paths[-1]))
        assert all(results[str(p)].status == "done" for p in paths[:-1])
        outputs[workers] = [(tmp_path / str(workers) / f"{p.stem}{ext}").read_bytes()
                            for p in paths[:-1] for ext in (".json", ".png")]
    assert outputs[1] == outputs[3]


def _tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(Path(folder).rglob("*")) if p.is_file()}


def test_recognize_of_a_folder_on_a_local_dask_cluster_writes_what_this_process_writes(
        tmp_path, tiny_model_and_figures):
    pytest.importorskip("distributed", reason="the 'cluster' extra is not installed")
    from linknet.interface.cli import main
    from linknet.pipeline import save_model

    model, paths = tiny_model_and_figures
    save_model(model, tmp_path / "tiny.pt")
    folder = paths[0].parent
    argv = ["recognize", str(folder), "--checkpoint", str(tmp_path / "tiny.pt"), "--seed", "3", "--animate"]
    assert main([*argv, "--out", str(tmp_path / "serial")]) == 0
    assert main([*argv, "--out", str(tmp_path / "cluster"), "--scheduler", "local", "--workers", "2"]) == 0
    serial, cluster = _tree(tmp_path / "serial"), _tree(tmp_path / "cluster")
    assert serial == cluster
    assert {"figure0.json", "figure0.png", "records/figure0.json", "config.yaml"} <= set(serial)


def test_a_batch_run_again_skips_what_is_done_and_redoes_what_changed(tmp_path, tiny_model_and_figures):
    from linknet.interface.recognize import BatchSettings, recognize_files

    model, paths = tiny_model_and_figures
    out = tmp_path / "out"

    def run(settings=BatchSettings(), force=False):
        return {Path(e.path).name: e.status for e in recognize_files(model, paths[:3], out, settings, force=force)}

    assert run() == {"figure0.png": "done", "figure1.png": "done", "figure2.png": "done"}
    first = _tree(out)
    assert run() == {"figure0.png": "skipped", "figure1.png": "skipped", "figure2.png": "skipped"}
    assert _tree(out) == first
    # a killed run: one image's outputs never written, another's half-replaced by hand
    (out / "figure1.json").unlink()
    (out / "figure2.png").write_bytes(b"not what linknet wrote")
    assert run() == {"figure0.png": "skipped", "figure1.png": "done", "figure2.png": "done"}
    assert _tree(out) == first
    # other settings or --force: every image again
    assert set(run(BatchSettings(seed=1)).values()) == {"done"}
    assert set(run(force=True).values()) == {"done"}
    assert _tree(out) == first
    Image.open(paths[0]).transpose(Image.Transpose.FLIP_LEFT_RIGHT).save(tmp_path / "figure0.png")
    ended = {Path(e.path).name: e.status for e in recognize_files(model, [tmp_path / "figure0.png"], out)}
    assert ended == {"figure0.png": "done"}  # same name, other image: not skipped


def test_folders_and_patterns_expand_to_their_images(tmp_path):
    from linknet.interface.recognize import expand_inputs

    (tmp_path / "figs" / "deep").mkdir(parents=True)
    for name in ("b.png", "a.JPG", "notes.txt", "deep/c.png"):
        (tmp_path / "figs" / name).write_bytes(b"x")
    figs = tmp_path / "figs"
    assert expand_inputs([figs]) == [str(figs / "a.JPG"), str(figs / "b.png")]
    assert expand_inputs([str(figs / "**" / "*.png"), str(figs / "b.png")]) == [str(figs / "b.png"),
                                                                                str(figs / "deep" / "c.png")]
    assert expand_inputs([str(figs / "missing.png")]) == [str(figs / "missing.png")]  # its own error, later
    with pytest.raises(LinknetError, match="pattern matches no file"):
        expand_inputs([str(figs / "*.gif")])
    with pytest.raises(LinknetError, match="folder holds no image file"):
        expand_inputs([figs / "deep" / "empty"] if (figs / "deep" / "empty").mkdir() is None else [])
