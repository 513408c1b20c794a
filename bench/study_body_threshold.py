"""Body keep threshold on TRAINING families (never test, never real world): solvable and top-1.

    python bench/study_body_threshold.py textbook|sketch IMAGES_PER_FAMILY
"""
import argparse
import sys


from linknet.candidates import Candidates
from linknet.config import load_config
from linknet.data.datasets import cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.evaluation.metrics import match_radius, scoring_truth, solution_correct, solvable
from linknet.fileio import load_grey
from linknet.interface.recognize import load_default_model
from linknet.pipeline import detect_joints
from linknet.structure.optimize import optimize
from linknet.vision.bodies import filter_unused_joints


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("per", type=int, help="images per training subset")
    args = p.parse_args(argv)
    split, per = args.split, args.per
    cfg = load_config(f"configs/{split}.yaml"); samples = load_dataset(cached_split(split, cfg))
    train, _ = split_subsets(split)
    model = load_default_model(split)
    pick = [s for sub in train for s in [x for x in samples if x.label.subset == sub][-per:]]
    res = {t: [0, 0, 0] for t in (0.0, -0.5, -1.0)}
    for s in pick:
        g = load_grey(s.image_path); t = scoring_truth(s.label); r = match_radius(800, 600)
        xy, conf = detect_joints(model.joints, g, model.config)
        pairs, pc = model.bodies.score_pairs(g, xy, conf)
        for th in res:
            k = pc > th
            c = filter_unused_joints(Candidates(xy, conf, pairs[k], pc[k]))
            ok = solvable(c, t, r)
            res[th][0] += ok
            if ok:
                sol = optimize(c, model.config.optimizer, seed=0).solutions
                ranks = [i for i, x in enumerate(sol, 1) if solution_correct(x.linkage, t, r)]
                res[th][1] += bool(ranks and ranks[0] == 1); res[th][2] += bool(ranks and ranks[0] <= 5)
    n = len(pick)
    for th, (a, b, c) in res.items():
        print(f"{split} threshold {th}: images {n} solvable {a/n:.2f} top1 {b/n:.2f} top5 {c/n:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
