"""Geodesic features for 20 candidate joints on one 800 x 600 figure (issue target: < 0.5 s).

The reference is the straightforward computation: one full-image MCP per joint
(:func:`linknet.vision.geodesic.geodesic_features_reference`); the measured one is the bounded search
(crop, symmetric pairs, early stop, coarse grid for far pairs).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from PIL import Image, ImageDraw

from linknet.vision.geodesic import geodesic_features, geodesic_features_reference


def figure(seed: int = 0, width: int = 800, height: int = 600, candidates: int = 20):
    """A linkage drawn as bars and pin rings with ground hatching; 7 true + random false joints."""
    rng = np.random.default_rng(seed)
    joints = np.array([[200, 420], [560, 430], [260, 250], [520, 220], [390, 150], [650, 300],
                       [420, 330]], float) + rng.uniform(-20, 20, (7, 2))
    img = Image.new("L", (width, height), 255)
    draw = ImageDraw.Draw(img)
    for i, j in [(0, 2), (2, 3), (1, 3), (2, 4), (3, 4), (3, 5), (5, 6), (1, 6)]:
        draw.line([tuple(joints[i]), tuple(joints[j])], fill=0, width=3)
    for x, y in joints:
        draw.ellipse([x - 6, y - 6, x + 6, y + 6], outline=0, fill=255, width=2)
    for x, y in joints[:2]:
        draw.line([(x - 25, y + 15), (x + 25, y + 15)], fill=0, width=2)
        for t in range(-25, 25, 8):
            draw.line([(x + t, y + 15), (x + t - 6, y + 24)], fill=0, width=1)
    false = rng.uniform([100, 100], [width - 100, height - 100], (candidates - len(joints), 2))
    return np.asarray(img, np.float32) / 255.0, np.concatenate([joints, false])


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def run(quick: bool = False) -> dict:
    grey, joints = figure()
    seconds = _best(lambda: geodesic_features(grey, joints), 1 if quick else 3)
    # what the body detector computes: the same plus which joints each path passes (SVM6)
    with_through = _best(lambda: geodesic_features(grey, joints, through=True), 1 if quick else 3)
    reference = _best(lambda: geodesic_features_reference(grey, joints), 1)
    t, d = geodesic_features(grey, joints)
    t_ref, d_ref = geodesic_features_reference(grey, joints)
    iu = np.triu_indices(len(joints), 1)
    return {"geodesic_20_joints": {
        "seconds": seconds, "seconds_with_passed_joints": with_through,
        "reference_seconds": reference, "joints": len(joints),
        "image": list(grey.shape[::-1]),
        "max_time_error": float(np.abs(t - t_ref)[iu].max()),
        "p90_distance_error": float(np.quantile(np.abs(d - d_ref)[iu], 0.9))}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats, as bench/run.py --quick")
    args = p.parse_args(argv)
    print(json.dumps(run(quick=args.quick)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
