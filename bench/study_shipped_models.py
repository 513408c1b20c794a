"""Top-1/top-5 of the shipped models on held-out generated images (4 per test subset).

    python bench/study_shipped_models.py textbook|sketch
"""
import argparse
import sys
import time

import numpy as np

from linknet.config import load_config
from linknet.data.datasets import cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct, solvable
from linknet.fileio import load_grey
from linknet.interface.recognize import load_default_model
from linknet.pipeline import recognize


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    args = p.parse_args(argv)
    split = args.split
    cfg = load_config(f"configs/{split}.yaml")
    samples = load_dataset(cached_split(split, cfg))
    _, test = split_subsets(split)
    model = load_default_model(split)
    rows = []
    for sub in test:
        for s in [x for x in samples if x.label.subset == sub][:4]:
            t = time.time()
            rec = recognize(model, load_grey(s.image_path), seed=0)
            truth = scoring_truth(s.label)
            r = match_radius(s.label.width, s.label.height)
            ranks = [k for k, sol in enumerate(rec.solutions, 1) if solution_correct(sol.linkage, truth, r)]
            rows.append((sub, s.name, solvable(rec.candidates, truth, r), ranks[0] if ranks else None, time.time() - t))
            print(rows[-1], flush=True)
    n = len(rows)
    print(f"{split}: images {n}, solvable {sum(r[2] for r in rows)/n:.2f}, top1 {sum(r[3]==1 for r in rows)/n:.2f}, "
          f"top5 {sum(r[3] is not None and r[3]<=5 for r in rows)/n:.2f}, mean s/image {np.mean([r[4] for r in rows]):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
