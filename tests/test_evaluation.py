import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from linknet.candidates import Candidates, Solution
from linknet.config import config_from_dict
from linknet.data.labels import Label, Sample, load_dataset, write_label
from linknet.errors import LinknetError
from linknet.evaluation.metrics import scoring_truth
from linknet.evaluation.protocol import (
    CONDITIONS,
    RESULT_KEYS,
    accumulate_seconds,
    evaluate_dataset,
    evaluate_image,
    optimization_summary,
    parse_conditions,
    split_results,
)
from linknet.evaluation.report import add_pr_curve, write_dataset_report, write_split_report, write_tensorboard
from linknet.fileio import save_image
from linknet.mechanics.linkage import Linkage

FOURBAR = Linkage([[100, 400], [150, 200], [400, 180], [450, 400]], [(0, 1), (1, 2), (2, 3)], [0, 3])


@dataclass
class _Run:
    solutions: tuple


@dataclass
class _Result:
    solutions: tuple
    runs: tuple


class FakeStages:
    """Detections from the label: every true joint (jittered) plus one false joint; pairs score
    high on true edges; the optimizer's run 0 puts the truth second, the others never find it.
    ``fail_after`` raises on that many-th image (a simulated kill)."""

    def __init__(self, labels: list[Label], fail_after: int | None = None, missing_joint: set = frozenset()):
        self.labels = labels
        self.calls = 0
        self.fail_after = fail_after
        self.missing_joint = missing_joint

    def detect(self, grey):
        if self.fail_after is not None and self.calls >= self.fail_after:
            raise KeyboardInterrupt("killed")
        self.calls += 1
        k = int(grey[0, 0])
        label = self.labels[k]
        rng = np.random.default_rng(k)
        xy = label.joints + rng.uniform(-3, 3, label.joints.shape)
        conf = np.linspace(2.0, 1.0, len(xy))
        if k in self.missing_joint:
            xy, conf = xy[1:], conf[1:]
        xy = np.vstack([xy, [[700, 50]]])
        conf = np.r_[conf, 1.5]
        self.current = k
        return xy, conf

    def score_pairs(self, grey, xy, conf):
        n = len(xy)
        pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)])
        label = self.labels[int(grey[0, 0])]
        offset = 1 if int(grey[0, 0]) in self.missing_joint else 0
        true = {(i - offset, j - offset) for i, j in label.edges}
        pconf = np.array([1.0 if (i, j) in true else -1.0 for i, j in pairs])
        pconf[-1] = 0.5  # one false positive connection (touching the false joint)
        return pairs, pconf

    def optimize(self, candidates: Candidates, seed: int):
        wrong = Solution(Linkage(candidates.joints[:2], [(0, 1)]))
        # the false joint comes last; without it (and its connection) the candidates are the truth
        keep = candidates.subset(np.arange(candidates.num_joints - 1))
        true = Solution(Linkage(keep.joints, [tuple(e) for e in keep.edges]))
        runs = (_Run((wrong, true)),) + tuple(_Run((wrong,)) for _ in range(4))
        return _Result((wrong, true), runs)


def _dataset(tmp_path: Path, count: int = 4) -> tuple[list[Sample], list[Label]]:
    root = tmp_path / "data"
    labels = []
    for k in range(count):
        lk = FOURBAR.transformed(np.array([[1, 0, 10 * k], [0, 1, 0]], float))
        label = Label(f"images/im{k}.png", 800, 600, lk, subset="a" if k % 2 == 0 else "b",
                      extra_points=np.array([[300.0, 500.0]]))
        save_image(root / "images" / f"im{k}.png", np.full((8, 8), 255, np.uint8))
        write_label(root / "labels" / f"im{k}.json", label)
        labels.append(label)
    return load_dataset(root), labels


def _load(path):
    k = int(Path(path).stem[2:])
    return np.full((4, 4), float(k), np.float32), 1.0


