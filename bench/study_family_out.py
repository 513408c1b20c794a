"""Study: the split protocol on the training subsets alone, one of them left out at a time.

    python bench/study_family_out.py SPLIT OUT SUBSET[,SUBSET...] [--conditions 12,13,14]
        [--workers 2] [--set KEY=VALUE ...]

What ``evaluate.py --split`` measures on the designated held-out subsets (a family or sketcher
never seen in training), measured where a choice may be made: each named training subset is
tested with detectors trained on 30 images of the *other training subsets* (the designated
held-out subsets take no part, neither in training nor in testing), with the split's config
(``configs/SPLIT.yaml``). Resumable in ``OUT`` as the protocol is. Prints the joint AP of every
joint method, the SVM7 body AP of each joint method with bodies, and per condition solvable,
solved, top-1 (also among solvable), top-5 and the user effort ratio. ``--set`` (repeatable)
changes any config key, its value read as YAML (e.g. ``--set learned.fit_out_of_subset=true``).
"""
import argparse
import sys
from pathlib import Path

import torch
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.config import config_to_dict, load_config  # noqa: E402
from linknet.data.datasets import cached_split, split_subsets  # noqa: E402
from linknet.data.labels import load_dataset  # noqa: E402
from linknet.evaluation.protocol import (_subset_samples, cached_pin_network, check_cache_key,  # noqa: E402
                                         evaluate_subset, parse_conditions, split_results)
from linknet.executor import make_executor  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("split", choices=["textbook", "sketch"])
    p.add_argument("out")
    p.add_argument("subsets", help="training subsets to leave out in turn, comma separated")
    p.add_argument("--conditions", default="12,13,14")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    train_subsets, held_out = split_subsets(args.split)
    tests = tuple(args.subsets.split(","))
    unknown = [s for s in tests if s not in train_subsets]
    if unknown:
        p.error(f"not training subsets of the {args.split} split: {', '.join(unknown)}")
    if any("=" not in item for item in args.set):
        p.error("--set takes KEY=VALUE")
    overrides = {k: yaml.safe_load(v) for k, v in (item.split("=", 1) for item in args.set)}
    config = load_config(ROOT / "configs" / f"{args.split}.yaml", overrides)
    conditions = parse_conditions(args.conditions)
    out = Path(args.out)
    key = config_to_dict(config)
    key["evaluate"] = {k: v for k, v in key["evaluate"].items() if k not in ("conditions", "max_images")}
    check_cache_key(out, {"split": args.split, "left_out": list(held_out), "config": key})
    samples = [s for s in load_dataset(cached_split(args.split, config)) if s.label.subset not in held_out]

    def log(message):
        print(message, file=sys.stderr)

    net = cached_pin_network(config, False, log) if config.learned.enabled else None
    records, timings = [], {}
    with make_executor(args.workers, None) as executor:
        for subset in tests:
            train, test = _subset_samples(samples, subset, config, 0)
            subset_records, timings[subset] = evaluate_subset(subset, train, test, config, out,
                                                              conditions, False, log, executor, net)
            records += subset_records
    results = split_results(args.split, records, conditions, config.evaluate.match_radius, timings)
    print("joint mAP:", ", ".join(f"{m} {r['map']:.3f}" for m, r in results["joint_ap"].items()))
    print("body mAP (SVM7):", ", ".join(f"{m} {r['map']:.3f}" for m, r in results["body_ap"].items()
                                         if m.endswith(" SVM7")))
    for c, o in results["optimization"].items():
        print(f"condition {c}: solvable {o['solvable']:.3f}, solved {o['solved']:.3f}, top-1 {o['top1']:.3f} "
              f"({o['top1_solvable']:.3f} among solvable), top-5 {o['top5']:.3f}, "
              f"user effort {o['user_effort_ratio']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
