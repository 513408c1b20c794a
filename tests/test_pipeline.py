import importlib.util
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from linknet.candidates import Candidates
from linknet.config import load_config
from linknet.data.datasets import generate_split
from linknet.data.labels import load_dataset, write_label
from linknet.errors import LinknetError
from linknet.fileio import load_grey, read_json
from linknet.interface.cli import main as cli_main
from linknet.pipeline import (
    CHECKPOINT_VERSION,
    DASHED_EDGE_PROBABILITY,
    Model,
    load_model,
    save_model,
    train,
    with_dashed_frames,
)
from linknet.vision.bodies import BodyDetector
from linknet.vision.joints import build_joint_detector


def _model():
    cfg = load_config()
    return Model(cfg, build_joint_detector(cfg.joints, cfg.features), BodyDetector("svm4", np.ones(4), 0.0))


def test_checkpoint_round_trip(tmp_path):
    model = _model()
    path = save_model(model, tmp_path / "m.pt")
    again = load_model(path)
    assert again.config == model.config
    grey = np.ones((120, 160), np.float32)
    assert np.allclose(again.joints.heatmap(grey), model.joints.heatmap(grey))


def test_bad_checkpoints_are_named(tmp_path):
    with pytest.raises(LinknetError, match="nope.pt: no such checkpoint"):
        load_model(tmp_path / "nope.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(LinknetError, match="junk.pt: not a linknet checkpoint"):
        load_model(junk)
    path = save_model(_model(), tmp_path / "m.pt")
    state = torch.load(path, weights_only=True)
    state["version"] = 99
    torch.save(state, tmp_path / "old.pt")
    with pytest.raises(LinknetError, match="old.pt: checkpoint version 99 does not match"):
        load_model(tmp_path / "old.pt")
    state["version"] = CHECKPOINT_VERSION
    state["config"]["joints"]["removed_key"] = 3
    torch.save(state, tmp_path / "other.pt")
    with pytest.raises(LinknetError, match="other.pt: checkpoint config does not match.*removed_key"):
        load_model(tmp_path / "other.pt")
    # a config that lacks keys was made by another version: never filled in silently
    del state["config"]["joints"]["removed_key"], state["config"]["foreground"]["rules"]
    del state["config"]["joints"]["scales"]
    torch.save(state, tmp_path / "older.pt")
    with pytest.raises(LinknetError, match="older.pt: checkpoint config lacks joints.scales, foreground.rules"):
        load_model(tmp_path / "older.pt")


def test_a_checkpoint_from_before_an_added_key_loads_as_it_was_trained(tmp_path):
    # a key added since (ADDED_KEYS) takes the value that reproduces the checkpoint's behaviour,
    # which is the key's default; no other missing key is filled in (above)
    from linknet.config import Config, config_to_dict
    from linknet.pipeline import ADDED_KEYS

    defaults = config_to_dict(Config())
    state = torch.load(save_model(_model(), tmp_path / "m.pt"), weights_only=True)
    for key, value in ADDED_KEYS.items():
        if "." not in key:  # a whole section
            assert value.items() <= defaults[key].items()
            del state["config"][key]
            continue
        section, name = key.split(".")
        assert defaults[section][name] == value
        state["config"].get(section, {}).pop(name, None)  # a key of an added section: gone with it
    torch.save(state, tmp_path / "before.pt")
    model = load_model(tmp_path / "before.pt")
    assert model.config.optimizer.edge_evidence == "marginal"
    assert not model.config.learned.enabled


def test_fold_detectors_train_on_the_images_as_they_are():
    from linknet.config import Config, JointConfig
    from linknet.pipeline import fold_config

    config = Config(joints=JointConfig(method="csvm", scales=(0.8, 1.0, 1.25), nms_radius=15.0))
    folds = fold_config(config)
    assert folds.joints.scales == (1.0,) and folds.joints.nms_radius == 15.0 and folds.joints.method == "csvm"
    assert folds.bodies == config.bodies and config.joints.scales == (0.8, 1.0, 1.25)


# --------------------------------------------------------------------------- one wiring for all


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    """A model trained in seconds on four generated figures (good enough to find something)."""
    folder = tmp_path_factory.mktemp("tiny")
    data = generate_split("textbook", folder / "data", load_config(), count=4, seed=3)
    samples = load_dataset(data)
    config = load_config(overrides={"joints.epochs": 10, "joints.negatives_per_image": 20,
                                    "joints.hard_negative_rounds": 0, "bodies.folds": 2,
                                    "optimizer.runs": 1, "optimizer.generations": 4,
                                    "optimizer.population_factor": 20})
    model = train([load_grey(s.image_path) for s in samples], [s.label for s in samples], config)
    return save_model(model, folder / "tiny.pt"), samples


def _resized_dataset(samples, root: Path, sizes) -> Path:
    """SPEC dataset of the figures as copies of other sizes (labels in the copies' pixels)."""
    for k, (sample, (w, h)) in enumerate(zip(samples, sizes)):
        label = sample.label
        sx, sy = w / label.width, h / label.height
        name = f"{k}_{w}x{h}"
        (root / "images").mkdir(parents=True, exist_ok=True)
        Image.open(sample.image_path).resize((w, h), Image.Resampling.LANCZOS).save(root / "images" / f"{name}.png")
        pixel_centres = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5]])
        write_label(root / "labels" / f"{name}.json", replace(
            label, image=f"images/{name}.png", width=w, height=h, linkage=label.linkage.transformed(pixel_centres),
            extra_points=np.asarray(label.extra_points, float).reshape(-1, 2) * [sx, sy]))
    return root


