"""How well a model's Platt maps hold on new images of its training subsets and of the randomized family.

    python bench/study_fresh_calibration.py textbook|sketch [--checkpoint MODEL.pt] [--count 70]
        [--randomized 150] [--seed 888] [--out DIR]

The maps are fitted on out-of-fold detections (stacking), but the search meets the final model's
scores. This draws ``count`` new images of the split (the held-out subsets' images removed) and
``randomized`` new images of the randomized family (seed + 1), runs the model's vision stages on
each, takes the joints and pairs as the search meets them
(:func:`linknet.vision.bodies.calibration_samples`), and prints, for the model's maps and for
maps refit on each set and on both, the expected calibration error and the mean log loss of
joints and pairs on each set. ``--out``: the model with the maps refit on both sets, for
``evaluate.py --checkpoint`` or ``bench/study_exact_priors.py --checkpoint``. Training subsets
only: the held-out subsets and the real drawings take no part.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.calibration import expected_calibration_error, fit_calibration  # noqa: E402
from linknet.config import Config  # noqa: E402
from linknet.data.datasets import generate_randomized, generate_split, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import load_model, model_stages, save_model, vision_stages  # noqa: E402
from linknet.vision.bodies import _training_truth, calibration_samples  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402


def samples(model, folder: Path, held_out: tuple[str, ...]) -> list[np.ndarray]:
    """The five columns of :func:`calibration_samples` over the images of ``folder``."""
    stages = model_stages(model)
    parts = []
    for sample in tqdm(load_dataset(folder), desc=folder.name, unit="image"):
        if sample.name.rsplit("_", 1)[0] in held_out:
            continue
        prep = prepare_image(sample.image_path)
        xy, conf, pairs, scores = vision_stages(stages, prep.grey)
        xy = prep.to_input(xy)
        is_true, scored = _training_truth(pairs, xy, conf, sample.label)
        parts.append(calibration_samples(xy, conf, pairs, scores, is_true, scored, sample.label))
    return [np.concatenate(column) for column in zip(*parts)]


def log_loss(p, truth) -> float:
    p = np.clip(p, 1e-4, 1 - 1e-4)
    return float(-np.mean(np.where(truth, np.log(p), np.log1p(-p))))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--count", type=int, default=70)
    p.add_argument("--randomized", type=int, default=150)
    p.add_argument("--seed", type=int, default=888)
    p.add_argument("--out", default=None, help="write the model with the maps refit on both sets here")
    args = p.parse_args(argv)
    model = load_model(args.checkpoint) if args.checkpoint else load_default_model(args.split)
    config = Config()
    _, held_out = split_subsets(args.split)
    with tempfile.TemporaryDirectory() as tmp:
        sets = {"training subsets": samples(model, generate_split(args.split, Path(tmp) / "split", config,
                                                                  args.count, args.seed, progress=False), held_out)}
        if args.randomized:
            sets["randomized"] = samples(model, generate_randomized(Path(tmp) / "randomized", config, args.randomized,
                                                                    args.seed + 1, progress=False), ())
    maps = {"the model's": model.calibration}
    maps.update({f"refit on {name}": fit_calibration(*columns) for name, columns in sets.items()})
    both = fit_calibration(*(np.concatenate(c) for c in zip(*sets.values())))
    if len(sets) > 1:
        maps["refit on both"] = both
    for name, cal in maps.items():
        print(f"{name}: joints a {cal.joints.a:.2f} b {cal.joints.b:.2f}, pairs a {cal.bodies.a:.2f} b {cal.bodies.b:.2f}")
        for where, (js, jt, ps, pt, _) in sets.items():
            print(f"    on {where}: joints ECE {expected_calibration_error(cal.joints(js), jt):.3f} "
                  f"log loss {log_loss(cal.joints(js), jt):.3f} ({len(js)}); pairs ECE "
                  f"{expected_calibration_error(cal.bodies(ps), pt):.3f} log loss {log_loss(cal.bodies(ps), pt):.3f} "
                  f"({len(ps)})")
    if args.out:
        save_model(replace(model, calibration=both), args.out)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
