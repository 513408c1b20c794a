"""Per image of an evaluated dataset: the true joints and edges the optimizer never sees.

    python bench/missed_pieces.py OUT DATA [--json FILE]

OUT is an ``evaluate.py --data DATA --out OUT`` (or ``--held-out``) folder; images it has no
prediction of (the training subsets of a split, for ``--held-out``) are left out. A true joint is missed when no candidate
joint (``OUT/predictions/NAME.json``, after h2) lies within the match radius; a required true
edge (SPEC section 3, the labels' conventions as the evaluation keeps them) is missed when no
candidate edge joins candidates near both of its ends. Prints one line an image and the totals.
"""
import argparse
import json
from pathlib import Path

import numpy as np

from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import match_radius, scoring_truth
from linknet.fileio import atomic_write_json


def missed(prediction: dict, label) -> dict:
    """``{joints, joints_missed, edges, edges_missed}`` of one image."""
    cands = np.array([j[:2] for j in prediction["candidates"]["joints"]], float).reshape(-1, 2)
    edges = {(min(a, b), max(a, b)) for a, b, _ in prediction["candidates"]["edges"]}
    truth = scoring_truth(label)
    true_xy = np.asarray(truth.linkage.joints, float).reshape(-1, 2)
    radius = match_radius(prediction["width"], prediction["height"])
    near = [set(np.nonzero(np.linalg.norm(cands - x, axis=1) <= radius)[0].tolist()) for x in true_xy]
    required = list(truth.required_edges)
    lost = sum(1 for i, j in required
               if not any((min(a, b), max(a, b)) in edges for a in near[i] for b in near[j] if a != b))
    return {"joints": len(true_xy), "joints_missed": sum(1 for n in near if not n),
            "edges": len(required), "edges_missed": lost}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("out", help="an evaluate.py --data output folder")
    p.add_argument("data", help="the SPEC dataset it evaluated")
    p.add_argument("--json", help="also write the table here")
    args = p.parse_args(argv)
    rows = {}
    for sample in load_dataset(args.data):
        name = Path(sample.image_path).stem
        path = Path(args.out) / "predictions" / f"{name}.json"
        if not path.is_file():
            continue
        prediction = json.loads(path.read_text())
        rows[name] = missed(prediction, sample.label)
        r = rows[name]
        print(f"{name:32s} joints {r['joints_missed']}/{r['joints']} missed, edges {r['edges_missed']}/{r['edges']}")
    total = {k: sum(r[k] for r in rows.values()) for k in ("joints", "joints_missed", "edges", "edges_missed")}
    print(f"total: {total['joints_missed']} of {total['joints']} joints and {total['edges_missed']} of "
          f"{total['edges']} edges without a candidate")
    if args.json:
        atomic_write_json(args.json, {"total": total, "images": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