def test_parse_conditions():
    assert parse_conditions("5") == (5,)
    assert parse_conditions("1, 5") == (1, 5)
    assert parse_conditions("all") == tuple(range(1, 15))
    assert CONDITIONS[5].name == "SVM+FG / SVM4 / GRAPH-THEORETIC"
    assert CONDITIONS[9].name == "CSVM+FG / SVM6 / GRAPH-THEORETIC"
    assert CONDITIONS[10].name == "CSVM+FG / SVM7 / GRAPH-THEORETIC"
    assert CONDITIONS[12].name == "CSVM+FG / SVM7 / GRAPH-THEORETIC / EXACT"
    # the paper's conditions run NSGA-II even where the config names the exact search
    exact = config_from_dict({"optimizer": {"engine": "exact"}})
    assert CONDITIONS[5].engine_for(exact) == "fast" and CONDITIONS[11].engine_for(exact) == "exact"
    assert CONDITIONS[5].engine_for(config_from_dict({"optimizer": {"engine": "pymoo"}})) == "pymoo"
    assert CONDITIONS[14].name == "NET+FG / SVM7 / GRAPH-THEORETIC / EXACT"
    for bad in ("15", "0", "x", ""):
        with pytest.raises(LinknetError):
            parse_conditions(bad)


def test_evaluate_image_known_answers(tmp_path):
    samples, labels = _dataset(tmp_path, 1)
    stages = FakeStages(labels)
    truth = scoring_truth(labels[0])
    record, prediction = evaluate_image(stages, _load("im0")[0], 1.0, labels[0], truth, 20.0, seed=0)
    j = record["joints"]
    assert j["num_true"] == 4 and sum(j["tp"]) == 4 and len(j["tp"]) == 5  # one false joint
    b = record["bodies"]
    assert b["num_true"] == 3 and sum(b["tp"]) == 3
    o = record["optimization"]
    assert o["solvable"] and o["solved"]
    assert o["run_ranks"] == [2, None, None, None, None]
    # the top solution (a single edge between joints 0 and 1) needs 2 joints + 2 edges added
    assert o["steps"] == 4 and o["user_effort_ratio"] == pytest.approx(4 / 7)
    assert prediction["solutions"][0]["rank"] == 1 and len(prediction["runs"]) == 5
    # the false joint keeps its 0.5 connection, so h2 keeps it
    assert len(prediction["candidates"]["joints"]) == 5 and len(prediction["candidates"]["edges"]) == 4


def test_evaluate_dataset_results_keys_ranges_and_predictions(tmp_path):
    samples, labels = _dataset(tmp_path)
    out = tmp_path / "out"
    results, records = evaluate_dataset(FakeStages(labels, missing_joint={3}), samples, out, load=_load)
    for key in RESULT_KEYS:
        assert 0.0 <= results[key] <= 1.0, key
    assert results["images"] == 4 and len(records) == 4
    assert results["solvable"] == pytest.approx(0.75)   # image 3 lost a true joint
    assert results["solved"] == pytest.approx(0.75)
    assert results["top1"] == 0.0 and results["top5"] == pytest.approx(3 / 20)
    assert results["top5_solved"] == pytest.approx(0.2)
    assert results["match_radius"]["pixels_at_800x600"] == pytest.approx(20.0)
    assert set(results["joints"]["per_subset"]) == {"a", "b"}
    for s in samples:
        pred = json.loads((out / "predictions" / f"{s.name}.json").read_text())
        assert {"image", "width", "height", "candidates", "solutions"} <= set(pred)
        assert (out / "cache" / f"{s.name}.json").is_file()


def test_evaluate_dataset_resumes_after_kill(tmp_path):
    samples, labels = _dataset(tmp_path)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        evaluate_dataset(FakeStages(labels, fail_after=2), samples, out, load=_load)
    assert len(list((out / "cache").glob("*.json"))) == 2
    stages = FakeStages(labels)
    results, _ = evaluate_dataset(stages, samples, out, load=_load)
    assert stages.calls == 2          # only the two unfinished images were recomputed
    fresh, _ = evaluate_dataset(FakeStages(labels), samples, tmp_path / "fresh", load=_load)
    assert json.dumps({k: results[k] for k in RESULT_KEYS}) == json.dumps({k: fresh[k] for k in RESULT_KEYS})
    # a cache file whose prediction is missing is recomputed (the pair is written prediction first)
    (out / "predictions" / "im0.json").unlink()
    stages = FakeStages(labels)
    evaluate_dataset(stages, samples, out, load=_load)
    assert stages.calls == 1
    # a truncated cache file (not JSON) is recomputed, not an error
    (out / "cache" / "im1.json").write_text("{")
    stages = FakeStages(labels)
    evaluate_dataset(stages, samples, out, load=_load)
    assert stages.calls == 1


