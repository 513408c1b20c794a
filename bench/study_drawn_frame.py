"""Is a dashed link the frame? The dash reading and the drawn-frame rule, measured.

    python bench/study_drawn_frame.py [--count 48] [--probability P] [--crossed C] [--probe DIR] [--out FILE.jsonl]

``linknet recognize`` moves a solution's drawn frame onto its dashed link where exactly one
binary link is dashed (:func:`linknet.structure.optimize.drawn_frame`, the dashes read by
:func:`linknet.vision.geodesic.segment_dashes`); the edges and the score stay, only the pivots
change. Two parts:

1. **The reading, on the training families only** (where its thresholds were chosen). ``count``
   new four- and six-bars in turn over the training textbook families (seed 777, which no
   training run draws), each drawn three ways: the frame dashed and no ground symbols, the frame
   solid and no ground symbols, and the family's own look. Every true edge is read: how often a
   dashed frame link reads dashed, and a solid link (frame or moving) does.
2. **The ground decision on the true edges**: the same images, the probe set of
   plotting-library renders with dashed frames (``--probe``, from ``python
   bench/make_probe_set.py``; a family in no split) and ``../shared/realworld`` (report only):
   the pivots right of the ground rule alone (the lowest qualifying set) and with the
   drawn-frame rule, given every true edge: what a user gets once the edges are right.
3. **The whole mechanism**, with the shipped textbook model, on the same sets: solvable, top-1
   (edges right) and top-1 with the pivots right, and the candidate pairs read dashed by what
   they are (the drawn frame, another true edge, neither), of the pipeline without the drawing's frames
   (g2's candidates alone, the lowest pivots) and as it is: a pair drawn dashed is a frame link
   (:func:`linknet.pipeline.with_dashed_frames`, which the exact search takes only as the
   frame; :data:`~linknet.pipeline.DASHED_EDGE_PROBABILITY` for a pair g2 left out), and the
   frame moved onto a dashed link.
"""
from __future__ import annotations

import argparse
import io
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.config import Config  # noqa: E402
from linknet.data.datasets import make_sample, split_subsets  # noqa: E402
from linknet.data.labels import Label, load_dataset  # noqa: E402
from linknet.data.render import render  # noqa: E402
from linknet.data.render.styles import sample_style  # noqa: E402
from linknet.evaluation.metrics import (  # noqa: E402
    match_joints,
    match_radius,
    scoring_truth,
    solution_correct,
    solvable,
)
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.mechanics.generator import random_mechanism  # noqa: E402
from linknet.mechanics.linkage import Linkage  # noqa: E402
from linknet import pipeline  # noqa: E402
from linknet.vision import geodesic  # noqa: E402
from linknet.pipeline import (  # noqa: E402
    candidates_from_pairs,
    model_stages,
    optimize_candidates,
    recognize,
    vision_stages,
)
from linknet.structure.optimize import drawn_frame, infer_ground  # noqa: E402
from linknet.vision.geodesic import dash_reader, is_dashed, segment_dashes  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402

SELECTION_SEED = 777
MECHANISMS = ("fourbar-crank-rocker", "fourbar-double-rocker", "watt1", "stephenson1")
LOOKS = ("dashed", "solid", "own")


def drawn(family: str, mechanism: str, look: str, k: int):
    """One new image of a training family: ``(rgb, linkage, ground_ground_edges)``."""
    rng = np.random.default_rng([SELECTION_SEED, 15, k])
    mech = random_mechanism(rng, family=mechanism, partial_prob=0.0, extra_point_prob=0.0)
    style = sample_style(family, rng)
    if look != "own":
        style = replace(style, ground="none", frame_link_prob=1.0, frame_dash_prob=float(look == "dashed"))
    out = render(mech, style, rng)
    return out.image, out.linkage, [tuple(e) for e in out.ground_ground_edges]


def pivots_right(solution, truth, radius: float) -> bool:
    """The solution's pivots are the true ones (each at its own true pivot within ``radius``)."""
    lk, true = solution.linkage, truth.linkage
    near = [int(np.argmin(np.linalg.norm(true.joints - lk.joints[g], axis=1))) for g in lk.ground]
    far = [np.linalg.norm(true.joints[n] - lk.joints[g]) > radius for n, g in zip(near, lk.ground)]
    return not any(far) and sorted(near) == sorted(true.ground)