def test_evaluation_predictions_are_what_recognize_writes(tiny_model, tmp_path, monkeypatch):
    """``evaluate.py --data`` and ``linknet recognize`` run the same wiring: the same JSON for the
    same image, model and seed, also on images not at working size (the coordinate mapping)."""
    checkpoint, samples = tiny_model
    data = _resized_dataset(samples[:3], tmp_path / "data", [(1000, 750), (640, 480), (800, 600)])
    spec = importlib.util.spec_from_file_location("evaluate_script", ROOT / "evaluate.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "eval"
    assert script.main(["--data", str(data), "--out", str(out), "--checkpoint", str(checkpoint),
                        "--seed", "0", "--no-progress"]) == 0
    monkeypatch.chdir(data)  # recognize names the image as given: the label's relative path
    for index, sample in enumerate(load_dataset(data)):
        predicted = read_json(out / "predictions" / f"{sample.name}.json")
        assert predicted.pop("runs") and predicted["width"] == sample.label.width
        assert cli_main(["recognize", sample.label.image, "--checkpoint", str(checkpoint), "--out",
                         str(tmp_path / "rec"), "--seed", str(index)]) == 0
        assert read_json(tmp_path / "rec" / f"{sample.name}.json") == predicted, sample.name


def test_recognition_maps_pixel_centres_onto_pixel_centres():
    from linknet.candidates import Solution
    from linknet.mechanics.linkage import Linkage
    from linknet.pipeline import Recognition

    @dataclass(frozen=True)
    class Run:
        seed: int
        solutions: tuple

    @dataclass(frozen=True)
    class Result:
        solutions: tuple
        runs: tuple

    sol = Solution(Linkage([[0.0, 0.0], [3.5, 1.5]], [(0, 1)]), (0, 1))
    cands = Candidates(np.array([[0.0, 0.0], [3.5, 1.5]]), np.ones(2), [(0, 1)], [1.0])
    rec = Recognition(cands.joints, cands.joint_confidence, np.array([[0, 1]]), np.ones(1), cands,
                      Result((sol,), (Run(0, (sol,)),)), (4, 2), {})
    half = rec.to_input((0.5, 0.5))
    expected = [[0.5, 0.5], [7.5, 3.5]]
    for xy in (half.joints, half.candidates.joints, half.solutions[0].linkage.joints,
               half.result.runs[0].solutions[0].linkage.joints):
        np.testing.assert_allclose(xy, expected)
    same = rec.to_input((1.0, 1.0))
    np.testing.assert_array_equal(same.solutions[0].linkage.joints, sol.linkage.joints)
    data = half.to_json("x.png", 8, 4, runs=True)
    assert data["working_size"] == [4, 2] and data["runs"][0]["solutions"][0]["joints"] == expected


def test_pairs_drawn_dashed_become_frame_links():
    from test_geodesic import _lines

    grey, segments = _lines()
    joints = np.array([*segments["solid"], *segments["dashed"]], np.float64)  # 0-1 solid, 2-3 dashed
    c = Candidates(joints, np.ones(4), [(0, 1)], [0.5], np.full(4, 0.9), [0.7])
    out = with_dashed_frames(c, grey)
    assert out.edges.tolist() == [[0, 1], [2, 3]]  # g2 left out the dashed pair: it joins
    assert out.edge_frame.tolist() == [False, True]
    assert out.edge_probability.tolist() == [0.7, DASHED_EDGE_PROBABILITY]
    assert out.edge_confidence.tolist() == [0.5, 0.0]
    # g2's own edge drawn dashed is marked, its probability raised to the dashed pairs'
    c = Candidates(joints, np.ones(4), [(0, 1), (2, 3)], [0.5, -0.2], np.full(4, 0.9), [0.7, 0.3])
    out = with_dashed_frames(c, grey)
    assert out.edge_frame.tolist() == [False, True] and out.edge_probability[1] == DASHED_EDGE_PROBABILITY
    # without calibrated probabilities, only the marks
    c = Candidates(joints, np.ones(4), [(0, 1), (2, 3)], [0.5, -0.2])
    out = with_dashed_frames(c, grey)
    assert out.edges.tolist() == [[0, 1], [2, 3]] and out.edge_frame.tolist() == [False, True]


def test_edges_given_their_joints_where_the_config_asks():
    from linknet.calibration import Calibration, Platt
    from linknet.config import OptimizerConfig
    from linknet.pipeline import with_given_joints

    c = Candidates(np.array([[0.0, 0], [10, 0], [20, 0]]), np.ones(3), [(0, 1), (1, 2)], [0.5, 0.0],
                   np.full(3, 0.9), [0.6, 0.8], [False, True])
    cal = Calibration(Platt(1.0, 0.0), Platt(1.0, 0.0), {}, Platt(2.0, 1.0))
    conditional = OptimizerConfig(engine="exact", edge_evidence="conditional")
    out = with_given_joints(c, conditional, cal)
    # g2's edge: the map of its confidence; the pair drawn dashed: at least the dashed pairs' probability
    assert out.edge_given_joints == pytest.approx([Platt(2.0, 1.0)([0.5])[0], DASHED_EDGE_PROBABILITY])
    assert out.subset([1, 2]).edge_given_joints == pytest.approx([DASHED_EDGE_PROBABILITY])
    # the marginal score, or a model without the map: none
    assert with_given_joints(c, OptimizerConfig(engine="exact"), cal).edge_given_joints is None
    assert with_given_joints(c, conditional, Calibration(Platt(), Platt(), {})).edge_given_joints is None
    with pytest.raises(ValueError, match="conditional probability"):
        Candidates(c.joints, c.joint_confidence, c.edges, c.edge_confidence, c.joint_probability,
                   c.edge_probability, None, [0.5, 1.0])
    # optimizer.pair_support: each edge's evidence for its joints, times the weight; none for the
    # pair drawn dashed (g2 did not score it), nor at weight 0, nor in a model without the map
    assert out.edge_support is None
    both = Calibration(Platt(1.0, 0.0), Platt(1.0, 0.0), {}, Platt(2.0, 1.0), Platt(3.0, 0.5), 0.6)
    supported = with_given_joints(c, OptimizerConfig(engine="exact", edge_evidence="conditional", pair_support=2.0),
                                  both)
    assert supported.edge_support == pytest.approx([2 * both.joint_support([0.5])[0], 0.0])
    assert supported.subset([0, 1]).edge_support == pytest.approx(supported.edge_support[:1])
    assert with_given_joints(c, conditional, both).edge_support is None
    no_map = OptimizerConfig(engine="exact", edge_evidence="conditional", pair_support=2.0)
    assert with_given_joints(c, no_map, cal).edge_support is None


def test_evaluate_held_out_scores_a_model_on_the_split_test_subsets(tiny_model, tmp_path):
    """``evaluate.py --held-out textbook``: the model on the split's three held-out families only
    (the split as the model's config draws it, cached under its data.cache_dir)."""
    from linknet.data.render import TEST_FAMILIES

    checkpoint, _ = tiny_model
    model = load_model(checkpoint)
    config = replace(model.config, render=replace(model.config.render, textbook_count=10),
                     data=replace(model.config.data, cache_dir=str(tmp_path / "cache")))
    small = save_model(replace(model, config=config), tmp_path / "small.pt")
    spec = importlib.util.spec_from_file_location("evaluate_script", ROOT / "evaluate.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "eval"
    assert script.main(["--held-out", "textbook", "--out", str(out), "--checkpoint", str(small), "--no-progress"]) == 0
    predicted = sorted(p.stem for p in (out / "predictions").glob("*.json"))
    assert predicted and all(name.rsplit("_", 1)[0] in TEST_FAMILIES for name in predicted)
    assert read_json(out / "results.json")["images"] == len(predicted) == 3


def test_evaluate_held_out_draws_the_split_as_its_config_does_for_a_model_of_both(tiny_model, tmp_path):
    """A model trained on both splits draws its own mix (six sketches a sketcher); ``--held-out
    SPLIT`` scores it on the split's held-out images as the split's config draws them."""
    checkpoint, _ = tiny_model
    model = load_model(checkpoint)
    config = replace(model.config, render=replace(model.config.render, textbook_count=20),
                     data=replace(model.config.data, split="both", cache_dir=str(tmp_path / "cache")))
    small = save_model(replace(model, config=config), tmp_path / "both.pt")
    (tmp_path / "textbook.yaml").write_text(f"data: {{cache_dir: {tmp_path / 'cache'}}}\n"
                                            "render: {textbook_count: 10}\n")
    spec = importlib.util.spec_from_file_location("evaluate_script", ROOT / "evaluate.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "eval"
    assert script.main(["--held-out", "textbook", "--out", str(out), "--checkpoint", str(small), "--no-progress",
                        "--config", str(tmp_path / "textbook.yaml")]) == 0
    assert read_json(out / "results.json")["images"] == 3  # the model's own 20 images would hold out 6
