import pytest

from linknet.config import Config, config_to_dict, load_config, save_config
from linknet.errors import LinknetError


def test_defaults_round_trip(tmp_path):
    cfg = load_config()
    assert isinstance(cfg, Config)
    path = save_config(tmp_path / "c.yaml", cfg)
    assert load_config(path) == cfg
    assert config_to_dict(cfg)["optimizer"]["generations"] == 20


def test_unknown_key_is_named(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("joints:\n  methd: svm\n")
    with pytest.raises(LinknetError, match=r"c.yaml: unknown config key 'joints.methd'"):
        load_config(p)


def test_unknown_section_is_named(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("jionts: {}\n")
    with pytest.raises(LinknetError, match="unknown config key 'jionts'"):
        load_config(p)


@pytest.mark.parametrize("text, key", [
    ("joints:\n  epochs: many\n", "joints.epochs"),
    ("joints:\n  foreground: 1\n", "joints.foreground"),
    ("bodies:\n  method: svm9\n", "bodies.method"),
    ("joints:\n  context_scales: 2\n", "joints.context_scales"),
    ("optimizer:\n  rerank: [1, 2]\n", "optimizer.rerank' must be a mapping"),
    ("optimizer:\n  rerank: {joint: 0.5}\n", "optimizer.rerank' must be one of 'joints'"),
    ("optimizer:\n  rerank: {joints: high}\n", "optimizer.rerank.joints' must be a number"),
])
def test_wrong_type_is_named(tmp_path, text, key):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(LinknetError, match=key.replace(".", r"\.")):
        load_config(p)


def test_overrides_and_tuples():
    cfg = load_config(overrides={"joints.context_scales": [1.5, 2.5], "optimizer.runs": 2})
    assert cfg.joints.context_scales == (1.5, 2.5)
    assert cfg.optimizer.runs == 2


def test_bad_yaml_and_missing_file(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("joints: [\n")
    with pytest.raises(LinknetError, match="not valid YAML"):
        load_config(p)
    with pytest.raises(LinknetError, match="no such config file"):
        load_config(tmp_path / "nope.yaml")


@pytest.mark.parametrize("key, value, registry", [
    ("joints.method", "hog", "joint detection method"), ("bodies.method", "svm9", "body detection method")])
def test_a_method_outside_its_registry_is_a_load_time_error(key, value, registry):
    with pytest.raises(LinknetError, match=rf"key '{key}' must name a {registry} \(.*'svm.*got '{value}'"):
        load_config(overrides={key: value})


def test_method_fields_are_registry_choices():
    from linknet.vision.bodies import BODY_METHODS
    from linknet.vision.joints import JOINT_METHODS

    cfg = load_config(overrides={"joints.method": "csvm", "bodies.method": "svm7"})
    assert JOINT_METHODS[cfg.joints.method].use_context and BODY_METHODS[cfg.bodies.method].quadratic


def test_rerank_weights_name_the_score_parts(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("optimizer:\n  rerank: {joints: 0.5, moving: -1}\n")
    cfg = load_config(p)
    assert cfg.optimizer.rerank == {"joints": 0.5, "moving": -1.0}
    assert load_config(save_config(tmp_path / "resolved.yaml", cfg)) == cfg
