"""Regenerate the bundled example images and their labels: ``python linknet/examples/make_examples.py``.

The examples are drawn by linknet's own data engine (a random mechanism of a fixed family and
seed, rendered in one style), so they carry exact labels (``labels/NAME.json``, SPEC section 1)
that the tests check the shipped models against. Images are saved grey: the detectors see the
luminance only, and the file is half the size.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from linknet.data.labels import Label, write_label
from linknet.data.render import render, style_kind
from linknet.mechanics.generator import random_mechanism

HERE = Path(__file__).resolve().parent

# name: (mechanism family, seed, style or sketcher)
EXAMPLES = {
    "fourbar": ("fourbar-crank-rocker", 3, "capsule_classic"),
    "sketch": ("fourbar-crank-rocker", 1, "sketcher02"),
}


def make_example(name: str, folder: Path = HERE) -> Path:
    family, seed, style = EXAMPLES[name]
    rng = np.random.default_rng([seed, 6])
    mech = random_mechanism(rng, family=family, partial_prob=0.0, extra_point_prob=0.0)
    r = render(mech, style, rng)
    image = folder / f"{name}.png"
    Image.fromarray(r.image).convert("L").save(image, optimize=True)
    write_label(folder / "labels" / f"{name}.json",
                Label(image.name, r.image.shape[1], r.image.shape[0], r.linkage, subset=style,
                      kind=style_kind(style), extra_points=r.extra_points))
    return image


if __name__ == "__main__":
    for example in EXAMPLES:
        print(make_example(example))
