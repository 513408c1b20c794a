"""Study: would the structure search do better with more of g2's pairs as candidate edges?

    python bench/study_candidate_cut.py DATA [DATA ...] --style textbook|sketch [--workers 2]

g2 passes the pairs of positive score (section 5.2.2) and h2 drops the joints left without one;
a true edge scored below 0, or a true joint whose pairs all are, makes the image unsolvable. On
every image of the labelled folders ``DATA`` (new images of the training subsets: ``linknet
generate --seed N``; the held-out subsets' images are left out) the shipped model's vision runs
once, and its pairs are cut five ways: at 0 (the pipeline as it is), at -0.5 (every pair above),
"rescue" (at 0, and each joint that would be dropped keeps its two best pairs above -0.75), and
"close" (at 0, and each pair above -0.75 or -1.5 that closes a triangle of two pairs above 0).
Each set of candidates then goes the pipeline's way (calibrated, the drawing's dashed frames and
ground symbols read, the model's search, the frame moved onto a dashed link). Printed per cut:
images, solvable, first and top 5 (whole mechanisms), the user effort ratio, candidate edges an
image and the search's seconds. The held-out subsets and the real drawings take no part.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.study_drawn_frame import _working  # noqa: E402
from linknet.candidates import Candidates  # noqa: E402
from linknet.data.datasets import split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth  # noqa: E402
from linknet.evaluation.protocol import optimization_record  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import drawn_evidence, model_stages, vision_stages, with_drawn_frames  # noqa: E402
from linknet.vision.bodies import filter_unused_joints  # noqa: E402
from linknet.vision.geodesic import dash_reader  # noqa: E402

CUTS = ("0", "-0.5", "rescue", "close-0.75", "close-1.5")
RESCUE_FLOOR, RESCUE_PAIRS = -0.75, 2
_STAGES = {}


def kept(pairs: np.ndarray, score: np.ndarray, cut: str) -> np.ndarray:
    """The mask of the pairs that become candidate edges under ``cut`` (one of :data:`CUTS`)."""
    if cut.startswith("close"):
        return closing(pairs, score, float(cut[len("close"):]))
    if cut != "rescue":
        return score > float(cut)
    keep = score > 0
    joined = np.zeros(int(pairs.max()) + 1 if len(pairs) else 0, bool)
    joined[pairs[keep].reshape(-1)] = True
    for j in np.flatnonzero(~joined):
        mine = np.flatnonzero(((pairs[:, 0] == j) | (pairs[:, 1] == j)) & (score > RESCUE_FLOOR))
        keep[mine[np.argsort(-score[mine])][:RESCUE_PAIRS]] = True
    return keep


def closing(pairs: np.ndarray, score: np.ndarray, floor: float) -> np.ndarray:
    """The pairs above 0, and each pair above ``floor`` that closes a triangle of two of them
    (the third side of a ternary plate whose two other sides were seen)."""
    keep = score > 0
    n = int(pairs.max()) + 1 if len(pairs) else 0
    adj = np.zeros((n, n), bool)
    adj[pairs[keep, 0], pairs[keep, 1]] = adj[pairs[keep, 1], pairs[keep, 0]] = True
    common = (adj[pairs[:, 0]] & adj[pairs[:, 1]]).any(axis=1) if n else np.zeros(0, bool)
    return keep | ((score > floor) & common)


def _setup(style: str) -> None:
    _STAGES["stages"] = model_stages(load_default_model(style))


def _one(job) -> dict:
    stages = _STAGES["stages"]
    grey, label = _working(*job)  # the image at working scale, its label mapped there
    truth = scoring_truth(label)
    radius = match_radius(grey.shape[1], grey.shape[0])
    xy, conf, pairs, score = vision_stages(stages, grey)
    dashed = dash_reader(grey)
    out = {}
    for cut in CUTS:
        keep = kept(pairs, score, cut)
        cands = filter_unused_joints(Candidates(xy, conf, pairs[keep], score[keep]))
        cands = drawn_evidence(stages, stages.calibrate(cands), grey, dashed)
        t0 = time.perf_counter()
        result = with_drawn_frames(stages.optimize(cands, 0), grey, dashed)
        record = optimization_record(cands, result, truth, radius)
        out[cut] = {"solvable": record["solvable"], "rank": record["merged_rank"],
                    "effort": record["user_effort_ratio"], "edges": len(cands.edges),
                    "seconds": time.perf_counter() - t0}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("data", nargs="+")
    p.add_argument("--style", choices=["textbook", "sketch"], required=True)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    held_out = split_subsets(args.style)[1]
    jobs = [(s.image_path, s.label) for d in args.data for s in load_dataset(d) if s.label.subset not in held_out]
    with ProcessPoolExecutor(args.workers, initializer=_setup, initargs=(args.style,)) as pool:
        rows = list(tqdm(pool.map(_one, jobs), total=len(jobs), desc="images", unit="image", disable=None))
    for cut in CUTS:
        r = [row[cut] for row in rows]
        print(json.dumps({"cut": cut, "images": len(r), "solvable": sum(x["solvable"] for x in r),
                          "first": sum(x["rank"] == 1 for x in r),
                          "top5": sum(x["rank"] is not None and x["rank"] <= 5 for x in r),
                          "user_effort_ratio": round(float(np.mean([x["effort"] for x in r])), 4),
                          "edges_per_image": round(float(np.mean([x["edges"] for x in r])), 1),
                          "search_seconds": round(float(np.mean([x["seconds"] for x in r])), 3)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
