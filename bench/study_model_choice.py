"""Choose the model per image by the log posterior of each model's top answer (issue 15).

    python evaluate.py --data DIR --style textbook --out A    (or --held-out SPLIT)
    python evaluate.py --data DIR --style sketch --out B
    python bench/study_model_choice.py A B [--labels DIR/labels] [--offsets 0 2 4 ...]

For every image that both evaluations scored, the rule takes the sketch model's answers where
its top answer's log posterior (the exact search's score, ``optimization.log_posterior`` in
``OUT/cache/NAME.json``) plus ``offset`` nats beats the textbook model's. Prints, per offset, how
often the rule picks the model of the image's kind (the label's ``kind``: sketch -> the sketch
model, textbook and render -> the textbook model; ``--labels``, else the kind ``--kind`` names
for every image) and how many images the chosen answers get right first, beside each model
alone. Choose an offset on new images of the training subsets only.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path


def top_log_posterior(out: Path, name: str) -> float:
    record = json.loads((out / "cache" / f"{name}.json").read_text())
    scores = record["optimization"].get("log_posterior") or [float("-inf")]
    return float(scores[0])


def image_kinds(labels: Path | None, names, kind: str | None) -> dict:
    if labels is None:
        return {n: kind for n in names}
    return {n: json.loads((labels / f"{n}.json").read_text()).get("kind") for n in names}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("textbook", type=Path, help="evaluate.py's output folder with the textbook model")
    p.add_argument("sketch", type=Path, help="the same images with the sketch model")
    p.add_argument("--labels", type=Path, help="the dataset's labels/ (each image's kind)")
    p.add_argument("--kind", choices=["textbook", "sketch"], help="the kind of every image (without --labels)")
    p.add_argument("--offsets", type=float, nargs="+", default=[0.0, 2.0, 4.0, 6.0, 10.0, 15.0])
    args = p.parse_args(argv)
    a = json.loads((args.textbook / "results.json").read_text())["per_image"]
    b = json.loads((args.sketch / "results.json").read_text())["per_image"]
    names = sorted(set(a) & set(b))
    kinds = image_kinds(args.labels, names, args.kind)
    lp = {n: (top_log_posterior(args.textbook, n), top_log_posterior(args.sketch, n)) for n in names}
    first = {"textbook": sum(a[n]["merged_rank"] == 1 for n in names),
             "sketch": sum(b[n]["merged_rank"] == 1 for n in names)}
    rows = []
    for offset in args.offsets:
        sketch = {n: lp[n][1] + offset > lp[n][0] for n in names}
        right = sum(sketch[n] == (kinds[n] == "sketch") for n in names if kinds[n])
        chosen = sum((b if sketch[n] else a)[n]["merged_rank"] == 1 for n in names)
        rows.append({"offset": offset, "style_right": right / max(1, sum(bool(kinds[n]) for n in names)),
                     "top1_images": chosen, **first, "images": len(names)})
        print(f"offset {offset:5.1f}: the image's model {rows[-1]['style_right']:.3f}, first {chosen} of "
              f"{len(names)} (textbook model {first['textbook']}, sketch model {first['sketch']})")
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
