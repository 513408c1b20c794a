"""Evaluate linknet as in section 6 of the paper, or on any labelled dataset.

    python evaluate.py --split textbook [--conditions 5|all|1,5] [--out OUT] [--logdir LOGDIR]
    python evaluate.py --data DIR --out OUT [--checkpoint CKPT | --style both|textbook|sketch]
    python evaluate.py --held-out textbook|sketch [--checkpoint CKPT | --style both|textbook|sketch]

``--split``: for each of the split's three test subsets, detectors are trained on the other
subsets only, and every test image is scored for joint AP (SVM, CSVM, SVM+FG, CSVM+FG; where the
config's ``learned`` is enabled, also NET+FG and FUSED+FG: the pin network, trained once on the
randomized family, alone and fused with the CSVM), body AP (SVM4, SVM2, |d_g|, |t_g|, SVM6, SVM7
with each foreground-filtered joint method) and, per requested condition of Table 5 (and ours,
9-14), the optimization metrics (solvable, solved, top-1/top-5, user effort ratio).
``--data``: no training; the given (or shipped) model on every image of a SPEC dataset.
``--held-out``: the same on the split's three held-out subsets (what ``--split`` tests on; the
shipped models are trained on the other subsets only). ``--set optimizer.KEY=VALUE`` (repeatable)
changes a search setting, as ``linknet recognize --set`` does; the cache key holds it.

Both write OUT/results.json, OUT/report.md with PNG charts, TensorBoard logs (``--logdir``,
default OUT/tb), and cache each finished image under OUT/cache so that a killed run resumes.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch

from linknet.config import config_to_dict, load_config, save_config
from linknet.data.datasets import cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.errors import LinknetError
from linknet.evaluation.metrics import scoring_truth
from linknet.evaluation.protocol import (
    BODY_LABELS,
    CONDITIONS,
    JOINT_LABELS,
    LEARNED_JOINT_LABELS,
    check_cache_key,
    evaluate_dataset,
    evaluate_split,
    parse_conditions,
)
from linknet.evaluation.report import (
    example_images,
    write_dataset_report,
    write_split_report,
    write_tensorboard,
)
from linknet.executor import make_executor
from linknet.fileio import atomic_write_json
from linknet.interface import DEFAULT_STYLE, STYLES
from linknet.interface.cli import executor_arguments, optimizer_settings
from linknet.interface.recognize import load_default_model, with_optimizer
from linknet.pipeline import load_model, model_stages
from linknet.structure.exact import ENGINES
from linknet.structure.optimize import describe_search


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--split", choices=["textbook", "sketch"], help="the paper's protocol on a generated split")
    what.add_argument("--data", help="a SPEC dataset folder (images/, labels/) to evaluate a trained model on")
    what.add_argument("--held-out", choices=["textbook", "sketch"],
                      help="a trained model on the split's held-out subsets (the images --split tests on; "
                           "the shipped models never train on them)")
    p.add_argument("--out", help="output folder (default: runs/eval-SPLIT or runs/eval-DATANAME)")
    p.add_argument("--logdir", help="TensorBoard log folder (default: OUT/tb)")
    p.add_argument("--config", help="YAML config (default: configs/SPLIT.yaml where it exists); --held-out "
                                    "with a model of another split (both): the config that draws the split")
    p.add_argument("--conditions", help="Table 5 condition ids: 5, 1,5 or all (default: the config's evaluate.conditions)")
    p.add_argument("--max-images", type=int, help="only the first N images of each test subset "
                                                  "(default: the config's evaluate.max_images; 0 = all)")
    p.add_argument("--train-images", type=int, help="training images per held-out subset, drawn from "
                                                    "the other subsets (default: the config's "
                                                    "evaluate.train_images; 0 = all, the paper's protocol)")
    p.add_argument("--checkpoint", help="--data, --held-out: a model checkpoint (default: the shipped model of --style)")
    p.add_argument("--style", choices=STYLES, default=None,
                   help="--data, --held-out: which shipped model (default: both, one model for every "
                        "style; --held-out: the split's)")
    p.add_argument("--ground-ground-edges", choices=["keep", "optional", "drop"],
                   help="how labelled frame links between ground pivots are scored (default: the config's)")
    p.add_argument("--engine", choices=ENGINES.names(),
                   help="--data: the structure search (default: the model's config, optimizer.engine)")
    p.add_argument("--set", action="append", default=[], metavar="optimizer.KEY=VALUE",
                   help="change a search setting of the model (--data, --held-out) or the config (--split), "
                        "e.g. --set optimizer.tracer_prior=null")
    p.add_argument("--seed", type=int, default=0, help="--data: optimizer seed")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    executor_arguments(p)
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(1)
    start, start_cpu = time.perf_counter(), time.process_time()
    with make_executor(args.workers, args.scheduler) as executor:
        print(f"evaluate: images recognized {executor.where}", file=sys.stderr)
        out, report = (split_main if args.split else data_main)(args, executor)
    print(f"wrote {out / 'results.json'} and {report} in {time.perf_counter() - start:.0f} s "
          f"({time.process_time() - start_cpu:.0f} s CPU in this process)", file=sys.stderr)
    return 0


def _finish(results: dict, out: Path, start: float, start_cpu: float) -> None:
    results["wall_seconds"] = time.perf_counter() - start
    # one thread: CPU time is what the run costs on an otherwise idle core
    results["cpu_seconds"] = time.process_time() - start_cpu
    atomic_write_json(out / "results.json", results)


def split_main(args, executor=None) -> tuple[Path, Path]:
    """``--split``: the paper's protocol; returns the output folder and the report."""
    start, start_cpu = time.perf_counter(), time.process_time()
    default = Path("configs") / f"{args.split}.yaml"
    config = load_config(args.config or (default if default.is_file() else None),
                         {f"optimizer.{k}": v for k, v in optimizer_settings(args.set).items()})
    config = _with_eval(config, args, split=args.split)
    out = Path(args.out or f"runs/eval-{args.split}")
    conditions = parse_conditions(args.conditions) if args.conditions else parse_conditions(config.evaluate.conditions)
    joints = JOINT_LABELS + (LEARNED_JOINT_LABELS if config.learned.enabled else ())
    print(f"evaluate: {args.split} split, conditions {', '.join(map(str, conditions))} of Table 5 "
          f"(9-14: ours) ({'; '.join(CONDITIONS[c].name for c in conditions)}), joint AP of "
          f"{len(joints)} methods, body AP of {sum(j.endswith('+FG') for j in joints) * len(BODY_LABELS)} combinations, "
          f"{config.optimizer.runs} NSGA-II runs per image (11-14: the exact search), "
          f"{'all' if not config.evaluate.max_images else f'the first {config.evaluate.max_images}'} "
          f"images of each test subset, detectors trained on "
          f"{config.evaluate.train_images or 'all'} images of the other subsets "
          f"({config.bodies.folds}-fold stacking) -> {out}", file=sys.stderr)
    # every setting but which conditions and how many test images: those only add or skip
    # cached files
    key = config_to_dict(config)
    key["evaluate"] = {k: v for k, v in key["evaluate"].items() if k not in ("conditions", "max_images")}
    check_cache_key(out, {"split": args.split, "config": key})
    save_config(out / "config.yaml", config)
    results, records = evaluate_split(args.split, config, out, conditions, config.evaluate.max_images,
                                      progress=not args.no_progress,
                                      log=lambda m: print(f"evaluate: {m}", file=sys.stderr), executor=executor)
    _finish(results, out, start, start_cpu)
    report = write_split_report(results, records, out)
    samples = [s for s in load_dataset(cached_split(args.split, config)) if s.label.subset in results["subsets"]]
    first = {}
    for s in samples:
        first.setdefault(s.label.subset, s)
    images = example_images(list(first.values()), out / "predictions" / f"c{conditions[0]}",
                            config.evaluate.tensorboard_images)
    write_tensorboard(args.logdir or out / "tb", results, records, images)
    print("joint mAP: " + ", ".join(f"{m} {v['map']:.3f}" for m, v in results["joint_ap"].items()
                                     if v["map"] is not None))
    print("body mAP: " + ", ".join(f"{m} {v['map']:.3f}" for m, v in results["body_ap"].items()
                                    if v["map"] is not None))
    for c in conditions:
        o = results["optimization"][str(c)]
        print(f"condition {c}: " + ", ".join(f"{k} {o[k]:.3f}" for k in
                                             ("solvable", "solved", "top1", "top5", "user_effort_ratio")
                                             if o.get(k) is not None))
    return out, report


