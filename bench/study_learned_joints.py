"""A learned pin detector beside the HOG one, and the two fused (issue 15, section 2).

    python bench/study_learned_joints.py [--randomized 1000] [--epochs 6] [--net runs/learned/pinnet.pt]
        [--fit-images 42]

Trains :class:`linknet.vision.learned.PinNet` on the randomized family only (never a fixed
family, a sketcher or a real drawing; its images read at working scale as ``linknet recognize``
reads them), or loads it from ``--net`` where that file exists. Then scores three joint
detectors with the evaluation's matching (AP, and the share of true joints with a candidate
within the match radius):

- ``hog``: the shipped model's g1 + h1 (CSVM+FG) of the split;
- ``learned``: the network's peaks;
- ``fused``: :class:`linknet.vision.learned.FusedJointDetector`, the union of both candidate
  sets (a learned peak within the suppression radius of a HOG candidate is the same candidate),
  each scored by a logistic on (HOG confidence there, network logit there), fitted on
  ``--fit-images`` images of the split's *training* families or sketchers (the network never saw
  them; the HOG detector did, so the fit leans to it), as ``train.py`` fits it on all of them.

The judges are the held-out families and sketchers; the plotting-library probe and
``../shared/realworld`` are reported, never used to choose. One JSON row per split and test set.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.study_randomized_joints import PROBE, REALWORLD, at_working_scale  # noqa: E402
from linknet.config import load_config  # noqa: E402
from linknet.data.datasets import cached_split, generate_randomized, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth  # noqa: E402
from linknet.evaluation.protocol import detection_summary, joint_record  # noqa: E402
from linknet.fileio import atomic_write_bytes  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import build_stages  # noqa: E402
from linknet.vision.foreground import foreground_mask  # noqa: E402
from linknet.vision.learned import FusedJointDetector, LearnedJointDetector, fit_fusion, train_learned_detector  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402


def _parts(stages):
    """:meth:`FusedJointDetector.parts` as the model's stages call it (foreground filter included)."""
    def parts(fused, grey):
        mask = foreground_mask(grey, **stages.foreground) if stages.foreground is not None else None
        return fused.parts(grey, mask, stages.use_context, stages.proposal_threshold)
    return parts


def evaluate_set(model, fused: FusedJointDetector, samples) -> dict:
    """AP and recall of the HOG, learned and fused detectors on ``samples`` (scored in input pixels)."""
    stages = build_stages(model.config, model.joints)
    fused_stages = build_stages(model.config, fused)
    rows = {"hog": [], "learned": [], "fused": []}
    found = {k: 0 for k in rows}
    total, seconds = 0, {k: 0.0 for k in rows}
    for s in samples:
        prep = prepare_image(s.image_path)
        truth = scoring_truth(s.label)
        radius = match_radius(s.label.width, s.label.height)
        for name, detect in (("hog", stages.detect), ("learned", fused.net.detect), ("fused", fused_stages.detect)):
            t0 = time.perf_counter()
            xy, conf = detect(prep.grey)
            seconds[name] += time.perf_counter() - t0
            rec, p2t = joint_record(prep.to_input(np.asarray(xy).reshape(-1, 2)), conf, truth, radius)
            rows[name].append((s.label.subset or "all", rec))
            found[name] += len({int(t) for t in p2t if t >= 0})
        total += truth.linkage.num_joints
    out = {}
    for name in rows:
        summary = detection_summary(rows[name])
        out[name] = {"ap": summary["ap"], "map": summary["map"], "recall": found[name] / max(total, 1),
                     "detections": summary["detections"] / max(len(samples), 1)}
    out["seconds_per_image"] = {k: v / max(len(samples), 1) for k, v in seconds.items()}
    out["images"] = len(samples)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--randomized", type=int, default=1000)
    p.add_argument("--randomized-data", default="/tmp/linknet-randomized")
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--width", type=int, default=24)
    p.add_argument("--net", default=str(ROOT / "runs" / "learned" / "pinnet.pt"))
    p.add_argument("--fit-images", type=int, default=42)
    p.add_argument("--splits", nargs="+", default=["textbook", "sketch"])
    p.add_argument("--out", default=str(ROOT / "docs" / "results" / "learned" / "joints.jsonl"))
    args = p.parse_args(argv)
    torch.manual_seed(0)
    net_path = Path(args.net)
    if net_path.is_file():
        learned = LearnedJointDetector.from_state(torch.load(net_path, weights_only=False))
    else:
        config = load_config(str(ROOT / "configs" / "textbook.yaml"))
        data = Path(args.randomized_data)
        if not (data / "dataset.json").is_file():
            generate_randomized(data, config, args.randomized, seed=5, progress=True)
        train = at_working_scale(load_dataset(data)[:args.randomized])
        learned = train_learned_detector([g for g, _ in train], [lab for _, lab in train], epochs=args.epochs,
                                         width=args.width, progress=True)
        net_path.parent.mkdir(parents=True, exist_ok=True)
        import io
        buf = io.BytesIO()
        torch.save(learned.to_state(), buf)
        atomic_write_bytes(net_path, buf.getvalue())
        print(json.dumps({"trained": learned.training}), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for split in args.splits:
        model = load_default_model(split)
        model = replace(model, joints=getattr(model.joints, "hog", model.joints))  # its HOG detector alone
        samples = load_dataset(cached_split(split, model.config, progress=True))
        _, held_out = split_subsets(split)
        train = [s for s in samples if s.label.subset not in held_out]
        fit = [train[k] for k in np.random.default_rng(0).permutation(len(train))[:args.fit_images]]
        fit_grey = at_working_scale(fit)
        weights, _ = fit_fusion(model.joints, learned, [g for g, _ in fit_grey], [lab for _, lab in fit_grey],
                                _parts(build_stages(model.config, model.joints)), model.config.evaluate.match_radius)
        fused = FusedJointDetector(model.joints, learned, weights)
        tests = {"held_out_subsets": [s for s in samples if s.label.subset in held_out],
                 "probe_plot_dashed_frame": load_dataset(PROBE) if PROBE.is_dir() else [],
                 "realworld (report only)": load_dataset(REALWORLD)}
        for name, test in tests.items():
            if not test:
                continue
            row = {"split": split, "test": name, "fusion_weights": weights, "net": learned.training,
                   **evaluate_set(model, fused, test)}
            print(json.dumps(row), flush=True)
            with open(out, "a") as f:
                f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