def test_evaluate_dataset_on_worker_processes_writes_what_this_process_writes(tmp_path):
    from linknet.executor import make_executor

    samples, labels = _dataset(tmp_path)
    serial, _ = evaluate_dataset(FakeStages(labels), samples, tmp_path / "serial", load=_load)
    with make_executor(2) as executor:
        pooled, records = evaluate_dataset(FakeStages(labels), samples, tmp_path / "pool", load=_load,
                                           executor=executor)
    assert [r["name"] for r in records] == [s.name for s in samples]  # input order, whoever finished first
    assert json.dumps(pooled["per_image"]) == json.dumps(serial["per_image"])
    for s in samples:
        assert ((tmp_path / "pool" / "predictions" / f"{s.name}.json").read_bytes()
                == (tmp_path / "serial" / "predictions" / f"{s.name}.json").read_bytes())
        cached = [json.loads((tmp_path / k / "cache" / f"{s.name}.json").read_text()) for k in ("pool", "serial")]
        assert [{k: v for k, v in c.items() if k != "seconds"} for c in cached][0] == \
            {k: v for k, v in cached[1].items() if k != "seconds"}  # all but the timings


def test_extra_points_are_ignored(tmp_path):
    samples, labels = _dataset(tmp_path, 1)

    class OnExtra(FakeStages):
        def detect(self, grey):
            xy, conf = super().detect(grey)
            return np.vstack([xy, [[302, 498]]]), np.r_[conf, 5.0]

    record, _ = evaluate_image(OnExtra(labels), _load("im0")[0], 1.0, labels[0], scoring_truth(labels[0]), 20.0, 0)
    assert len(record["joints"]["tp"]) == 5  # the detection on the extra point is not scored


def test_optimization_summary_per_subset_and_solved_only():
    recs = [("a", {"solvable": True, "solved": True, "run_ranks": [1, 3, None, None, None], "steps": 0,
                   "user_effort_ratio": 0.0}),
            ("b", {"solvable": False, "solved": False, "run_ranks": [None] * 5, "steps": 7,
                   "user_effort_ratio": 1.0}),
            ("b", {"solvable": True, "solved": False, "run_ranks": [None] * 5, "steps": 2,
                   "user_effort_ratio": 0.5})]
    s = optimization_summary(recs[:2])
    assert s["solvable"] == 0.5 and s["solved"] == 0.5
    assert s["top1"] == pytest.approx(1 / 10) and s["top5"] == pytest.approx(2 / 10)
    assert s["top1_solved"] == pytest.approx(1 / 5) and s["top5_solved"] == pytest.approx(2 / 5)
    # among solvable images: a solvable image the search missed counts against top-N
    s3 = optimization_summary(recs)
    assert s3["top1_solvable"] == pytest.approx(1 / 10) and s3["top1_solved"] == pytest.approx(1 / 5)
    assert s["user_effort_ratio"] == 0.5 and s["user_effort_ratio_std"] == 0.5
    assert s["per_subset"]["a"]["top5"] == pytest.approx(0.4)
    assert s["per_subset"]["b"]["top1_solved"] is None
    assert s["subset_mean"]["solvable"] == 0.5


