import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from linknet.data.labels import import_labelme, load_dataset, parse_label, read_label, write_label
from linknet.errors import LinknetError
from linknet.fileio import load_grey

REALWORLD = Path(__file__).resolve().parents[2] / "shared" / "realworld"

GOOD = {"image": "images/a.png", "width": 800, "height": 600,
        "joints": [[1, 2], [30, 40], [50, 60], [70, 80]], "edges": [[0, 1], [1, 2], [2, 3]],
        "ground": [0, 3], "subset": "s1", "kind": "textbook", "notes": "kept"}


def test_round_trip(tmp_path):
    label = parse_label(GOOD, "x.json")
    write_label(tmp_path / "a.json", label)
    again = read_label(tmp_path / "a.json")
    assert again.to_json() == label.to_json()
    assert again.extra["notes"] == "kept"
    assert json.loads((tmp_path / "a.json").read_text())["edges"] == GOOD["edges"]


@pytest.mark.parametrize("change, message", [
    ({"edges": [[0, 9]]}, "outside the 4 joints"),
    ({"edges": [[1, 1]]}, "self-loop"),
    ({"edges": [[0, 1], [0, 1]]}, "duplicate edge"),
    ({"edges": [[1, 0]]}, "i < j"),
    ({"joints": [[1, "a"]]}, "pair of finite numbers"),
    ({"ground": [7]}, "'ground' index 7"),
    ({"width": 0}, "'width' must be a positive integer"),
    ({"kind": "photo"}, "'kind' must be one of"),
])
def test_malformed_labels_are_named(change, message):
    with pytest.raises(LinknetError, match=f"bad.json: .*{message}"):
        parse_label({**GOOD, **change}, "bad.json")


def test_missing_keys_are_named():
    data = dict(GOOD)
    del data["edges"]
    with pytest.raises(LinknetError, match="missing key.*'edges'"):
        parse_label(data, "bad.json")


def test_broken_json(tmp_path):
    p = tmp_path / "b.json"
    p.write_text("{")
    with pytest.raises(LinknetError, match="b.json: not valid JSON"):
        read_label(p)


@pytest.mark.parametrize("content", [b"", b"not an image at all", b"\x89PNG\r\n\x1a\n\x00\x00"])
def test_unreadable_image(tmp_path, content):
    p = tmp_path / "x.png"
    p.write_bytes(content)
    with pytest.raises(LinknetError, match="x.png: "):
        load_grey(p)


def test_truncated_image(tmp_path):
    p = tmp_path / "t.png"
    Image.fromarray((np.random.default_rng(0).random((200, 200)) * 255).astype(np.uint8)).save(p)
    p.write_bytes(p.read_bytes()[:500])
    with pytest.raises(LinknetError, match="t.png: corrupt or truncated"):
        load_grey(p)


@pytest.mark.parametrize("mode", ["L", "RGB", "RGBA", "P", "I;16", "1"])
def test_image_modes_load_as_grey(tmp_path, mode):
    a = np.full((20, 30), 255, np.uint8)
    a[5:10, 5:10] = 0
    im = Image.fromarray(a).convert("RGB").convert(mode) if mode != "I;16" else Image.fromarray(a.astype(np.uint16) * 257)
    p = tmp_path / "m.png"
    im.save(p)
    g = load_grey(p)
    assert g.shape == (20, 30) and g.dtype == np.float32
    assert g[7, 7] < 0.05 and g[0, 0] > 0.95


def test_realworld_dataset_loads():
    # CI always has it: a missing folder is a failure, not a skip that would hide it
    assert REALWORLD.is_dir(), f"{REALWORLD} (../shared/realworld beside this checkout) is missing"
    samples = load_dataset(REALWORLD, check_images=True)
    assert len(samples) == 26
    assert sum(len(s.label.joints) for s in samples) == 150
    assert sum(len(s.label.edges) for s in samples) == 169


def test_labelme_import(tmp_path):
    shapes = [{"label": "joint", "shape_type": "point", "points": [[10, 10]]},
              {"label": "ground", "shape_type": "point", "points": [[100, 10]]},
              {"label": "joint", "shape_type": "point", "points": [[50, 80]]},
              {"label": "link", "shape_type": "line", "points": [[11, 9], [49, 81]]},
              {"label": "link", "shape_type": "line", "points": [[51, 79], [99, 12]]}]
    p = tmp_path / "a.json"
    p.write_text(json.dumps({"shapes": shapes, "imagePath": "a.png", "imageWidth": 200, "imageHeight": 100}))
    label = import_labelme(p)
    assert label.edges == ((0, 2), (1, 2))
    assert label.ground == (1,)


@pytest.mark.parametrize("shapes, message", [
    ([1, 2], "shape 0 is not a JSON object"),
    ([{"shape_type": "point", "points": [["a", 1]]}], "shape 0's 'points' must be a list of \\[x, y\\] pairs"),
    ([{"shape_type": "point", "points": [[1, 1]]}, {"shape_type": "line", "points": [[1, 1], "x"]}],
     "shape 1's 'points'"),
])
def test_malformed_labelme_is_one_line(tmp_path, shapes, message):
    p = tmp_path / "lm.json"
    p.write_text(json.dumps({"shapes": shapes, "imagePath": "a.png", "imageWidth": 200, "imageHeight": 100}))
    with pytest.raises(LinknetError, match=f"lm.json: {message}"):
        import_labelme(p)


def test_labelme_flags_of_any_type(tmp_path):
    shapes = [{"label": "j", "shape_type": "point", "points": [[10, 10]], "flags": None},
              {"label": "j", "shape_type": "point", "points": [[90, 10]], "flags": ["ground"]},
              {"label": "j", "shape_type": "point", "points": [[50, 50]], "flags": {"ground": True}}]
    p = tmp_path / "lm.json"
    p.write_text(json.dumps({"shapes": shapes, "imagePath": "a.png", "imageWidth": 200, "imageHeight": 100}))
    assert import_labelme(p).ground == (2,)
