"""The evaluation protocol of section 6.2 and the numbers of section 6.4.

Two entry points, both resumable (every finished image is cached as JSON, written atomically,
so a killed evaluation picks up where it stopped):

- :func:`evaluate_dataset`: any SPEC dataset with a trained model (no training): joint AP, body
  AP, solvable, solved, top-1/top-5 and the user effort ratio, pooled over the images, and the
  per-image predictions (SPEC section 2) they were computed from.
- :func:`evaluate_split`: the paper's protocol on a generated split. For each of its three test
  subsets, detectors are trained on every other subset (5-fold stacking for the body detector),
  every test image is detected with each joint method (SVM, CSVM, +FG) and each body method
  (SVM4, SVM2, |d_g|, |t_g|), and the optimizer runs ``optimizer.runs`` times per image under
  each requested condition of Table 5.

Both run the recognizer as :mod:`linknet.pipeline` builds and chains it (:func:`linknet.pipeline.recognize`
on *stages*: an object with ``detect``, ``score_pairs`` and ``optimize``, a
:class:`linknet.pipeline.Stages` for a trained model; tests pass small fakes), and keep only the
protocol (subsets, conditions, runs) and its bookkeeping.

Metric conventions (see :mod:`linknet.evaluation.metrics`): matching radius 2 % of the image diagonal;
top-N is counted per optimization run (the paper's "percentage of runs"), over all images and
over solved images; the user effort ratio is computed on the top solution of the merged Pareto
set (the first solution the user is shown, rank 1 of the predictions file).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import torch
from tqdm import tqdm

from linknet.calibration import expected_calibration_error, reliability
from linknet.candidates import Candidates, Solution
from linknet.config import Config, config_to_dict
from linknet.data.datasets import cached_split, randomized_key, split_hash, split_subsets
from linknet.data.labels import load_dataset
from linknet.errors import LinknetError
from linknet.evaluation.metrics import (
    MATCH_FRACTION,
    Truth,
    average_precision,
    correction_steps,
    match_joints,
    match_radius,
    mean_average_precision,
    pair_truth,
    scoring_truth,
    solution_correct,
    solvable,
    user_effort_ratio,
)
from linknet.executor import JobFailed, SerialExecutor
from linknet.fileio import atomic_write, atomic_write_json, load_grey, read_json
from linknet.mechanics.linkage import Linkage
from linknet.pipeline import (
    SubsetDetectors,
    prepare_image,
    recognize,
    train_pin_network,
    train_subset_detectors,
)
from linknet.structure.exact import ENGINES
from linknet.vision.bodies import BODY_METHODS
from linknet.vision.joints import JOINT_METHODS, joint_variants
from linknet.vision.learned import FUSED_VARIANT, LEARNED_VARIANTS, NET_VARIANT, LearnedJointDetector

#: Joint detection methods of Tables 3 and 6 (Table 1's: each joint detector, with and without h1).
JOINT_LABELS = tuple(v.label for v in joint_variants())
#: Joint methods whose detections the body detectors are trained and compared on (Tables 4 and 7).
BODY_JOINT_LABELS = tuple(v.label for v in joint_variants() if v.foreground)
#: The learned joint methods (the pin network alone, fused with the CSVM), scored beside Table 1's
#: where the config's ``learned`` is enabled (their body detectors too).
LEARNED_JOINT_LABELS = tuple(v.label for v in LEARNED_VARIANTS)
#: Body detection methods of Tables 4 and 7, and ours (SVM6, SVM7; see linknet.vision.bodies).
BODY_LABELS = tuple(m.label for m in BODY_METHODS.values() if not m.learned)  # the learned ones: train.py only
TOP_N = (1, 5)


@dataclass(frozen=True)
class Condition:
    """One experimental condition of Table 5 (ids 1-8, NSGA-II), or ours: 9 (CSVM+FG / SVM6), 10
    (CSVM+FG / SVM7), the exact search over calibrated evidence with condition 5's detectors
    (11) and condition 10's (12), and with learned joints (issue 15): the pin network fused with
    the CSVM (13, the shipped models' joints) and alone (14), both with SVM7 bodies."""

    id: int
    joints: str       # "SVM+FG", "CSVM+FG", or learned: "FUSED+FG", "NET+FG"
    bodies: str       # "SVM4", "SVM2", "SVM6" or "SVM7"
    constraints: str  # "naive" or "graph"
    engine: str | None = None  # None: the config's (NSGA-II); "exact": linknet.structure.exact

    def engine_for(self, config: Config) -> str:
        """The structure search this condition runs: its own, else the config's NSGA-II engine
        (``fast`` where the config names a direct engine such as ``exact``)."""
        if self.engine:
            return self.engine
        return "fast" if ENGINES.get(config.optimizer.engine).direct else config.optimizer.engine

    @property
    def learned(self) -> bool:
        """Whether its joints need the pin network (the config's ``learned``)."""
        return self.joints in LEARNED_JOINT_LABELS

    @property
    def name(self) -> str:
        name = f"{self.joints} / {self.bodies} / {'GRAPH-THEORETIC' if self.constraints == 'graph' else 'NAIVE'}"
        return name + (" / EXACT" if self.engine == "exact" else "")


def _condition(id: int, joints: str, bodies: str, constraints: str, engine: str | None = None) -> Condition:
    """A condition named by config names (foreground-filtered ``joints``), labelled from the registries."""
    return Condition(id, JOINT_METHODS[joints].variant(True).label, BODY_METHODS[bodies].label, constraints,
                     engine)


CONDITIONS = {
    c.id: c for c in (
        _condition(1, "svm", "svm4", "naive"), _condition(2, "csvm", "svm4", "naive"),
        _condition(3, "svm", "svm2", "naive"), _condition(4, "csvm", "svm2", "naive"),
        _condition(5, "svm", "svm4", "graph"), _condition(6, "csvm", "svm4", "graph"),
        _condition(7, "svm", "svm2", "graph"), _condition(8, "csvm", "svm2", "graph"),
        _condition(9, "csvm", "svm6", "graph"), _condition(10, "csvm", "svm7", "graph"),
        _condition(11, "svm", "svm4", "graph", "exact"), _condition(12, "csvm", "svm7", "graph", "exact"),
        Condition(13, FUSED_VARIANT.label, BODY_METHODS["svm7"].label, "graph", "exact"),
        Condition(14, NET_VARIANT.label, BODY_METHODS["svm7"].label, "graph", "exact"))
}


def parse_conditions(text: str | Iterable[int]) -> tuple[int, ...]:
    """``"5"``, ``"1,5"`` or ``"all"`` (or a sequence of ids) -> sorted condition ids of Table 5."""
    if isinstance(text, str):
        if text.strip().lower() == "all":
            return tuple(CONDITIONS)
        try:
            ids = [int(p) for p in text.replace(" ", "").split(",") if p]
        except ValueError:
            raise LinknetError(f"conditions must be 'all' or ids 1-14 separated by commas, got {text!r}",
                               "--conditions") from None
    else:
        ids = [int(i) for i in text]
    bad = [i for i in ids if i not in CONDITIONS]
    if bad or not ids:
        raise LinknetError(f"conditions must be ids 1-8 of Table 5 or 9-14 (ours), got {text!r}", "--conditions")
    return tuple(sorted(set(ids)))


# --------------------------------------------------------------------------- per-image records


def detection_record(confidence, is_tp, scored, num_true: int) -> dict:
    """The scored detections of one image for one method: confidences, TP flags, true count."""
    scored = np.asarray(scored, bool)
    return {"conf": [float(c) for c in np.asarray(confidence, np.float64)[scored]],
            "tp": [bool(t) for t in np.asarray(is_tp, bool)[scored]],
            "num_true": int(num_true)}


def joint_record(xy, conf, truth: Truth, radius: float) -> tuple[dict, np.ndarray]:
    """Joint detections of one image scored against the truth; also ``pred_to_true``."""
    m = match_joints(xy, conf, truth.linkage.joints, radius, truth.ignore_xy)
    return detection_record(conf, m.is_tp, m.scored, m.num_true), m.pred_to_true


def body_record(pairs, pair_conf, pred_to_true, truth: Truth) -> dict:
    """Connections (pairs) of one image scored against the true edges.

    The recall denominator is every required true edge, so edges whose joints were missed count
    as missed connections.
    """
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    tp, scored = pair_truth(pairs, pred_to_true, truth.required_edges, truth.optional_edges, pair_conf)
    return detection_record(pair_conf, tp, scored, len(truth.required_edges))


def correct_rank(solutions, truth: Truth, radius: float) -> int | None:
    """1-based rank of the first correct solution (SPEC section 3), else None."""
    for rank, s in enumerate(solutions, start=1):
        lk = s.linkage if isinstance(s, Solution) else s
        if solution_correct(lk, truth, radius):
            return rank
    return None


def optimization_record(candidates: Candidates, result, truth: Truth, radius: float) -> dict:
    """Solvable, per-run rank of the true mechanism, and correction steps of the top solution."""
    runs = [correct_rank(r.solutions, truth, radius) for r in result.runs]
    top = result.solutions[0].linkage if result.solutions else None
    if top is None:
        top = Linkage(np.zeros((0, 2)), [])
    steps = correction_steps(top, truth, radius)
    record = {
        "solvable": bool(solvable(candidates, truth, radius)),
        "solved": any(r is not None for r in runs),
        "run_ranks": runs,
        "merged_rank": correct_rank(result.solutions, truth, radius),
        "steps": int(steps),
        "user_effort_ratio": user_effort_ratio(steps, truth),
        "num_candidate_joints": int(candidates.num_joints),
        "num_candidate_edges": int(len(candidates.edges)),
        "num_solutions": len(result.solutions),
    }
    scores = (getattr(result, "extra", None) or {}).get("log_posterior")
    if scores:  # the exact search's answers' log posteriors, best first
        record["log_posterior"] = [round(float(v), 4) for v in scores]
    if candidates.joint_probability is not None:
        record["calibration"] = calibration_record(candidates, truth, radius)
    return record


def calibration_record(candidates: Candidates, truth: Truth, radius: float) -> dict:
    """The calibrated probability of every scored candidate joint and edge and whether it is true."""
    m = match_joints(candidates.joints, candidates.joint_confidence, truth.linkage.joints, radius, truth.ignore_xy)
    tp, scored = pair_truth(candidates.edges, m.pred_to_true, truth.required_edges, truth.optional_edges,
                            candidates.edge_confidence)
    return {"joint_p": [round(float(p), 5) for p in candidates.joint_probability[m.scored]],
            "joint_true": [bool(t) for t in m.is_tp[m.scored]],
            "edge_p": [round(float(p), 5) for p in candidates.edge_probability[scored]],
            "edge_true": [bool(t) for t in np.asarray(tp)[scored]]}


def calibration_summary(records: list[dict]) -> dict | None:
    """Expected calibration error and reliability bins of the candidates' probabilities over
    images (None unless every record holds them)."""
    cal = [r["calibration"] for r in records if r.get("calibration")]
    if not cal or len(cal) < len(records):
        return None
    out = {}
    for kind in ("joint", "edge"):
        p = np.concatenate([np.asarray(c[f"{kind}_p"], np.float64) for c in cal])
        t = np.concatenate([np.asarray(c[f"{kind}_true"], bool) for c in cal])
        mean_p, frac, count = reliability(p, t)
        out[f"{kind}s"] = {"ece": expected_calibration_error(p, t), "samples": int(len(p)),
                           "mean_probability": [_num(v) for v in mean_p], "fraction_true": [_num(v) for v in frac],
                           "count": [int(v) for v in count]}
    return out


# --------------------------------------------------------------------------- pooling


def _pool(records: list[dict]) -> tuple[np.ndarray, np.ndarray, int]:
    conf = np.concatenate([np.asarray(r["conf"], np.float64) for r in records]) if records else np.zeros(0)
    tp = np.concatenate([np.asarray(r["tp"], bool) for r in records]) if records else np.zeros(0, bool)
    return conf, tp, int(sum(r["num_true"] for r in records))


def detection_summary(per_image: list[tuple[str, dict]]) -> dict:
    """AP pooled over images, per subset, and mAP over subsets, from ``(subset, record)`` pairs."""
    by_subset: dict[str, list[dict]] = {}
    for subset, rec in per_image:
        by_subset.setdefault(subset, []).append(rec)
    per_subset = {s: average_precision(*_pool(recs)) for s, recs in sorted(by_subset.items())}
    conf, tp, n = _pool([rec for _, rec in per_image])
    return {"ap": _num(average_precision(conf, tp, n)), "map": _num(mean_average_precision(per_subset)),
            "per_subset": {s: _num(v) for s, v in per_subset.items()},
            "detections": int(len(conf)), "true_positives": int(tp.sum()), "num_true": n}


def _num(x: float) -> float | None:
    """JSON-safe number: NaN (nothing to score) becomes None."""
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def _mean(values) -> float | None:
    values = [float(v) for v in values]
    return float(np.mean(values)) if values else None


def optimization_summary(per_image: list[tuple[str, dict]], top_n: Iterable[int] = TOP_N) -> dict:
    """Figure 17/20 metrics, pooled over the images (and per subset, and their mean).

    ``solvable``, ``solved``: fractions of images. ``topN``: fraction of runs (of all images)
    whose ordered solutions hold the true mechanism among the first N; ``topN_solvable`` and
    ``topN_solved``: the same over the runs of solvable images (every true joint and edge among
    the candidates) and of solved images (the truth in some run's final front).
    ``user_effort_ratio``: mean over images (``_std`` beside it).
    """
    def summary(recs: list[dict]) -> dict:
        out: dict = {"images": len(recs)}
        if not recs:
            return out
        calibration = calibration_summary(recs)
        if calibration is not None:
            out["calibration"] = calibration
        out["solvable"] = _mean(r["solvable"] for r in recs)
        out["solved"] = _mean(r["solved"] for r in recs)
        runs = [(r["solvable"], r["solved"], rank) for r in recs for rank in r["run_ranks"]]
        for n in top_n:
            hit = [rank is not None and rank <= n for _, _, rank in runs]
            out[f"top{n}"] = _mean(hit)
            out[f"top{n}_solvable"] = _mean(h for (s, _, _), h in zip(runs, hit) if s)
            out[f"top{n}_solved"] = _mean(h for (_, s, _), h in zip(runs, hit) if s)
        # what the recognizer writes: the merged solutions of the runs, best first
        for n in top_n:
            hit = [r.get("merged_rank") is not None and r["merged_rank"] <= n for r in recs]
            out[f"merged_top{n}"] = _mean(hit)
            out[f"merged_top{n}_solvable"] = _mean(h for r, h in zip(recs, hit) if r["solvable"])
        uer = [r["user_effort_ratio"] for r in recs]
        out["user_effort_ratio"] = _mean(uer)
        out["user_effort_ratio_std"] = float(np.std(uer))
        out["mean_steps"] = _mean(r["steps"] for r in recs)
        return out

    by_subset: dict[str, list[dict]] = {}
    for subset, rec in per_image:
        by_subset.setdefault(subset, []).append(rec)
    pooled = summary([rec for _, rec in per_image])
    pooled["per_subset"] = {s: summary(recs) for s, recs in sorted(by_subset.items())}
    keys = [k for k in pooled if k not in ("images", "per_subset", "calibration")]
    pooled["subset_mean"] = {k: _mean(v[k] for v in pooled["per_subset"].values() if v.get(k) is not None)
                             for k in keys}
    return pooled


# --------------------------------------------------------------------------- caching


def cached_json(path: Path, compute: Callable[[], dict], valid: Callable[[dict], bool] = lambda d: True) -> dict:
    """``path`` if it holds a valid result, else ``compute()`` written there atomically.

    A killed run leaves either the whole file or none (atomic rename), so a present, readable
    file is a finished result.
    """
    data = _cached(path, valid)
    if data is None:
        data = compute()
        atomic_write_json(path, data)
    return data


def accumulate_seconds(path: Path, seconds: dict, replace: Iterable[str] = ()) -> dict:
    """Add this run's ``seconds`` to what earlier runs of the same folder stored in ``path``.

    Keys in ``replace`` overwrite the stored value instead. The sum is written atomically and
    returned, so a resumed evaluation reports the whole cost of its results, not the seconds it
    took to read its cached images back.
    """
    spent = read_json(path) if path.is_file() else {}
    for key, value in seconds.items():
        spent[key] = float(value) if key in replace else float(spent.get(key, 0.0)) + float(value)
    atomic_write_json(path, spent)
    return spent


def check_cache_key(out: Path, key: dict) -> None:
    """Tie ``out/cache`` to what its results depend on (``key``, JSON-able).

    The first run writes ``out/cache/key.json``; a later run with a different key is an error
    rather than a silent mix of results computed two ways.
    """
    path = Path(out) / "cache" / "key.json"
    key = json.loads(json.dumps(key))
    if path.is_file():
        try:
            old = read_json(path)
        except LinknetError:
            old = None
        if old is not None and old != key:
            changed = sorted(k for k in set(old) | set(key) if old.get(k) != key.get(k))
            raise LinknetError(f"this output folder holds results computed with other settings "
                               f"({', '.join(changed)} differ); choose another --out or delete its cache/",
                               path.parent.parent)
    atomic_write_json(path, key)


# --------------------------------------------------------------------------- --data mode


RESULT_KEYS = ("joint_ap", "body_ap", "solvable", "solved", "top1", "top5", "user_effort_ratio")


def evaluate_image(stages, grey: np.ndarray, scale: float | tuple[float, float], label, truth: Truth,
                   radius: float, seed: int) -> tuple[dict, dict]:
    """Every stage on one image at working scale (:func:`linknet.pipeline.recognize`); metrics in
    label pixels.

    ``scale``: working pixels per label pixel, one number or ``(sx, sy)``; the stages' points
    are mapped back as the recognizer maps them (pixel centres onto pixel centres).

    Returns:
        ``(record, prediction)``: the metrics record and the SPEC section 2 prediction (with the
        per-run solutions under ``runs``), what ``linknet recognize`` writes for the image.
    """
    scale = (float(scale), float(scale)) if np.isscalar(scale) else (float(scale[0]), float(scale[1]))
    rec = recognize(stages, grey, seed).to_input(scale)
    jrec, p2t = joint_record(rec.joints, rec.joint_confidence, truth, radius)
    brec = body_record(rec.pairs, rec.pair_confidence, p2t, truth)
    orec = optimization_record(rec.candidates, rec.result, truth, radius)
    record = {"joints": jrec, "bodies": brec, "optimization": orec, "seconds": dict(rec.seconds)}
    return record, rec.to_json(label.image, label.width, label.height, runs=True)


def evaluate_dataset(stages, samples: list, out: str | Path, radius_fraction: float = MATCH_FRACTION,
                     truth_of: Callable | None = None, seed: int = 0, progress: bool = False,
                     load: Callable | None = None, executor=None) -> tuple[dict, list[dict]]:
    """Evaluate a trained recognizer on every sample of a SPEC dataset (no training).

    Writes ``out/predictions/NAME.json`` (SPEC section 2) and ``out/cache/NAME.json`` (the
    metrics record) per image; images with both files are not recomputed.

    Args:
        stages: the recognizer's stages (:func:`linknet.pipeline.model_stages` of a trained model).
        samples: :class:`linknet.data.labels.Sample` list.
        out: output folder.
        radius_fraction: matching radius as a fraction of the image diagonal.
        truth_of: ``label -> Truth`` (default :func:`linknet.evaluation.metrics.scoring_truth`).
        seed: optimizer seed (each image gets ``seed`` + its index).
        load: ``path -> (grey at working scale, (sx, sy) working pixels per image pixel)``
            (default: the recognizer's :func:`linknet.pipeline.prepare_image`).
        executor: where the images are recognized (:func:`linknet.executor.make_executor`;
            default this process). Workers read the images at their paths; this process
            writes every file.

    Returns:
        ``(results, records)``: the results dict (:func:`dataset_results`, what results.json
        holds) and the per-image metric records it pooled.
    """
    out = Path(out)
    truth_of = truth_of or scoring_truth
    records: dict[int, dict] = {}
    jobs = []
    for index, sample in enumerate(samples):
        pred_path = out / "predictions" / f"{sample.name}.json"
        cached = _cached(out / "cache" / f"{sample.name}.json", valid=lambda d, p=pred_path: p.is_file())
        if cached is not None:
            records[index] = cached
        else:
            label = sample.label
            jobs.append((index, (sample.name, sample.image_path, label, truth_of(label),
                                 match_radius(label.width, label.height, radius_fraction), seed + index)))
    bar = tqdm(total=len(samples), initial=len(records), desc="images", unit="image", disable=not progress)
    for k, result in (executor or SerialExecutor()).map(_dataset_job, (stages, load or _prepare),
                                                          [item for _, item in jobs]):
        index, (name, *_) = jobs[k]
        record, prediction = _job_result(result, name)
        atomic_write_json(out / "predictions" / f"{name}.json", prediction)
        atomic_write_json(out / "cache" / f"{name}.json", record)
        records[index] = record
        bar.update(1)
    bar.close()
    records = [records[i] for i in range(len(samples))]
    return dataset_results(records, radius_fraction), records


def _dataset_job(shared, item) -> tuple[dict, dict]:
    """One image of :func:`evaluate_dataset`: ``(metrics record, prediction)``."""
    stages, load = shared
    name, image_path, label, truth, radius, seed = item
    grey, scale = load(image_path)
    record, prediction = evaluate_image(stages, grey, scale, label, truth, radius, seed)
    return dict(record, name=name, subset=label.subset or "all", radius=radius), prediction


def _job_result(result, name: str):
    """A job's result, or the one-line error of a job that failed every try (a bad image of a
    dataset is the dataset's error: its numbers would be computed without it)."""
    if isinstance(result, LinknetError):
        raise result
    if isinstance(result, JobFailed):
        raise LinknetError(f"image {name} failed: {result}")
    return result


def _cached(path: Path, valid: Callable[[dict], bool] = lambda d: True) -> dict | None:
    """What :func:`cached_json` would read back from ``path``, or None where it would compute."""
    if path.is_file():
        try:
            data = read_json(path)
            if isinstance(data, dict) and valid(data):
                return data
        except LinknetError:
            pass  # unreadable: compute it again
    return None


def _prepare(path) -> tuple[np.ndarray, tuple[float, float]]:
    prep = prepare_image(path)
    return prep.grey, prep.scale


def dataset_results(records: list[dict], radius_fraction: float) -> dict:
    """results.json of :func:`evaluate_dataset`: SPEC section 4 keys at the top, details below."""
    joints = detection_summary([(r["subset"], r["joints"]) for r in records])
    bodies = detection_summary([(r["subset"], r["bodies"]) for r in records])
    opt = optimization_summary([(r["subset"], r["optimization"]) for r in records])
    results = {
        "joint_ap": joints["ap"], "body_ap": bodies["ap"],
        "solvable": opt.get("solvable"), "solved": opt.get("solved"),
        "top1": opt.get("top1"), "top5": opt.get("top5"),
        "top1_solvable": opt.get("top1_solvable"), "top5_solvable": opt.get("top5_solvable"),
        "top1_solved": opt.get("top1_solved"), "top5_solved": opt.get("top5_solved"),
        "user_effort_ratio": opt.get("user_effort_ratio"),
        "merged_top1": opt.get("merged_top1"), "merged_top1_solvable": opt.get("merged_top1_solvable"),
        "merged_top5_solvable": opt.get("merged_top5_solvable"),
        "calibration": opt.get("calibration"),
        "images": len(records),
        "match_radius": {"fraction_of_diagonal": radius_fraction,
                         "pixels_at_800x600": match_radius(800, 600, radius_fraction)},
        "joints": joints, "bodies": bodies, "optimization": opt,
        "per_image": {r["name"]: {"subset": r["subset"], "radius": r["radius"],
                                  "joint_ap": _num(average_precision(r["joints"]["conf"], r["joints"]["tp"], r["joints"]["num_true"])),
                                  **{k: r["optimization"][k] for k in ("solvable", "solved", "run_ranks", "merged_rank",
                                                                        "steps", "user_effort_ratio")}}
                      for r in records},
        "seconds": {k: float(sum(r["seconds"][k] for r in records)) for k in ("detection", "optimization")},
    }
    return results


# --------------------------------------------------------------------------- the split protocol


def _subset_samples(samples: list, subset: str, config: Config, max_images: int) -> tuple[list, list]:
    """(training, test) samples of held-out ``subset``: the other subsets' images (or
    ``evaluate.train_images`` of them, drawn at random, seeded) and its first ``max_images``."""
    test = [s for s in samples if s.label.subset == subset]
    train = [s for s in samples if s.label.subset != subset]
    if 0 < config.evaluate.train_images < len(train):
        pick = np.random.default_rng(config.train.seed).choice(len(train), config.evaluate.train_images, replace=False)
        train = [train[i] for i in sorted(pick)]
    if max_images > 0:
        test = test[:max_images]
    return train, test


def evaluate_split(split: str, config: Config, out: str | Path, conditions: Iterable[int] = (5,),
                   max_images: int = 0, progress: bool = False, log: Callable[[str], None] | None = None,
                   executor=None) -> tuple[dict, list[dict]]:
    """The paper's protocol on a generated split (section 6.2), resumable.

    For each test subset: train on every other subset (cached as ``cache/SUBSET/detectors.pt``),
    then per test image: joint AP records of SVM, CSVM, SVM+FG, CSVM+FG; body AP records of the
    (joint, body) combinations; and per requested condition the optimization record
    (``optimizer.runs`` NSGA-II runs). ``max_images`` > 0 evaluates only the first that many
    images of each test subset; ``config.evaluate.train_images`` > 0 trains each subset's
    detectors on that many images drawn at random (seeded) from the other subsets.

    Returns:
        ``(results, records)``: :func:`split_results` and the per-image records it pooled.
    """
    out = Path(out)
    conditions = parse_conditions(conditions)
    learned = [c for c in conditions if CONDITIONS[c].learned]
    if learned and not config.learned.enabled:
        raise LinknetError(f"conditions {', '.join(map(str, learned))} detect joints with the pin network: "
                           "the config's learned.enabled is false", "--conditions")
    log = log or (lambda msg: None)
    samples = load_dataset(cached_split(split, config, progress=progress))
    _, test_subsets = split_subsets(split)
    records: list[dict] = []
    timings: dict = {}
    plans = []
    for subset in tuple(config.data.test_subsets or test_subsets):
        train, test = _subset_samples(samples, subset, config, max_images)
        if not test:
            raise LinknetError(f"test subset {subset!r} has no images", split)
        plans.append((subset, train, test))
    net = cached_pin_network(config, progress, log) if config.learned.enabled else None
    if executor is not None and executor.workers > 1:
        # the subsets' detectors side by side, one worker each; in this process they train in turn
        train_subsets([(subset, train) for subset, train, _ in plans], config, out, executor, progress, log, net)
    for subset, train, test in plans:
        subset_records, timings[subset] = evaluate_subset(subset, train, test, config, out, conditions,
                                                          progress, log, executor, net)
        records += subset_records
    return split_results(split, records, conditions, config.evaluate.match_radius, timings), records


def evaluate_subset(subset: str, train: list, test: list, config: Config, out: Path, conditions: tuple[int, ...],
                    progress: bool = False, log: Callable[[str], None] = lambda msg: None, executor=None,
                    net: LearnedJointDetector | None = None) -> tuple[list[dict], dict]:
    """One held-out subset of the split protocol: its detectors (trained on ``train``, with the
    pin network ``net`` where given, or read back from the cache), then every test image (on
    ``executor``, default this process; its workers read the images at their paths, this process
    writes every cached file). Returns the image records and the timings."""
    t0 = time.perf_counter()
    folder = out / "cache" / subset
    seconds_path = folder / "seconds.json"
    trained = not (folder / "detectors.pt").is_file()
    detectors = cached_detectors(folder / "detectors.pt", train, config, progress, log, subset, net)
    elapsed = time.perf_counter() - t0
    spent = accumulate_seconds(seconds_path, {"training": elapsed} if trained else {}, replace=("training",))
    timings = {"training": spent.get("training", elapsed), "train_images": len(train), "test_images": len(test)}
    t0 = time.perf_counter()
    folder = out / "cache" / subset
    records: dict[int, dict] = {}
    jobs = []
    for index, sample in enumerate(test):
        label = sample.label
        radius = match_radius(label.width, label.height, config.evaluate.match_radius)
        det = _cached(folder / f"{sample.name}.detections.json",
                      lambda d: all(jm in d["joints"] for jm in detectors.joint_labels))
        done = {cid: _cached(folder / f"{sample.name}.c{cid}.json") for cid in conditions}
        todo = tuple(cid for cid, rec in done.items() if rec is None)
        if det is not None and not todo:
            records[index] = _split_record(sample.name, subset, radius, det, done)
        else:
            jobs.append((index, (sample, index, radius, det is None, todo), det, done))
    bar = tqdm(total=len(test), initial=len(records), desc=subset, unit="image", disable=not progress)
    shared = (detectors, config)
    for k, result in (executor or SerialExecutor()).map(_split_job, shared, [job[1] for job in jobs]):
        index, (sample, _, radius, _, todo), det, done = jobs[k]
        result = _job_result(result, sample.name)
        if det is None:
            det = result["detections"]
            atomic_write_json(folder / f"{sample.name}.detections.json", det)
        for cid in todo:
            record, prediction = result["conditions"][cid]
            atomic_write_json(out / "predictions" / f"c{cid}" / f"{sample.name}.json", prediction)
            atomic_write_json(folder / f"{sample.name}.c{cid}.json", record)
            done[cid] = record
        records[index] = _split_record(sample.name, subset, radius, det, done)
        bar.update(1)
    bar.close()
    timings["evaluation"] = accumulate_seconds(seconds_path, {"evaluation": time.perf_counter() - t0})["evaluation"]
    return [records[i] for i in range(len(test))], timings


def _split_record(name: str, subset: str, radius: float, det: dict, conditions: dict) -> dict:
    return {"name": name, "subset": subset, "radius": radius, "joints": det["joints"], "bodies": det["bodies"],
            "conditions": {str(cid): rec for cid, rec in conditions.items()}}


def _split_job(shared, item) -> dict:
    """What one test image of the split protocol lacks: its detection records (where
    ``detect``) and, per condition id in ``todo``, its ``(optimization record, prediction)``."""
    detectors, config = shared
    sample, index, radius, detect, todo = item
    label = sample.label
    truth = scoring_truth(label)
    grey = load_grey(sample.image_path)
    features: dict = {}  # geodesic features, shared by the variants of this image
    out = {"detections": detection_records(detectors, config, grey, truth, radius, features) if detect else None,
           "conditions": {}}
    for cid in todo:
        cond = CONDITIONS[cid]
        stages = detectors.stages(config, cond.joints, cond.bodies, cond.constraints, features,
                                  cond.engine_for(config))
        out["conditions"][cid] = evaluate_image(stages, grey, 1.0, label, truth, radius, config.train.seed + index)
    return out


def detection_records(detectors: SubsetDetectors, config: Config, grey: np.ndarray, truth: Truth, radius: float,
                      features: dict | None = None) -> dict:
    """Joint records of every joint method and body records of every (joint, body) combination."""
    joints, bodies = {}, {}
    matches = {}
    for jm in detectors.joint_labels:
        xy, conf = detectors.stages(config, jm).detect(grey)
        joints[jm], p2t = joint_record(xy, conf, truth, radius)
        matches[jm] = (xy, conf, p2t)
    for jm, bm in detectors.bodies:
        xy, conf, p2t = matches[jm]
        pairs, pconf = detectors.stages(config, jm, bm, feature_cache=features).score_pairs(grey, xy, conf)
        bodies[f"{jm} {bm}"] = body_record(pairs, pconf, p2t, truth)
    return {"joints": joints, "bodies": bodies}


def cached_detectors(path: Path, train: list, config: Config, progress: bool = False,
                     log: Callable[[str], None] = lambda msg: None, subset: str = "",
                     net: LearnedJointDetector | None = None) -> SubsetDetectors:
    """One test subset's detectors, read from ``path`` or trained on the ``train`` samples
    (:func:`linknet.pipeline.train_subset_detectors`, with the pin network ``net`` where given)
    and written there atomically."""
    det = _read_detectors(path, net is not None)
    if det is None:
        log(f"training detectors without subset {subset} on {len(train)} images")
        det = SubsetDetectors.from_state(_write_detectors(path, _train_job((config, net), (train, progress))[0]))
    return det


def cached_pin_network(config: Config, progress: bool = False,
                       log: Callable[[str], None] = lambda msg: None) -> LearnedJointDetector:
    """The split protocol's pin network (the learned methods' and conditions 13, 14's): the
    network of ``config.learned``, trained on the randomized family only, as ``train.py`` trains
    the shipped models', so one network serves every held-out subset. Cached under
    ``data.cache_dir`` by everything that decides it; trained on every core."""
    c = config.learned
    fusion_only = ("fit_out_of_subset",)  # the fusion's, not the network's
    key = {"learned": {k: v for k, v in config_to_dict(c).items() if k not in fusion_only},
           "nms_radius": config.joints.nms_radius,
           "data": randomized_key(config, c.images, c.seed)}
    path = Path(config.data.cache_dir) / f"pinnet-{split_hash(key)}.pt"
    if path.is_file():
        try:
            return LearnedJointDetector.from_state(torch.load(path, map_location="cpu", weights_only=True))
        except Exception:  # a torn or foreign file: train again
            pass
    log(f"training the pin network on {c.images} randomized images ({c.epochs} epochs) -> {path}")
    threads = torch.get_num_threads()
    torch.set_num_threads(config.train.threads or os.cpu_count() or 1)
    try:
        net = train_pin_network(config, progress)
    finally:
        torch.set_num_threads(threads)
    state = net.to_state()
    atomic_write(path, lambda f: torch.save(state, f))
    return net


def train_subsets(plans: list[tuple[str, list]], config: Config, out: Path, executor,
                  progress: bool = False, log: Callable[[str], None] = lambda msg: None,
                  net: LearnedJointDetector | None = None) -> None:
    """Train on ``executor`` the detectors of each ``(held-out subset, training samples)`` whose
    ``out/cache/SUBSET/detectors.pt`` is missing or unreadable (with the pin network ``net``
    where given); written here as each ends, with its training seconds (what
    :func:`evaluate_subset` then reads back)."""
    todo = [(subset, train) for subset, train in plans
            if _read_detectors(out / "cache" / subset / "detectors.pt", net is not None) is None]
    if not todo:
        return
    log(f"training the detectors of {len(todo)} subsets {executor.where}: "
        + ", ".join(f"without {subset} on {len(train)} images" for subset, train in todo))
    bar = tqdm(total=len(todo), desc="training", unit="subset", disable=not progress)
    for k, result in executor.map(_train_job, (config, net), [(train, False) for _, train in todo]):
        subset = todo[k][0]
        state, seconds = _job_result(result, f"detectors without {subset}")
        folder = out / "cache" / subset
        _write_detectors(folder / "detectors.pt", state)
        accumulate_seconds(folder / "seconds.json", {"training": seconds}, replace=("training",))
        bar.update(1)
    bar.close()


def _train_job(shared, item) -> tuple[dict, float]:
    """Train one subset's detectors (``shared``: the config and the pin network or None):
    ``(their state, seconds)``."""
    config, net = shared
    train, progress = item
    t0 = time.perf_counter()
    images = [load_grey(s.image_path) for s in train]
    det = train_subset_detectors(images, [s.label for s in train], config, config.train.seed, progress, net)
    return det.to_state(), time.perf_counter() - t0


def _read_detectors(path: Path, learned: bool = False) -> SubsetDetectors | None:
    """The cached detectors at ``path`` (with the learned methods where ``learned``), else None."""
    if path.is_file():
        try:
            det = SubsetDetectors.from_state(torch.load(path, map_location="cpu", weights_only=True))
        except Exception:  # a stale or foreign file: train again
            return None
        if (det.learned is not None) == learned:
            return det
    return None


def _write_detectors(path: Path, state: dict) -> dict:
    atomic_write(path, lambda f: torch.save(state, f))
    return state


def split_results(split: str, records: list[dict], conditions: Iterable[int], radius_fraction: float,
                  timings: dict | None = None) -> dict:
    """results.json of :func:`evaluate_split`: Tables 3/6 (joint AP), 4/7 (body AP), Figures 17/20;
    the learned joint methods beside Table 1's where every record has them."""
    learned = [jm for jm in LEARNED_JOINT_LABELS if records and all(jm in r["joints"] for r in records)]
    joints = {jm: detection_summary([(r["subset"], r["joints"][jm]) for r in records])
              for jm in JOINT_LABELS + tuple(learned)}
    combos = sorted({k for r in records for k in r["bodies"]},
                    key=lambda k: (BODY_LABELS.index(k.split(" ", 1)[1]), k))
    bodies = {k: detection_summary([(r["subset"], r["bodies"][k]) for r in records]) for k in combos}
    optimization = {str(c): dict(optimization_summary([(r["subset"], r["conditions"][str(c)]["optimization"])
                                                       for r in records]), condition=CONDITIONS[c].name)
                    for c in conditions}
    return {
        "split": split, "images": len(records),
        "subsets": sorted({r["subset"] for r in records}),
        "conditions": [int(c) for c in conditions],
        "match_radius": {"fraction_of_diagonal": radius_fraction,
                         "pixels_at_800x600": match_radius(800, 600, radius_fraction)},
        "joint_ap": joints, "body_ap": bodies, "optimization": optimization,
        "seconds": timings or {},
    }
