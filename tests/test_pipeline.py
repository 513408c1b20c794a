import numpy as np
import pytest
import torch

from linknet.config import load_config
from linknet.errors import LinknetError
from linknet.pipeline import CHECKPOINT_VERSION, Model, load_model, save_model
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


def test_fold_detectors_train_on_the_images_as_they_are():
    from linknet.config import Config, JointConfig
    from linknet.pipeline import fold_config

    config = Config(joints=JointConfig(method="csvm", scales=(0.8, 1.0, 1.25), nms_radius=15.0))
    folds = fold_config(config)
    assert folds.joints.scales == (1.0,) and folds.joints.nms_radius == 15.0 and folds.joints.method == "csvm"
    assert folds.bodies == config.bodies and config.joints.scales == (0.8, 1.0, 1.25)