def recognize_both(model, grey: np.ndarray, seed: int = 0):
    """``(candidates, top solution)`` of the pipeline without the drawing's frames (g2's
    candidates, the search, no dashes read) and of the pipeline as it is (:func:`recognize`:
    dashed pairs as frame links, then the frame moved onto a dashed link)."""
    stages = model_stages(model)
    plain = stages.calibrate(candidates_from_pairs(*vision_stages(stages, grey)))
    full = recognize(stages, grey, seed)
    return (plain, optimize_candidates(plain, model.config, seed).solutions[:1]), (full.candidates, full.solutions[:1])


def whole(model, items, name: str) -> dict:
    """Solvable, top-1 and pivots right among the top-1 of the pipeline without the drawing's
    frames and with them, over ``items``: ``(grey at working scale, label)``."""
    row = {"set": name, "images": 0}
    for grey, label in tqdm(items, desc=name, unit="image", disable=None):
        truth = scoring_truth(label)
        radius = match_radius(grey.shape[1], grey.shape[0])
        row["images"] += 1
        for how, (cands, top) in zip(("without", "with"), recognize_both(model, grey)):
            right = bool(top) and solution_correct(top[0].linkage, truth, radius)
            for key, value in ((f"solvable_{how}", solvable(cands, truth, radius)), (f"top1_{how}", right),
                               (f"pivots_{how}", right and pivots_right(top[0], truth, radius))):
                row[key] = row.get(key, 0) + int(value)
        for kind, count in dashed_pairs(cands, label, truth, radius).items():
            row[f"dashed_pairs_{kind}"] = row.get(f"dashed_pairs_{kind}", 0) + count
    return row


def dashed_pairs(cands, label, truth, radius: float) -> dict:
    """The candidate pairs read dashed (``edge_frame``), by what they are: the drawn frame link,
    another true edge, or neither (a false joint's, or a grid, hatching or plate read across)."""
    out = {"frame": 0, "edge": 0, "false": 0}
    if cands.edge_frame is None:
        return out
    to_true = match_joints(cands.joints, cands.joint_confidence, truth.linkage.joints, radius,
                           truth.ignore_xy).pred_to_true
    true = {tuple(e) for e in truth.linkage.edges}
    frames = {tuple(sorted(e)) for e in (label.extra or {}).get("ground_ground_edges", [])}
    for i, j in cands.edges[cands.edge_frame].tolist():
        a, b = sorted((int(to_true[i]), int(to_true[j])))
        out["false" if a < 0 or (a, b) not in true else "frame" if (a, b) in frames else "edge"] += 1
    return out


def on_true_edges(items, name: str) -> dict:
    """The ground decision alone, on the true edges: the pivots of the ground rule
    (``mobility_search``, the lowest qualifying set, as the search takes among equals) without
    and with the drawn-frame rule, against the true pivots."""
    row = {"set": name, "images": 0, "drawn_frame": 0, "pivots_before": 0, "pivots_after": 0, "changed": 0}
    for grey, label in items:
        lk = label.linkage
        dashed = dash_reader(grey)
        before = Linkage(lk.joints, lk.edges, infer_ground(lk.joints, lk.edges, "mobility_search"))
        after = drawn_frame(before, lambda i, j: dashed(lk.joints[i], lk.joints[j]))
        row["images"] += 1
        row["drawn_frame"] += any(set(b) <= set(lk.ground) for b in lk.bodies)
        row["pivots_before"] += sorted(before.ground) == sorted(lk.ground)
        row["pivots_after"] += sorted(after.ground) == sorted(lk.ground)
        row["changed"] += sorted(before.ground) != sorted(after.ground)
    return row