def held_out_config(model_config, args):
    """The config that draws ``--held-out``'s split: the model's own where it was trained on
    that split (its images, cached where it caches them), else the split's (``--config``, or
    configs/SPLIT.yaml): a model trained on both splits draws six sketches a sketcher, not the
    sketch split's ten."""
    if model_config.data.split == args.held_out and not args.config:
        return model_config
    default = Path("configs") / f"{args.held_out}.yaml"
    return load_config(args.config or (default if default.is_file() else None))


def data_main(args, executor=None) -> tuple[Path, Path]:
    """``--data``: a trained model on a SPEC dataset; returns the output folder and the report."""
    start, start_cpu = time.perf_counter(), time.process_time()
    args.style = args.style or args.held_out or DEFAULT_STYLE
    model = load_model(args.checkpoint) if args.checkpoint else load_default_model(args.style)
    if args.held_out:
        data = cached_split(args.held_out, held_out_config(model.config, args), progress=not args.no_progress)
        held_out = split_subsets(args.held_out)[1]
        samples = [s for s in load_dataset(data) if s.label.subset in held_out]
        out = Path(args.out or f"runs/eval-held-out-{args.held_out}")
    else:
        data = Path(args.data)
        samples = load_dataset(data)
        out = Path(args.out or f"runs/eval-{data.resolve().name}")
    model = with_optimizer(model, optimizer_settings(args.set))
    if args.engine:
        model = replace(model, config=replace(model.config, optimizer=replace(model.config.optimizer,
                                                                              engine=args.engine)))
    config = _with_eval(model.config, args)
    ev = config.evaluate
    check_cache_key(out, {"checkpoint": str(Path(args.checkpoint).resolve()) if args.checkpoint else f"shipped {args.style}",
                          "seed": args.seed, "match_radius": ev.match_radius,
                          "ground_ground_edges": ev.ground_ground_edges, "ghost_joints": ev.ghost_joints,
                          "optimizer": config_to_dict(config.optimizer)})
    print(f"evaluate: {len(samples)} images of {data}{' (held-out subsets)' if args.held_out else ''} with {args.checkpoint or f'the shipped {args.style} model'}"
          f", {describe_search(config.optimizer)}, ground-ground edges '{ev.ground_ground_edges}', "
          f"ghost joints '{ev.ghost_joints}' -> {out}", file=sys.stderr)
    results, records = evaluate_dataset(
        model_stages(model), samples, out, ev.match_radius,
        truth_of=lambda label: scoring_truth(label, ev.ground_ground_edges, ev.ghost_joints),
        seed=args.seed, progress=not args.no_progress, executor=executor)
    results["conventions"] = {"ground_ground_edges": ev.ground_ground_edges, "ghost_joints": ev.ghost_joints}
    _finish(results, out, start, start_cpu)
    report = write_dataset_report(results, records, out, str(data))
    write_tensorboard(args.logdir or out / "tb", results, records,
                      example_images(samples, out / "predictions", ev.tensorboard_images))
    print(", ".join(f"{k} {results[k]:.3f}" for k in
                    ("joint_ap", "body_ap", "solvable", "solved", "top1", "top5", "user_effort_ratio")
                    if results.get(k) is not None))
    return out, report


def _with_eval(config, args, split: str | None = None):
    """The config with the command line's evaluation settings applied."""
    ev = config.evaluate
    if args.max_images is not None:
        ev = replace(ev, max_images=args.max_images)
    if args.train_images is not None:
        ev = replace(ev, train_images=args.train_images)
    if args.ground_ground_edges:
        ev = replace(ev, ground_ground_edges=args.ground_ground_edges)
    config = replace(config, evaluate=ev)
    if split:
        config = replace(config, data=replace(config.data, split=split))
    return config


if __name__ == "__main__":
    try:
        sys.exit(main())
    except LinknetError as e:
        print(f"evaluate: error: {e}", file=sys.stderr)
        sys.exit(2)
