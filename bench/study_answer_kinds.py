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
folder and the images of each kind. ``--sheet FILE.png``: a contact sheet of the solvable images
whose first answer is wrong, each the label's mechanism beside the first answer, named with its
kind, to look at rather than read.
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


def answer_kinds(out: Path, data: str, wrong: list | None = None) -> dict[str, list[tuple[str, bool]]]:
    """``{kind: [(image, solvable), ...]}`` of the evaluated images of ``data``; ``wrong``: where
    given, gets ``(name, kind, sample, first answer, width, height)`` of every solvable image whose
    first answer is wrong (``width``, ``height``: the recognition's image size)."""
    kinds: dict[str, list[tuple[str, bool]]] = defaultdict(list)
    for sample in load_dataset(data):
        name = Path(sample.image_path).stem
        path = out / "predictions" / f"{name}.json"
        if not path.exists():
            continue
        raw, _, solutions = read_recognition(path)
        cache = out / "cache" / f"{name}.json"
        solvable = cache.exists() and bool(read_json(cache)["optimization"]["solvable"])
        label = sample.label
        truth = scoring_truth(label)
        radius = match_radius(label.width, label.height)
        k = kind(solutions[0], truth, radius) if solutions else "joints"
        kinds[k].append((name, solvable))
        if wrong is not None and solvable and solutions and k != "right":
            wrong.append((name, k, sample, solutions[0], raw.get("width"), raw.get("height")))
    return kinds


def contact_sheet(wrong: list, path: str, columns: int = 2, width: int = 900) -> None:
    """Each wrong first answer as the label's mechanism beside the answer, ``columns`` a row."""
    from PIL import Image, ImageDraw

    from linknet.fileio import load_rgb, save_image
    from linknet.mechanics.linkage import Linkage
    from linknet.viz import draw_linkage, side_by_side

    tiles = []
    for name, k, sample, solution, w, h in wrong:
        rgb = load_rgb(sample.image_path)
        sx, sy = rgb.shape[1] / (w or rgb.shape[1]), rgb.shape[0] / (h or rgb.shape[0])
        lk = solution.linkage
        answer = Linkage(lk.joints * [sx, sy], lk.edges, lk.ground)
        tile = Image.fromarray(side_by_side(draw_linkage(rgb, sample.label.linkage), draw_linkage(rgb, answer)))
        tile.thumbnail((width, width))
        ImageDraw.Draw(tile).text((6, 4), f"{name}: {k} (label | first answer)", fill=(200, 0, 0))
        tiles.append(tile)
    if not tiles:
        return
    cw, ch = max(t.width for t in tiles), max(t.height for t in tiles)
    rows = -(-len(tiles) // columns)
    sheet = Image.new("RGB", (cw * columns, ch * rows), "white")
    for i, tile in enumerate(tiles):
        sheet.paste(tile, ((i % columns) * cw, (i // columns) * ch))
    save_image(path, sheet)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("pairs", nargs="+", help="OUT DATA [OUT DATA ...]")
    p.add_argument("--json", help="write the kinds of every folder here")
    p.add_argument("--sheet", help="draw the solvable images' wrong first answers beside their labels here (PNG)")
    args = p.parse_args(argv)
    if len(args.pairs) % 2:
        p.error("give OUT and DATA in pairs")
    report, totals, solvable_totals = {}, Counter(), Counter()
    wrong: list | None = [] if args.sheet else None
    for out, data in zip(args.pairs[::2], args.pairs[1::2]):
        kinds = answer_kinds(Path(out), data, wrong)
        report[out] = {k: [n for n, _ in v] for k, v in kinds.items()}
        counts = {k: len(v) for k, v in sorted(kinds.items())}
        solvable = {k: sum(s for _, s in v) for k, v in sorted(kinds.items())}
        totals.update(counts)
        solvable_totals.update(solvable)
        print(out, "  ".join(f"{k} {counts[k]} ({solvable[k]} solvable)" for k in counts))
    print("all", "  ".join(f"{k} {totals[k]} ({solvable_totals[k]} solvable)" for k in sorted(totals)))
    if args.json:
        atomic_write_json(args.json, report)
    if args.sheet:
        contact_sheet(wrong, args.sheet)
        print(f"wrote {args.sheet}: {len(wrong)} wrong first answers of solvable images")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