def _split_records(tmp_path):
    samples, labels = _dataset(tmp_path)
    stages = FakeStages(labels)
    records = []
    for k, label in enumerate(labels):
        truth = scoring_truth(label)
        rec, _ = evaluate_image(stages, _load(f"im{k}")[0], 1.0, label, truth, 20.0, 0)
        records.append({"name": f"im{k}", "subset": label.subset, "radius": 20.0,
                        "joints": {m: rec["joints"] for m in ("SVM", "CSVM", "SVM+FG", "CSVM+FG")},
                        "bodies": {f"{jm} {bm}": rec["bodies"] for bm in ("SVM4", "SVM2", "|d_g|", "|t_g|")
                                   for jm in ("SVM+FG", "CSVM+FG")},
                        "conditions": {"5": rec, "7": rec}})
    return records


def test_split_report_and_tensorboard(tmp_path):
    records = _split_records(tmp_path)
    results = split_results("textbook", records, (5, 7), 0.02)
    # ranked TP, TP, FP (the false joint, 1.5), TP, TP: precision envelope 1, 1, 0.8, 0.8
    assert results["joint_ap"]["SVM+FG"]["map"] == pytest.approx(0.9)
    assert len(results["body_ap"]) == 8
    out = tmp_path / "report"
    md = write_split_report(results, records, out).read_text()
    assert "Table 3" in md and "Table 4" in md and "Figure 17" in md
    assert "0.92" in md and "(0.097)" in md     # the paper's CSVM+FG mAP and condition 5 effort
    assert "20 px at 800 x 600" in md
    assert "SVM+FG \\|d_g\\|" in md      # pipes inside cells are escaped
    body = md.split("## Body detection")[1].split("Paper, per subset")[0]
    rows = [line for line in body.splitlines() if line.startswith("|")]
    assert len({len(re.findall(r"(?<!\\)\|", line)) for line in rows}) == 1 and len(rows) == 6
    for png in ("optimization.png", "pr_joints.png", "pr_bodies.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    write_tensorboard(tmp_path / "tb", results, records, [("examples/x", np.zeros((8, 8, 3), np.uint8))])
    assert list((tmp_path / "tb").glob("events.out.tfevents.*"))


def test_dataset_report(tmp_path):
    samples, labels = _dataset(tmp_path)
    results, records = evaluate_dataset(FakeStages(labels), samples, tmp_path / "out", load=_load)
    md = write_dataset_report(results, records, tmp_path / "out", "fake").read_text()
    assert "user_effort_ratio" in md and "im3" in md
    assert (tmp_path / "out" / "pr_curves.png").is_file()


def test_add_pr_curve_raw_counts():
    calls = {}

    class Writer:
        def add_pr_curve_raw(self, tag, tp, fp, tn, fn, precision, recall, step, num_thresholds):
            calls.update(tp=list(tp), fp=list(fp), fn=list(fn), p=list(precision), r=list(recall), n=num_thresholds)

    add_pr_curve(Writer(), "x", [{"conf": [3.0, 2.0, 1.0], "tp": [True, False, True], "num_true": 4}])
    # least confident threshold first: all three in (2 TP, 1 FP), then top two, then the top one
    assert calls["tp"] == [2, 1, 1] and calls["fp"] == [1, 1, 0] and calls["fn"] == [2, 3, 3]
    assert calls["r"] == [0.5, 0.25, 0.25] and calls["n"] == 3


def test_evaluate_script_arguments():
    import importlib.util

    spec = importlib.util.spec_from_file_location("evaluate_script", Path(__file__).parents[1] / "evaluate.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    args = script.parse_args(["--split", "sketch", "--conditions", "all", "--train-images", "0"])
    from linknet.config import Config

    config = script._with_eval(Config(), args, split="sketch")
    assert config.data.split == "sketch" and config.evaluate.train_images == 0
    assert parse_conditions(args.conditions) == tuple(range(1, 15))
    args = script.parse_args(["--data", "d", "--out", "o", "--ground-ground-edges", "optional"])
    assert script._with_eval(Config(), args).evaluate.ground_ground_edges == "optional"
    assert script.parse_args(["--data", "d", "--engine", "exact"]).engine == "exact"
    with pytest.raises(SystemExit):
        script.parse_args(["--data", "d", "--engine", "nonesuch"])
    with pytest.raises(SystemExit):
        script.parse_args(["--split", "textbook", "--data", "d"])


def test_evaluate_image_maps_working_scale_to_label_pixels(tmp_path):
    samples, labels = _dataset(tmp_path, 1)

    class HalfScale(FakeStages):
        # the detectors see the image at half size: working pixels = label pixels / 2
        def detect(self, grey):
            xy, conf = super().detect(grey)
            return xy * 0.5, conf

        def optimize(self, candidates, seed):
            return super().optimize(candidates, seed)

    truth = scoring_truth(labels[0])
    record, prediction = evaluate_image(HalfScale(labels), _load("im0")[0], (0.5, 0.5), labels[0], truth, 20.0, 0)
    assert sum(record["joints"]["tp"]) == 4
    assert record["optimization"]["solved"]
    np.testing.assert_allclose(prediction["solutions"][1]["joints"], labels[0].joints, atol=3.5)


def test_cache_key_guards_against_mixed_settings(tmp_path):
    from linknet.evaluation.protocol import check_cache_key

    check_cache_key(tmp_path, {"ground_ground_edges": "keep", "seed": 0})
    check_cache_key(tmp_path, {"ground_ground_edges": "keep", "seed": 0})  # same settings: resume
    with pytest.raises(LinknetError, match="ground_ground_edges"):
        check_cache_key(tmp_path, {"ground_ground_edges": "optional", "seed": 0})


def test_accumulate_seconds_adds_the_runs_of_one_folder(tmp_path):
    path = tmp_path / "cache" / "book" / "seconds.json"
    path.parent.mkdir(parents=True)
    assert accumulate_seconds(path, {"training": 90.0, "evaluation": 30.0}) == {"training": 90.0, "evaluation": 30.0}
    # A resumed run: the detectors are read back (no training), the rest of the images evaluated.
    assert accumulate_seconds(path, {"evaluation": 12.5}) == {"training": 90.0, "evaluation": 42.5}
    # Detectors trained again replace the old training time.
    assert accumulate_seconds(path, {"training": 80.0}, replace=("training",))["training"] == 80.0
    assert json.loads(path.read_text()) == {"training": 80.0, "evaluation": 42.5}


def test_evaluate_script_changes_search_settings_with_set(tmp_path):
    # --set optimizer.KEY=VALUE changes the shipped model's search, as `linknet recognize --set`
    # does; anything but an optimizer setting is a clear error
    import importlib.util
    import json

    from linknet.config import load_config
    from linknet.data.datasets import generate_split
    from linknet.errors import LinknetError

    spec = importlib.util.spec_from_file_location("evaluate_script", Path(__file__).parents[1] / "evaluate.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    data = generate_split("textbook", tmp_path / "data", load_config(), count=2, seed=5)
    out = tmp_path / "out"
    assert script.main(["--data", str(data), "--out", str(out), "--no-progress", "--workers", "1",
                        "--set", "optimizer.k_best=2", "--set", "optimizer.tracer_prior=null"]) == 0
    predictions = [json.loads(p.read_text()) for p in (out / "predictions").glob("*.json")]
    assert len(predictions) == 2 and all(1 <= len(p["solutions"]) <= 2 for p in predictions)
    key = json.dumps(json.loads((out / "cache" / "key.json").read_text()))
    assert '"k_best": 2' in key and '"tracer_prior": null' in key
    for bad, message in (("optimizer.nonesuch=1", "nonesuch"), ("joints.method=svm", "only the optimizer")):
        with pytest.raises(LinknetError, match=message):
            script.main(["--data", str(data), "--out", str(tmp_path / "bad"), "--no-progress", "--set", bad])


# --------------------------------------------------------------------------- learned methods of the split protocol


@pytest.fixture(scope="module")
def split_detectors(tmp_path_factory):
    """A subset's detectors trained in seconds on four generated figures, with an untrained pin
    network (the learned methods' wiring), and a fifth figure to test on."""
    from linknet.config import load_config
    from linknet.data.datasets import generate_split
    from linknet.fileio import load_grey
    from linknet.pipeline import train_subset_detectors
    from linknet.vision.learned import LearnedJointDetector, PinNet

    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    folder = tmp_path_factory.mktemp("split")
    samples = load_dataset(generate_split("textbook", folder / "data", load_config(), count=5, seed=3))
    config = load_config(overrides={"joints.epochs": 10, "joints.negatives_per_image": 20,
                                    "joints.hard_negative_rounds": 0, "joints.weight_holdout": 0.5,
                                    "bodies.folds": 2, "learned.enabled": True})
    net = LearnedJointDetector(PinNet(8), nms_radius=config.joints.nms_radius, threshold=-1e9)
    train = samples[:4]
    net.threshold = float(np.sort(net.detect(load_grey(train[0].image_path))[1])[-8])  # a few peaks an image
    det = train_subset_detectors([load_grey(s.image_path) for s in train], [s.label for s in train], config,
                                 0, net=net)
    return det, config, samples[4]


def test_split_protocol_scores_the_learned_joint_methods(split_detectors, tmp_path):
    """With the pin network, the split protocol trains and scores NET+FG and FUSED+FG beside
    Table 1's joint methods (their body detectors too), conditions 13 and 14 run on them, the
    cached detectors keep them, and the report's tables and curves show them."""
    from linknet.evaluation.metrics import match_radius
    from linknet.evaluation.protocol import _split_job
    from linknet.fileio import load_grey
    from linknet.pipeline import SubsetDetectors
    from linknet.vision.foreground import filter_by_mask, foreground_mask

    det, config, sample = split_detectors
    assert det.joint_labels == ("SVM", "CSVM", "SVM+FG", "CSVM+FG", "NET+FG", "FUSED+FG")
    assert {("FUSED+FG", "SVM7"), ("NET+FG", "SVM4")} <= set(det.bodies)
    grey = load_grey(sample.image_path)
    # NET+FG: the network's own peaks on the foreground; FUSED+FG: the fused detector's
    stages = det.stages(config, "NET+FG", "SVM7")
    fg = foreground_mask(grey, **stages.foreground)
    for got, want in zip(stages.detect(grey), filter_by_mask(*det.learned.net.detect(grey), fg)):
        np.testing.assert_array_equal(got, want)
    fused_xy, fused_conf = det.stages(config, "FUSED+FG").detect(grey)
    hog_xy, hog_conf = det.stages(config, "CSVM+FG").detect(grey)
    assert len(fused_xy) >= len(hog_xy) and not np.allclose(np.sort(fused_conf)[-len(hog_conf):], np.sort(hog_conf))
    # the cache's state round trip keeps the fusion
    again = SubsetDetectors.from_state(det.to_state())
    assert again.learned.weights == det.learned.weights
    np.testing.assert_array_equal(again.stages(config, "FUSED+FG").detect(grey)[1], fused_conf)
    # one test image: detections of every method, conditions 12-14
    label = sample.label
    radius = match_radius(label.width, label.height, config.evaluate.match_radius)
    out = _split_job((det, config), (sample, 0, radius, True, (12, 13, 14)))
    assert set(out["detections"]["joints"]) == set(det.joint_labels)
    assert {"FUSED+FG SVM7", "NET+FG SVM7", "CSVM+FG SVM7"} <= set(out["detections"]["bodies"])
    record = {"name": sample.name, "subset": label.subset, "radius": radius, **out["detections"],
              "conditions": {str(c): out["conditions"][c][0] for c in (12, 13, 14)}}
    results = split_results("textbook", [record], (12, 13, 14), 0.02)
    assert list(results["joint_ap"])[-2:] == ["NET+FG", "FUSED+FG"]
    assert results["optimization"]["13"]["condition"] == "FUSED+FG / SVM7 / GRAPH-THEORETIC / EXACT"
    md = write_split_report(results, [record], tmp_path / "report").read_text()
    table = md.split("## Joint detection")[1].split("Paper, per subset")[0]
    assert "| NET+FG | FUSED+FG |" in table and "| paper mAP | 0.76 | 0.86 | 0.88 | 0.92 | - | - |" in table
    assert "FUSED+FG SVM7" in md.split("## Body detection")[1]
    # detectors without the network have Table 1's methods only, and say why not the others
    plain = SubsetDetectors(det.joints, det.bodies, det.calibrations, det.ground)
    assert plain.joint_labels == ("SVM", "CSVM", "SVM+FG", "CSVM+FG")
    with pytest.raises(LinknetError, match="pin network"):
        plain.stages(config, "FUSED+FG")


def test_learned_conditions_need_the_pin_network(tmp_path):
    from linknet.config import load_config
    from linknet.evaluation.protocol import evaluate_split

    config = load_config(overrides={"learned.enabled": False, "data.cache_dir": str(tmp_path)})
    with pytest.raises(LinknetError, match="13, 14 detect joints with the pin network"):
        evaluate_split("textbook", config, tmp_path / "out", (12, 13, 14))
    assert CONDITIONS[13].learned and not CONDITIONS[12].learned
    assert parse_conditions("all")[-2:] == (13, 14)


def test_pin_network_of_the_split_protocol_is_trained_once(tmp_path, monkeypatch):
    """The split protocol's pin network: trained on the randomized family once, then read back."""
    from linknet.config import load_config
    from linknet.evaluation import protocol

    config = load_config(overrides={"learned.enabled": True, "learned.images": 2, "learned.epochs": 1,
                                    "learned.width": 4, "data.cache_dir": str(tmp_path / "cache")})
    net = protocol.cached_pin_network(config)
    assert net.training["images"] == 2 and net.nms_radius == config.joints.nms_radius
    assert len(list((tmp_path / "cache").glob("pinnet-*.pt"))) == 1
    monkeypatch.setattr(protocol, "train_pin_network", lambda *a, **k: pytest.fail("trained again"))
    again = protocol.cached_pin_network(config)
    for a, b in zip(net.net.state_dict().values(), again.net.state_dict().values()):
        assert (a == b).all()
    other = load_config(overrides={"learned.enabled": True, "learned.images": 2, "learned.epochs": 2,
                                   "learned.width": 4, "data.cache_dir": str(tmp_path / "cache")})
    with pytest.raises(pytest.fail.Exception, match="trained again"):
        protocol.cached_pin_network(other)  # another config, another network


def test_split_protocol_with_the_pin_network_end_to_end_and_resumed(tmp_path, monkeypatch):
    """evaluate_split on a tiny textbook split with learned.enabled: the pin network trained once,
    the held-out subset's detectors with the learned methods, condition 13's records; run again,
    everything is read back (nothing trained) and the results are the same."""
    from linknet.config import load_config
    from linknet.evaluation import protocol

    config = load_config(overrides={
        "render.textbook_count": 20, "data.test_subsets": ["vector_loop"], "data.cache_dir": str(tmp_path / "data"),
        "evaluate.train_images": 5, "joints.epochs": 10, "joints.negatives_per_image": 20,
        "joints.hard_negative_rounds": 0, "joints.weight_holdout": 0.5, "bodies.folds": 2,
        "learned.enabled": True, "learned.images": 2, "learned.epochs": 1, "learned.width": 4,
        "optimizer.engine": "exact"})
    results, records = protocol.evaluate_split("textbook", config, tmp_path / "out", (13,))
    assert results["subsets"] == ["vector_loop"] and len(records) == 2
    assert {"NET+FG", "FUSED+FG"} <= set(results["joint_ap"]) and "FUSED+FG SVM7" in results["body_ap"]
    assert results["optimization"]["13"]["condition"].startswith("FUSED+FG / SVM7")
    assert len(list((tmp_path / "data").glob("pinnet-*.pt"))) == 1
    monkeypatch.setattr(protocol, "train_pin_network", lambda *a, **k: pytest.fail("network trained again"))
    monkeypatch.setattr(protocol, "train_subset_detectors", lambda *a, **k: pytest.fail("detectors trained again"))
    again, _ = protocol.evaluate_split("textbook", config, tmp_path / "out", (13,))
    assert again["joint_ap"] == results["joint_ap"] and again["optimization"] == results["optimization"]
