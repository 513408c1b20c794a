"""Seconds an image of the vision stages (joints, then pairs) of a shipped model (issue 15's 0.3 s).

    python bench/study_vision_seconds.py [--style textbook|sketch] [--threads 1 2] [--images 12]

Draws ``images`` new 800 x 600 images of the style's split (training subsets and held-out ones in
turn, seed 778; grey in [0, 1] at the working size, as ``linknet recognize`` passes them on), and times the model's joint detection
(HOG, CSVM, foreground, pin network, fusion) and pair scoring (SVM8 with the pair verifier) on
each after one warm-up image, at each torch thread count. Prints seconds an image per stage.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.config import Config  # noqa: E402
from linknet.data.datasets import make_sample, split_plan  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import model_stages  # noqa: E402

SEED = 778  # no training run or evaluation draws from it


def images(style: str, count: int) -> list:
    config = Config()
    plan = split_plan(style, config, count + 1)
    return [make_sample(style, k, subset, config, SEED)[0].image.mean(axis=2) / 255.0
            for k, (_, subset) in enumerate(plan)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--style", choices=["textbook", "sketch"], default="textbook")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--images", type=int, default=12)
    args = p.parse_args(argv)
    stages = model_stages(load_default_model(args.style))
    greys = images(args.style, args.images)
    rows = []
    for threads in args.threads:
        torch.set_num_threads(threads)
        stages.score_pairs(greys[0], *stages.detect(greys[0]))  # warm-up
        joints = pairs = 0.0
        for grey in greys[1:]:
            t0 = time.perf_counter()
            xy, conf = stages.detect(grey)
            t1 = time.perf_counter()
            stages.score_pairs(grey, xy, conf)
            joints, pairs = joints + t1 - t0, pairs + time.perf_counter() - t1
        n = len(greys) - 1
        rows.append({"style": args.style, "threads": threads, "joints": joints / n, "pairs": pairs / n,
                     "total": (joints + pairs) / n, "images": n})
        print(f"{args.style}, {threads} thread(s): joints {joints / n:.3f} s + pairs {pairs / n:.3f} s "
              f"= {(joints + pairs) / n:.3f} s an image ({n} images)")
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
