"""The whole mechanism on a panel of the images ``tests/test_inference.py`` draws, many seeds each.

    python bench/study_inference_panel.py [--checkpoint MODEL.pt] [--seeds 12] [--json OUT]

The tests each draw one image of a family (a stick-diagram look: the Watt and Stephenson
six-bars, and a crank-rocker with its frame a dashed line and no ground symbols) and ask that
the model rank its truth first. One seed can be a knife-edge (a pair scored just above or below
g2's 0), so this draws seeds ``0 .. seeds - 1`` of each, recognizes each image as ``linknet
recognize`` does, and counts the solvable images and those whose first answer is right, per
family. Default: the shipped textbook model. Training families only.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.data.datasets import stick_diagram_sample  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct, solvable  # noqa: E402
from linknet.fileio import atomic_write_json, save_image  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import load_model, recognize_image  # noqa: E402
from linknet.vision.prepare import prepare_image  # noqa: E402

#: (family, the frame drawn dashed with no ground symbols), as the tests draw them
PANEL = (("watt1", False), ("watt2", False), ("stephenson1", False), ("stephenson2", False),
         ("stephenson3", False), ("fourbar-crank-rocker", True))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--checkpoint", default=None, help="a model (default: the shipped textbook model)")
    p.add_argument("--seeds", type=int, default=12)
    p.add_argument("--json", default=None, help="also write the counts here")
    args = p.parse_args(argv)
    model = load_model(args.checkpoint) if args.checkpoint else load_default_model("textbook")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for family, dashed in PANEL:
            name = family + (" (dashed frame)" if dashed else "")
            marks = []
            for seed in tqdm(range(args.seeds), desc=name, unit="image", leave=False):
                image, label = stick_diagram_sample(family, seed, dashed)
                path = Path(tmp) / label.image
                save_image(path, image.image)
                rec = recognize_image(model, prepare_image(path), seed=0)
                truth, radius = scoring_truth(label), match_radius(label.width, label.height)
                marks.append((bool(solvable(rec.candidates, truth, radius)),
                              bool(solution_correct(rec.solutions[0].linkage, truth, radius))))
            rows[name] = {"images": len(marks), "solvable": sum(s for s, _ in marks),
                          "first": sum(f for _, f in marks),
                          "first_seeds": [k for k, (_, f) in enumerate(marks) if f]}
            print(f"{name:36s} solvable {rows[name]['solvable']:2d} / {len(marks)}, first {rows[name]['first']:2d}",
                  flush=True)
    total = {k: sum(r[k] for r in rows.values()) for k in ("images", "solvable", "first")}
    print(f"{'all':36s} solvable {total['solvable']:2d} / {total['images']}, first {total['first']:2d}")
    if args.json:
        atomic_write_json(args.json, {"checkpoint": args.checkpoint or "shipped textbook", "families": rows,
                                      "total": total})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
