"""train.py end to end on a tiny generated dataset: checkpoint, resolved config, TensorBoard."""

import subprocess
import sys
from pathlib import Path

import pytest

from linknet.config import load_config
from linknet.data.datasets import generate_split
from linknet.data.labels import load_dataset
from linknet.pipeline import load_model

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny") / "data"
    return generate_split("textbook", out, load_config(), count=8, seed=3)


def test_train_script_writes_a_loadable_checkpoint(tiny_dataset, tmp_path):
    subsets = sorted({s.label.subset for s in load_dataset(tiny_dataset)})
    run = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "train.py"),
           "--set", f"data.dataset={tiny_dataset}", "--set", f"data.test_subsets=[{subsets[0]}]",
           "--set", f"train.out={run}", "--set", "bodies.folds=2", "--set", "joints.method=svm",
           "--set", "joints.hard_negative_rounds=0", "--set", "train.threads=1"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "val_joints_ap" in done.stdout
    # the calibration fitted on out-of-fold detections, and its error on the validation subset
    assert "val_joint_ece" in done.stdout and "val_edge_ece" in done.stdout
    model = load_model(run / "model.pt")
    assert model.calibration is not None and model.calibration.stats["joint_samples"] > 0
    assert model.config.bodies.folds == 2 and model.config.joints.method == "svm"
    assert load_config(run / "config.yaml") == model.config
    assert any(p.name.startswith("events.out.tfevents") for p in run.iterdir())


def test_train_script_fuses_the_learned_pin_detector(tiny_dataset, tmp_path):
    """learned.enabled: the network learns from randomized images drawn into the cache, the
    fusion is fitted, its losses reach TensorBoard and the checkpoint loads as a fused g1; with
    svm8, the pair verifier too (on the training and randomized images' pairs)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from linknet.vision.learned import FusedJointDetector

    subsets = sorted({s.label.subset for s in load_dataset(tiny_dataset)})
    run = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "train.py"),
           "--set", f"data.dataset={tiny_dataset}", "--set", f"data.test_subsets=[{subsets[0]}]",
           "--set", f"train.out={run}", "--set", "bodies.folds=2", "--set", "joints.method=svm",
           "--set", "joints.hard_negative_rounds=0", "--set", "train.threads=1", "--set", "train.validate=false",
           "--set", "learned.enabled=true", "--set", "learned.images=4", "--set", "learned.epochs=2",
           "--set", "learned.width=8", "--set", f"data.cache_dir={tmp_path / 'cache'}",
           "--set", "bodies.method=svm8", "--set", "bodies.verifier_images=2", "--set", "bodies.verifier_epochs=1",
           "--set", "bodies.verifier_width=4"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "fusion_weights:" in done.stdout and "learned_final_loss:" in done.stdout
    assert "verifier_final_loss:" in done.stdout
    assert any(p.name.startswith("randomized-") for p in (tmp_path / "cache").iterdir())
    model = load_model(run / "model.pt")
    assert isinstance(model.joints, FusedJointDetector) and model.joints.net.training["images"] == 4
    events = EventAccumulator(str(run))
    events.Reload()
    assert len(events.Scalars("train/learned/loss")) == model.joints.net.training["steps"]
    verifier = model.bodies.verifier  # svm8: the pair verifier is in the checkpoint, its losses logged
    assert verifier is not None and verifier.net.width == 4 and model.bodies.weight.shape == (8 + 36,)
    assert len(events.Scalars("train/verifier/loss")) == verifier.training["steps"]


def test_train_script_rejects_unknown_keys(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "train.py"), "--set", "joints.bogus=1"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [done.stderr.strip()]
    assert "unknown config key 'joints.bogus'" in done.stderr


@pytest.mark.parametrize("style", ["both", "textbook", "sketch"])
def test_shipped_checkpoint_is_what_its_config_trains(style):
    """The shipped model's config is its resolved configs/STYLE.yaml, key for key: it was made by
    `python train.py --config configs/STYLE.yaml` with this code's schema (retrain it after a
    config change; loading fills nothing in)."""
    from linknet.config import config_to_dict

    model = load_model(ROOT / "linknet" / "models" / f"{style}.pt")
    assert config_to_dict(model.config) == config_to_dict(load_config(ROOT / "configs" / f"{style}.yaml"))
    assert model.calibration is not None and model.calibration.joints.a > 0 and model.calibration.bodies.a > 0


def test_both_splits_train_together(tmp_path):
    """data.split: both trains on the textbook families and the sketchers together and holds
    out the named subsets of either split."""
    from linknet.config import Config, DataConfig, RenderConfig
    from linknet.training import load_training_data

    config = Config(data=DataConfig(split="both", cache_dir=str(tmp_path), test_subsets=("web_app", "sketcher02")),
                    render=RenderConfig(textbook_count=10, sketchers=2, sketches_per_sketcher=1))
    train, val = load_training_data(config)
    assert {s.label.subset for s in val} == {"web_app", "sketcher02"}
    kinds = {s.label.kind for s in train}
    assert "sketch" in kinds and kinds & {"textbook", "render"}
    assert len(train) + len(val) == 12 and {s.label.subset for s in train} >= {"sketcher01", "vector_loop"}
    both = load_config(ROOT / "configs" / "both.yaml")  # the recipe of one model for every style
    assert both.data.split == "both" and not both.data.test_subsets
