"""Study: the straight strokes ending at a candidate as a fourth part of the joint fusion.

    python bench/study_stroke_ends.py textbook|sketch --fit DATA [DATA ...] --judge DATA [DATA ...]
    python bench/study_stroke_ends.py textbook|sketch --refit OUT.pt

The first form: on every image of the labelled folders (the held-out subsets' images left out of
``--fit``, only they kept from ``--judge``) the shipped model's fused joint candidates, each with
its HOG confidence, network logit and the strokes ending at it
(:func:`~linknet.vision.learned.stroke_ends`); the fusion's logistic fitted on the ``--fit``
candidates with and without the strokes, and the joint AP of each on every folder. The second:
the shipped model with its fusion refitted with the strokes on the split's training images (as
``learned.strokes: true`` makes train.py fit it), everything else kept, written to ``OUT.pt`` for
``evaluate.py --checkpoint`` (its calibration and pair scores are the old fusion's).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.study_drawn_frame import _working  # noqa: E402
from linknet.data.datasets import split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import average_precision, match_joints, match_radius  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import fuse_joints, model_stages, save_model  # noqa: E402
from linknet.training import load_training_data  # noqa: E402
from linknet.vision.foreground import foreground_mask  # noqa: E402
from linknet.vision.joints import fit_logistic  # noqa: E402
from linknet.vision.learned import stroke_ends  # noqa: E402


def collect(model, data: str, held_out: set, keep_held_out: bool) -> list[dict]:
    """Per image of ``data``: the fused candidates' parts, strokes ending and truth."""
    stages, det = model_stages(model), model.joints
    rows = []
    samples = [s for s in load_dataset(data) if (s.label.subset in held_out) == keep_held_out]
    for s in tqdm(samples, desc=Path(data).name, unit="image"):
        grey, label = _working(s.image_path, s.label)
        mask = foreground_mask(grey, **stages.foreground) if stages.foreground is not None else None
        xy, h, n, proposed = det.parts(grey, mask, stages.use_context, stages.proposal_threshold)
        keep = proposed | (det.score(h, n, stroke_ends(grey, xy) if det.uses_strokes else None) > det.floor)
        xy, h, n = xy[keep], h[keep], n[keep]
        m = match_joints(xy, h + n, label.linkage.joints, match_radius(grey.shape[1], grey.shape[0]),
                         np.asarray(label.extra_points, np.float64).reshape(-1, 2))
        rows.append({"x": np.column_stack([h, n, stroke_ends(grey, xy)]), "tp": np.asarray(m.is_tp, bool),
                     "scored": np.asarray(m.scored, bool), "true": len(label.linkage.joints)})
    return rows


def fit(rows: list[dict], columns: list[int]) -> np.ndarray:
    """The fusion's logistic on ``columns`` of the candidates' parts: ``(weights..., bias)``."""
    x = torch.as_tensor(np.concatenate([r["x"][r["scored"]][:, columns] for r in rows]))
    y = torch.as_tensor(np.concatenate([r["tp"][r["scored"]] for r in rows]), dtype=x.dtype)
    w, b = fit_logistic(x, y, l2=1e-3)
    return np.append(w.numpy(), float(b))


def joint_ap(rows: list[dict], columns: list[int], wb: np.ndarray) -> float:
    conf = np.concatenate([r["x"][r["scored"]][:, columns] @ wb[:-1] + wb[-1] for r in rows])
    tp = np.concatenate([r["tp"][r["scored"]] for r in rows])
    return average_precision(conf, tp, sum(r["true"] for r in rows))


def refit(style: str, out: str) -> None:
    model = load_default_model(style)
    config = replace(model.config, learned=replace(model.config.learned, strokes=True))
    train, _ = load_training_data(config)
    images, labels = zip(*(_working(s.image_path, s.label) for s in train))
    fused = fuse_joints(model.joints.hog, model.joints.net, list(images), list(labels), config, progress=True)
    print(f"fusion {np.round(model.joints.weights, 3).tolist()} -> {np.round(fused.weights, 3).tolist()}")
    save_model(replace(model, config=config, joints=fused), out)
    print(f"wrote {out}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("style", choices=["textbook", "sketch"])
    p.add_argument("--fit", nargs="+", default=[], help="labelled folders of the training subsets")
    p.add_argument("--judge", nargs="+", default=[], help="labelled folders whose held-out subsets judge")
    p.add_argument("--refit", metavar="OUT.pt", help="write the shipped model refitted with the strokes")
    args = p.parse_args(argv)
    if args.refit:
        refit(args.style, args.refit)
        return 0
    model = load_default_model(args.style)
    held_out = set(split_subsets(args.style)[1])
    fitting = [r for d in args.fit for r in collect(model, d, held_out, False)]
    judges = {f"{d} (held out)": collect(model, d, held_out, True) for d in args.judge}
    for name, columns in (("HOG and network", [0, 1]), ("with the strokes ending", [0, 1, 2])):
        wb = fit(fitting, columns)
        aps = "  ".join(f"{k} {joint_ap(r, columns, wb):.4f}" for k, r in {"fit": fitting, **judges}.items())
        print(f"{name:24s} weights {np.round(wb[:-1], 3).tolist()}, bias {wb[-1]:.3f}  joint AP: {aps}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