def _working(image_path: Path, label: Label):
    """A dataset image at working scale with its label mapped there."""
    prep = prepare_image(image_path)
    lk = label.linkage
    extra_points = prep.to_working(np.asarray(label.extra_points, np.float64).reshape(-1, 2))
    return prep.grey, replace(label, linkage=Linkage(prep.to_working(lk.joints), lk.edges, lk.ground),
                              extra_points=extra_points)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--count", type=int, default=48, help="new images of each look")
    p.add_argument("--probe", default=str(ROOT / "data" / "probe-plot_dashed_frame"))
    p.add_argument("--realworld", default=str(ROOT.parent / "shared" / "realworld"))
    p.add_argument("--out", default=None, help="append the rows to this JSONL file")
    p.add_argument("--probability", type=float, default=pipeline.DASHED_EDGE_PROBABILITY,
                   help="the probability of a dashed pair g2 left out (default: the shipped one)")
    p.add_argument("--split", choices=("textbook", "sketch"), default="textbook",
                   help="sketch: new images of the training sketchers (their own look) with the shipped "
                        "sketch model, where the dashes must not be read into pencil strokes")
    p.add_argument("--crossed", type=float, default=geodesic.DASH_CROSSED,
                   help="the most share of a dashed segment's runs of ink that may be crossing strokes "
                        "(default: the shipped one; 1: the reading before that test)")
    args = p.parse_args(argv)
    pipeline.DASHED_EDGE_PROBABILITY = args.probability
    geodesic.DASH_CROSSED = args.crossed
    if args.split == "sketch":
        return sketch_rows(args)
    train, _ = split_subsets("textbook")
    rows = []
    reads = {look: {"frame": [], "other": []} for look in LOOKS}
    images = {look: [] for look in LOOKS}
    for k in tqdm(range(args.count), desc="draw and read", unit="image", disable=None):
        family, mechanism = train[k % len(train)], MECHANISMS[k % len(MECHANISMS)]
        for look in LOOKS:
            rgb, lk, frames = drawn(family, mechanism, look, k)
            grey = prepare_image("drawn.png", data=_png(rgb)).grey
            for e in lk.edges:
                dashed = is_dashed(*segment_dashes(grey, lk.joints[e[0]], lk.joints[e[1]]))
                reads[look]["frame" if tuple(e) in frames else "other"].append(dashed)
            label = Label(image="drawn.png", width=rgb.shape[1], height=rgb.shape[0], linkage=lk,
                          extra={"ground_ground_edges": [list(e) for e in frames]})
            images[look].append((grey, label))
    for look in LOOKS:
        row = {"part": "reading", "look": look}
        for kind in ("frame", "other"):
            v = reads[look][kind]
            row[f"{kind}_links"] = len(v)
            row[f"{kind}_read_dashed"] = round(float(np.mean(v)), 3) if v else None
        rows.append(row)
        print(json.dumps(row), flush=True)
    model = load_default_model("textbook")
    sets = [(f"training families, frame {look}", images[look]) for look in LOOKS]
    for name, root in (("probe plot_dashed_frame", args.probe), ("real world (report only)", args.realworld)):
        if Path(root).is_dir():
            sets.append((name, [_working(s.image_path, s.label) for s in load_dataset(root)]))
    for name, items in sets:
        row = {"part": "ground on the true edges", **on_true_edges(items, name)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    for name, items in sets:
        row = {"part": "whole mechanism", "probability": args.probability, "crossed": args.crossed,
               **whole(model, items, name)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    _write(rows, args.out)
    return 0


def sketch_rows(args) -> int:
    """``--split sketch``: the whole-mechanism rows on new images of the training sketchers."""
    config = Config()
    train, _ = split_subsets("sketch")
    items = []
    for k in range(args.count):
        rendering, _ = make_sample("sketch", k, train[k % len(train)], config, SELECTION_SEED)
        label = Label(image="drawn.png", width=config.generator.width, height=config.generator.height,
                      linkage=rendering.linkage,
                      extra={"ground_ground_edges": [list(e) for e in rendering.ground_ground_edges]})
        items.append((prepare_image("drawn.png", data=_png(rendering.image)).grey, label))
    name = "training sketchers, their own look"
    rows = [{"part": "ground on the true edges", **on_true_edges(items, name)},
            {"part": "whole mechanism", "probability": args.probability, "crossed": args.crossed,
             **whole(load_default_model("sketch"), items, name)}]
    for row in rows:
        print(json.dumps(row), flush=True)
    _write(rows, args.out)
    return 0


def _write(rows, out) -> None:
    if out:
        with open(out, "a") as f:
            for row in rows:
                f.write(json.dumps(row) + "\n")


def _png(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, "PNG")
    return buf.getvalue()


if __name__ == "__main__":
    sys.exit(main())
