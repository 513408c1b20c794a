"""Tests of linknet.data.sheets: the contact sheet of a dataset with its labels drawn over."""

import numpy as np
import pytest
from PIL import Image

from linknet.config import Config, RenderConfig
from linknet.data.datasets import generate_split
from linknet.data.labels import load_dataset
from linknet.data.sheets import EDGE, GROUND, JOINT, contact_sheet, overlay
from linknet.errors import LinknetError


def test_contact_sheet_and_overlay(tmp_path):
    config = Config(render=RenderConfig(textbook_count=3))
    data = generate_split("textbook", tmp_path / "d", config, progress=False)
    out = contact_sheet(data, tmp_path / "sheet.png", columns=2, cell=200)
    sheet = Image.open(out)
    assert sheet.size == (2 * 200, 2 * (150 + 30))
    sample = load_dataset(data)[0]
    img = np.asarray(overlay(sample)).astype(int)
    label = sample.label
    # the label colours appear where the label is: a ground ring, a joint ring, an edge's middle
    def near(colour, p, r=12):
        x, y = int(round(p[0])), int(round(p[1]))
        patch = img[max(y - r, 0):y + r + 1, max(x - r, 0):x + r + 1]
        return np.any(np.abs(patch - colour).sum(axis=2) < 40)
    g = label.ground[0]
    assert near(GROUND, label.joints[g])
    moving = [k for k in range(len(label.joints)) if k not in label.ground]
    assert near(JOINT, label.joints[moving[0]])
    i, j = label.edges[0]
    assert near(EDGE, (label.joints[i] + label.joints[j]) / 2, r=3)
    with pytest.raises(LinknetError):
        contact_sheet(data, tmp_path / "x.png", columns=0)
    with pytest.raises(LinknetError):
        contact_sheet(tmp_path / "missing", tmp_path / "x.png")


def test_contact_sheet_per_subset(tmp_path):
    config = Config(render=RenderConfig(textbook_count=12))
    data = generate_split("textbook", tmp_path / "d", config, count=12, progress=False)
    subsets = {s.label.subset for s in load_dataset(data)}
    assert len(subsets) < 12  # some subsets have two images
    out = contact_sheet(data, tmp_path / "sheet.png", columns=1, cell=100, per_subset=1)
    assert Image.open(out).size[1] == len(subsets) * (75 + 30)
