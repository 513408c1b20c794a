"""Study: what kind of mistake each wrong first answer of an evaluated dataset is.

    python bench/study_answer_kinds.py OUT DATA [OUT DATA ...] [--json FILE]

OUT is an ``evaluate.py --data DATA --out OUT`` (or ``--held-out``) folder; images it has no
prediction of are left out. The first answer (``OUT/predictions/NAME.json``) is set against the
label (SPEC section 3: its joints matched one to one within the match radius, detections on a
labelled extra point dropped as the scorer drops them) and named by the first kind that fits:

- ``right``: the scorer's :func:`~linknet.evaluation.metrics.solution_correct` (joints and
  edges; the pivots are not scored);
- ``+frame`` / ``-frame``: the true joints and edges with edges between two of its pivots added
  (a frame link the label does not have: a reference line, hatching) / left out;
- ``edges``: the true joints, other edges;
- ``tracer``: a joint on a labelled extra point (a coupler point drawn like a pin) taken as a
  joint, ``tracer pivot`` where it is grounded;
- ``joints``: other joints (true ones left out, false ones taken).

Each image is also marked solvable or not (``OUT/cache/NAME.json``). Prints the counts per
folder and the images of each kind.
"""
import argparse
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from linknet.candidates import read_recognition
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import IGNORED, match_joints, match_radius, scoring_truth, solution_correct
from linknet.fileio import atomic_write_json, read_json


def kind(solution, truth, radius: float) -> str:
    """The kind of one first answer (module docstring)."""
    lk, true_lk = solution.linkage, truth.linkage
    if solution_correct(lk, truth, radius):
        return "right"
    # each answer joint to a true joint (the evaluation's matching; IGNORED: on an extra point)
    order = -np.arange(lk.num_joints)  # no confidences: the answer's own order
    to_true = match_joints(lk.joints, order, true_lk.joints, radius, truth.ignore_xy).pred_to_true
    on_extra = set(np.flatnonzero(to_true == IGNORED).tolist())
    if on_extra:
        return "tracer pivot" if on_extra & set(lk.ground) else "tracer"
    if (to_true < 0).any() or lk.num_joints != true_lk.num_joints:
        return "joints"
    match = dict(enumerate(to_true.tolist()))
    edges = {tuple(sorted((match[a], match[b]))) for a, b in lk.edges}
    true_edges = {tuple(sorted(e)) for e in true_lk.edges}
    ground = {match[g] for g in lk.ground}
    added, lost = edges - true_edges, true_edges - edges
    if not lost and all(a in ground and b in ground for a, b in added):
        return "+frame"
    if not added and all(a in true_lk.ground and b in true_lk.ground for a, b in lost):
        return "-frame"
    return "edges"


def answer_kinds(out: Path, data: str) -> dict[str, list[tuple[str, bool]]]:
    """``{kind: [(image, solvable), ...]}`` of the evaluated images of ``data``."""
    kinds: dict[str, list[tuple[str, bool]]] = defaultdict(list)
    for sample in load_dataset(data):
        name = Path(sample.image_path).stem
        path = out / "predictions" / f"{name}.json"
        if not path.exists():
            continue
        _, _, solutions = read_recognition(path)
        cache = out / "cache" / f"{name}.json"
        solvable = cache.exists() and bool(read_json(cache)["optimization"]["solvable"])
        label = sample.label
        truth = scoring_truth(label)
        radius = match_radius(label.width, label.height)
        k = kind(solutions[0], truth, radius) if solutions else "joints"
        kinds[k].append((name, solvable))
    return kinds


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("pairs", nargs="+", help="OUT DATA [OUT DATA ...]")
    p.add_argument("--json", help="write the kinds of every folder here")
    args = p.parse_args(argv)
    if len(args.pairs) % 2:
        p.error("give OUT and DATA in pairs")
    report, totals, solvable_totals = {}, Counter(), Counter()
    for out, data in zip(args.pairs[::2], args.pairs[1::2]):
        kinds = answer_kinds(Path(out), data)
        report[out] = {k: [n for n, _ in v] for k, v in kinds.items()}
        counts = {k: len(v) for k, v in sorted(kinds.items())}
        solvable = {k: sum(s for _, s in v) for k, v in sorted(kinds.items())}
        totals.update(counts)
        solvable_totals.update(solvable)
        print(out, "  ".join(f"{k} {counts[k]} ({solvable[k]} solvable)" for k in counts))
    print("all", "  ".join(f"{k} {totals[k]} ({solvable_totals[k]} solvable)" for k in sorted(totals)))
    if args.json:
        atomic_write_json(args.json, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
