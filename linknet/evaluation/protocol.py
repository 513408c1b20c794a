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

Both work on *stages*: an object with ``detect(grey) -> (xy, conf)`` (g1 + h1),
``score_pairs(grey, xy, conf) -> (pairs, conf)`` (g2 on every pair) and
``optimize(candidates, seed) -> result`` (h3, a :class:`linknet.structure.optimize.OptimizationResult`
or anything with ``solutions`` and ``runs[k].solutions``). :class:`ModelStages` adapts a trained
:class:`linknet.pipeline.Model`; tests pass small fakes.

Metric conventions (see :mod:`linknet.evaluation.metrics`): matching radius 2 % of the image diagonal;
top-N is counted per optimization run (the paper's "percentage of runs"), over all images and
over solved images; the user effort ratio is computed on the top solution of the merged Pareto
set (the first solution the user is shown, rank 1 of the predictions file).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Protocol

import numpy as np

from linknet.candidates import Candidates, Solution, recognition_json
from linknet.config import Config
from linknet.errors import LinknetError
from linknet.evaluation.metrics import (
    MATCH_FRACTION,
    Truth,
    average_precision,
    correction_steps,
    ignored_edges,
    match_edges,
    match_joints,
    match_radius,
    mean_average_precision,
    solution_correct,
    solvable,
    user_effort_ratio,
)
from linknet.fileio import atomic_write_json, read_json

#: Joint detection methods of Tables 3 and 6.
JOINT_METHODS = ("SVM", "CSVM", "SVM+FG", "CSVM+FG")
#: Body detection methods of Tables 4 and 7 (each with SVM+FG and CSVM+FG joints), and ours:
#: SVM6 (SVM4's features plus the joint a pair's path passes) and SVM7 (SVM6's plus the straight
#: segment's ink, on a quadratic feature map), see linknet.vision.bodies.
BODY_METHODS = ("SVM4", "SVM2", "|d_g|", "|t_g|", "SVM6", "SVM7")
BODY_CODES = {"SVM4": "svm4", "SVM2": "svm2", "|d_g|": "dg", "|t_g|": "tg", "SVM6": "svm6", "SVM7": "svm7"}
TOP_N = (1, 5)


@dataclass(frozen=True)
class Condition:
    """One experimental condition of Table 5 (ids 1-8), or ours (9: CSVM+FG / SVM6, 10: CSVM+FG / SVM7)."""

    id: int
    joints: str       # "SVM+FG" or "CSVM+FG"
    bodies: str       # "SVM4", "SVM2", "SVM6" or "SVM7"
    constraints: str  # "naive" or "graph"

    @property
    def name(self) -> str:
        return f"{self.joints} / {self.bodies} / {'GRAPH-THEORETIC' if self.constraints == 'graph' else 'NAIVE'}"


CONDITIONS = {
    c.id: c for c in (
        Condition(1, "SVM+FG", "SVM4", "naive"), Condition(2, "CSVM+FG", "SVM4", "naive"),
        Condition(3, "SVM+FG", "SVM2", "naive"), Condition(4, "CSVM+FG", "SVM2", "naive"),
        Condition(5, "SVM+FG", "SVM4", "graph"), Condition(6, "CSVM+FG", "SVM4", "graph"),
        Condition(7, "SVM+FG", "SVM2", "graph"), Condition(8, "CSVM+FG", "SVM2", "graph"),
        Condition(9, "CSVM+FG", "SVM6", "graph"), Condition(10, "CSVM+FG", "SVM7", "graph"))
}


def parse_conditions(text: str | Iterable[int]) -> tuple[int, ...]:
    """``"5"``, ``"1,5"`` or ``"all"`` (or a sequence of ids) -> sorted condition ids of Table 5."""
    if isinstance(text, str):
        if text.strip().lower() == "all":
            return tuple(CONDITIONS)
        try:
            ids = [int(p) for p in text.replace(" ", "").split(",") if p]
        except ValueError:
            raise LinknetError(f"conditions must be 'all' or ids 1-10 separated by commas, got {text!r}",
                               "--conditions") from None
    else:
        ids = [int(i) for i in text]
    bad = [i for i in ids if i not in CONDITIONS]
    if bad or not ids:
        raise LinknetError(f"conditions must be ids 1-8 of Table 5 or 9-10 (ours), got {text!r}", "--conditions")
    return tuple(sorted(set(ids)))


class Stages(Protocol):
    def detect(self, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def score_pairs(self, grey: np.ndarray, xy: np.ndarray, conf: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def optimize(self, candidates: Candidates, seed: int): ...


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
    tp = match_edges(pairs, pair_conf, pred_to_true, truth.required_edges)
    scored = ~ignored_edges(pairs, pred_to_true, truth.optional_edges)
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
        from linknet.mechanics.linkage import Linkage
        top = Linkage(np.zeros((0, 2)), [])
    steps = correction_steps(top, truth, radius)
    return {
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
    whose ordered solutions hold the true mechanism among the first N; ``topN_solved``: the same
    over the runs of solved images. ``user_effort_ratio``: mean over images (``_std`` beside it).
    """
    def summary(recs: list[dict]) -> dict:
        out: dict = {"images": len(recs)}
        if not recs:
            return out
        out["solvable"] = _mean(r["solvable"] for r in recs)
        out["solved"] = _mean(r["solved"] for r in recs)
        runs = [(r["solved"], rank) for r in recs for rank in r["run_ranks"]]
        for n in top_n:
            hit = [rank is not None and rank <= n for _, rank in runs]
            out[f"top{n}"] = _mean(hit)
            out[f"top{n}_solved"] = _mean(h for (s, _), h in zip(runs, hit) if s)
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
    keys = [k for k in pooled if k not in ("images", "per_subset")]
    pooled["subset_mean"] = {k: _mean(v[k] for v in pooled["per_subset"].values() if v.get(k) is not None)
                             for k in keys}
    return pooled


# --------------------------------------------------------------------------- caching


def cached_json(path: Path, compute: Callable[[], dict], valid: Callable[[dict], bool] = lambda d: True) -> dict:
    """``path`` if it holds a valid result, else ``compute()`` written there atomically.

    A killed run leaves either the whole file or none (atomic rename), so a present, readable
    file is a finished result.
    """
    if path.is_file():
        try:
            data = read_json(path)
            if isinstance(data, dict) and valid(data):
                return data
        except LinknetError:
            pass  # unreadable: compute it again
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


# --------------------------------------------------------------------------- stages from a model


class ModelStages:
    """The stages of a trained :class:`linknet.pipeline.Model` (optionally overridden).

    Args:
        model: the trained model (its config says the joint method and foreground filter).
        joint_detector, body_detector: replace the model's detectors (the protocol's variants).
        use_context, foreground: which joint method of Table 1 (None: the model config's).
        constraints: the optimizer's mechanical constraints (None: the model config's).
        feature_cache: a dict memoising the geodesic features of joint sets (shared by the
            variants evaluated on one image).
    """

    def __init__(self, model, joint_detector=None, body_detector=None, use_context: bool | None = None,
                 foreground: bool | None = None, constraints: str | None = None,
                 feature_cache: dict | None = None):
        self.config: Config = model.config
        self.joint_detector = joint_detector if joint_detector is not None else model.joints
        self.body_detector = body_detector if body_detector is not None else model.bodies
        self.use_context = use_context
        self.foreground = self.config.joints.foreground if foreground is None else foreground
        opt = self.config.optimizer
        self.optimizer_config = replace(opt, constraints=constraints) if constraints else opt
        self._features: dict = {} if feature_cache is None else feature_cache

    def detect(self, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from linknet.pipeline import detect_joints

        config = self.config
        if self.foreground != config.joints.foreground:
            config = replace(config, joints=replace(config.joints, foreground=self.foreground))
        return detect_joints(self.joint_detector, grey, config, use_context=self.use_context)

    def score_pairs(self, grey, xy, conf):
        from linknet.vision.bodies import cached_geodesic_features

        features = cached_geodesic_features(grey, xy, self.body_detector.geodesic, self._features) if len(xy) > 1 else None
        return self.body_detector.score_pairs(grey, xy, conf, features)

    def optimize(self, candidates: Candidates, seed: int):
        from linknet.structure.optimize import optimize

        return optimize(candidates, self.optimizer_config, seed=seed)


def candidates_from_pairs(xy, conf, pairs, pair_conf) -> Candidates:
    """g2's positive connections then h2 (as :meth:`linknet.vision.bodies.BodyDetector.score`)."""
    from linknet.vision.bodies import filter_unused_joints, positive_connections

    return filter_unused_joints(positive_connections(xy, conf, pairs, pair_conf))


# --------------------------------------------------------------------------- --data mode


RESULT_KEYS = ("joint_ap", "body_ap", "solvable", "solved", "top1", "top5", "user_effort_ratio")


def _run_json(result, scale: tuple[float, float]) -> list[dict]:
    """Each run's ordered solutions, compactly (SPEC section 2 extension ``runs``)."""
    out = []
    for r in result.runs:
        out.append({"seed": int(getattr(r, "seed", 0)),
                    "solutions": [_scaled(s, scale).to_json(k) for k, s in enumerate(r.solutions, start=1)]})
    return out


def _scaled(solution: Solution, scale: tuple[float, float]) -> Solution:
    """A solution at working scale, in label (input image) pixels."""
    from linknet.mechanics.linkage import Linkage

    lk = solution.linkage
    return Solution(Linkage(lk.joints / np.asarray(scale, np.float64), lk.edges, lk.ground),
                    solution.candidate_joints, solution.feasible, solution.objectives)


def evaluate_image(stages: Stages, grey: np.ndarray, scale: float | tuple[float, float], label, truth: Truth,
                   radius: float, seed: int) -> tuple[dict, dict]:
    """Every stage on one image at working scale; metrics in label pixels.

    ``scale``: working pixels per label pixel, one number or ``(sx, sy)``.

    Returns:
        ``(record, prediction)``: the metrics record and the SPEC section 2 prediction (with the
        per-run solutions under ``runs``).
    """
    scale = (float(scale), float(scale)) if np.isscalar(scale) else (float(scale[0]), float(scale[1]))
    t0 = time.perf_counter()
    xy, conf = stages.detect(grey)
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    conf = np.asarray(conf, np.float64).reshape(-1)
    pairs, pconf = stages.score_pairs(grey, xy, conf)
    cands = candidates_from_pairs(xy, conf, pairs, pconf)
    t1 = time.perf_counter()
    result = stages.optimize(cands, seed)
    t2 = time.perf_counter()
    xy_label = xy / np.asarray(scale)
    cands_label = cands.scaled(1 / scale[0], 1 / scale[1])
    jrec, p2t = joint_record(xy_label, conf, truth, radius)
    brec = body_record(pairs, pconf, p2t, truth)
    solutions = [_scaled(s, scale) for s in result.solutions]
    scaled_result = _ScaledResult(solutions, [[_scaled(s, scale) for s in r.solutions] for r in result.runs])
    orec = optimization_record(cands_label, scaled_result, truth, radius)
    record = {"joints": jrec, "bodies": brec, "optimization": orec,
              "seconds": {"detection": t1 - t0, "optimization": t2 - t1}}
    prediction = recognition_json(label.image, label.width, label.height, cands_label, solutions,
                                  runs=_run_json(result, scale))
    return record, prediction


@dataclass
class _Run:
    solutions: list


class _ScaledResult:
    def __init__(self, solutions, runs):
        self.solutions = solutions
        self.runs = [_Run(r) for r in runs]


def evaluate_dataset(stages: Stages, samples: list, out: str | Path, radius_fraction: float = MATCH_FRACTION,
                     truth_of: Callable | None = None, seed: int = 0, progress: bool = False,
                     load: Callable | None = None) -> tuple[dict, list[dict]]:
    """Evaluate a trained recognizer on every sample of a SPEC dataset (no training).

    Writes ``out/predictions/NAME.json`` (SPEC section 2) and ``out/cache/NAME.json`` (the
    metrics record) per image; images with both files are not recomputed.

    Args:
        stages: the recognizer's stages (:class:`ModelStages` for a trained model).
        samples: :class:`linknet.data.labels.Sample` list.
        out: output folder.
        radius_fraction: matching radius as a fraction of the image diagonal.
        truth_of: ``label -> Truth`` (default :func:`linknet.evaluation.metrics.scoring_truth`).
        seed: optimizer seed (each image gets ``seed`` + its index).
        load: ``path -> (grey at working scale, (sx, sy) working pixels per image pixel)``
            (default: the recognizer's :func:`linknet.interface.recognize.prepare_image`).

    Returns:
        ``(results, records)``: the results dict (:func:`dataset_results`, what results.json
        holds) and the per-image metric records it pooled.
    """
    from linknet.evaluation.metrics import scoring_truth

    out = Path(out)
    truth_of = truth_of or scoring_truth
    load = load or _prepare
    records = []
    items = list(enumerate(samples))
    if progress:
        from tqdm import tqdm
        items = tqdm(items, desc="images", unit="image")
    for index, sample in items:
        label = sample.label
        truth = truth_of(label)
        radius = match_radius(label.width, label.height, radius_fraction)
        pred_path = out / "predictions" / f"{sample.name}.json"

        def compute(sample=sample, label=label, truth=truth, radius=radius, index=index, pred_path=pred_path):
            grey, scale = load(sample.image_path)
            record, prediction = evaluate_image(stages, grey, scale, label, truth, radius, seed + index)
            atomic_write_json(pred_path, prediction)
            return dict(record, name=sample.name, subset=label.subset or "all", radius=radius)

        records.append(cached_json(out / "cache" / f"{sample.name}.json", compute,
                                   valid=lambda d, p=pred_path: p.is_file()))
    return dataset_results(records, radius_fraction), records


def _prepare(path) -> tuple[np.ndarray, tuple[float, float]]:
    from linknet.interface.recognize import prepare_image

    prep = prepare_image(path)
    return prep.grey, (prep.sx, prep.sy)


def dataset_results(records: list[dict], radius_fraction: float) -> dict:
    """results.json of :func:`evaluate_dataset`: SPEC section 4 keys at the top, details below."""
    joints = detection_summary([(r["subset"], r["joints"]) for r in records])
    bodies = detection_summary([(r["subset"], r["bodies"]) for r in records])
    opt = optimization_summary([(r["subset"], r["optimization"]) for r in records])
    results = {
        "joint_ap": joints["ap"], "body_ap": bodies["ap"],
        "solvable": opt.get("solvable"), "solved": opt.get("solved"),
        "top1": opt.get("top1"), "top5": opt.get("top5"),
        "top1_solved": opt.get("top1_solved"), "top5_solved": opt.get("top5_solved"),
        "user_effort_ratio": opt.get("user_effort_ratio"),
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


@dataclass
class SubsetDetectors:
    """Detectors trained without one test subset: a CSVM joint detector (its root classifier is
    the plain SVM) and a body detector per (joint method, body method)."""

    joints: object
    bodies: dict  # {("SVM+FG", "SVM4"): BodyDetector, ...}


def joint_variant(method: str) -> tuple[bool, bool]:
    """(use_context, foreground) of a joint method of Table 1."""
    return method.startswith("CSVM"), method.endswith("+FG")


def train_subset_detectors(images: list[np.ndarray], labels: list, config: Config, seed: int,
                           progress: bool = False) -> SubsetDetectors:
    """Train one test subset's detectors on the other subsets' images (section 6.2).

    One CSVM joint detector serves all four joint methods (root only = SVM; with or without the
    foreground filter). The body detectors use 5-fold stacking: the fold detectors are trained
    once (as :func:`linknet.pipeline.train` trains them, :func:`~linknet.pipeline.fold_config`)
    and their out-of-fold detections reused by every body method.
    """
    from linknet.pipeline import detect_joints, fold_config
    from linknet.vision.bodies import body_training_options, stacked_joint_detections, train_body_detector
    from linknet.vision.joints import train_joint_detector

    joint_config = replace(config.joints, method="csvm")
    cfg = replace(config, joints=joint_config)

    joints = train_joint_detector(images, labels, joint_config, config.features, seed=seed)
    fold_joints = fold_config(cfg).joints
    fold_detectors: dict = {}

    def memo_train(ims, lbs):
        key = tuple(id(i) for i in ims)
        if key not in fold_detectors:
            fold_detectors[key] = train_joint_detector(ims, lbs, fold_joints, config.features, seed=seed)
        return fold_detectors[key]

    bodies = {}
    features: dict = {}
    for jm in ("SVM+FG", "CSVM+FG"):
        use_context, fg = joint_variant(jm)
        jcfg = replace(cfg, joints=replace(joint_config, foreground=fg))
        detections, _ = stacked_joint_detections(
            images, labels, memo_train, lambda det, grey: detect_joints(det, grey, jcfg, use_context=use_context),
            config.bodies.folds, seed, progress)
        for bm in BODY_METHODS:
            options = body_training_options(replace(config.bodies, method=BODY_CODES[bm]))
            bodies[(jm, bm)] = train_body_detector(images, labels, detections=detections, seed=seed,
                                                   cache=features, **options)
    return SubsetDetectors(joints, bodies)


def _stages_for(model, detectors: SubsetDetectors, joint_method: str, body_method: str,
                constraints: str | None = None, feature_cache: dict | None = None) -> ModelStages:
    use_context, fg = joint_variant(joint_method)
    return ModelStages(model, detectors.joints, detectors.bodies.get((joint_method, body_method)),
                       use_context=use_context, foreground=fg, constraints=constraints,
                       feature_cache=feature_cache)


def evaluate_split(split: str, config: Config, out: str | Path, conditions: Iterable[int] = (5,),
                   max_images: int = 0, progress: bool = False, log: Callable[[str], None] | None = None
                   ) -> tuple[dict, list[dict]]:
    """The paper's protocol on a generated split (section 6.2), resumable.

    For each test subset: train on every other subset (cached as ``cache/SUBSET/detectors.pt``),
    then per test image: joint AP records of SVM, CSVM, SVM+FG, CSVM+FG; body AP records of the
    eight (joint, body) combinations; and per requested condition the optimization record
    (``optimizer.runs`` NSGA-II runs). ``max_images`` > 0 evaluates only the first that many
    images of each test subset; ``config.evaluate.train_images`` > 0 trains each subset's
    detectors on that many images drawn at random (seeded) from the other subsets.

    Returns:
        ``(results, records)``: :func:`split_results` and the per-image records it pooled.
    """
    from linknet.data.datasets import cached_split, split_subsets
    from linknet.data.labels import load_dataset
    from linknet.evaluation.metrics import scoring_truth
    from linknet.fileio import load_grey
    from linknet.pipeline import Model

    out = Path(out)
    conditions = parse_conditions(conditions)
    log = log or (lambda msg: None)
    samples = load_dataset(cached_split(split, config, progress=progress))
    _, test_subsets = split_subsets(split)
    test_subsets = tuple(config.data.test_subsets or test_subsets)
    records: list[dict] = []
    timings: dict = {}
    for subset in test_subsets:
        test = [s for s in samples if s.label.subset == subset]
        train = [s for s in samples if s.label.subset != subset]
        if 0 < config.evaluate.train_images < len(train):
            pick = np.random.default_rng(config.train.seed).choice(len(train), config.evaluate.train_images, replace=False)
            train = [train[i] for i in sorted(pick)]
        if max_images > 0:
            test = test[:max_images]
        if not test:
            raise LinknetError(f"test subset {subset!r} has no images", split)
        t0 = time.perf_counter()
        detectors_path = out / "cache" / subset / "detectors.pt"
        seconds_path = out / "cache" / subset / "seconds.json"
        trained = not detectors_path.is_file()
        detectors = _cached_detectors(detectors_path, train, config, progress, log, subset)
        elapsed = time.perf_counter() - t0
        spent = accumulate_seconds(seconds_path, {"training": elapsed} if trained else {}, replace=("training",))
        timings[subset] = {"training": spent.get("training", elapsed), "train_images": len(train),
                           "test_images": len(test)}
        model = Model(config, detectors.joints, None)
        t0 = time.perf_counter()
        items = list(enumerate(test))
        if progress:
            from tqdm import tqdm
            items = tqdm(items, desc=f"{subset}", unit="image")
        for index, sample in items:
            label = sample.label
            truth = scoring_truth(label)
            radius = match_radius(label.width, label.height, config.evaluate.match_radius)
            folder = out / "cache" / subset
            grey_cache: list = []
            features: dict = {}  # geodesic features, shared by the variants of this image

            def grey(sample=sample):
                if not grey_cache:
                    grey_cache.append(load_grey(sample.image_path))
                return grey_cache[0]

            det = cached_json(folder / f"{sample.name}.detections.json",
                              lambda: _detection_records(model, detectors, grey(), truth, radius, features))
            rec = {"name": sample.name, "subset": subset, "radius": radius, "joints": det["joints"],
                   "bodies": det["bodies"], "conditions": {}}
            for cid in conditions:
                cond = CONDITIONS[cid]

                def compute(cond=cond):
                    stages = _stages_for(model, detectors, cond.joints, cond.bodies, cond.constraints, features)
                    record, prediction = evaluate_image(stages, grey(), 1.0, label, truth, radius,
                                                        config.train.seed + index)
                    atomic_write_json(out / "predictions" / f"c{cond.id}" / f"{sample.name}.json", prediction)
                    return record

                rec["conditions"][str(cid)] = cached_json(folder / f"{sample.name}.c{cid}.json", compute)
            records.append(rec)
        spent = accumulate_seconds(seconds_path, {"evaluation": time.perf_counter() - t0})
        timings[subset]["evaluation"] = spent["evaluation"]
    return split_results(split, records, conditions, config.evaluate.match_radius, timings), records


def _detection_records(model, detectors: SubsetDetectors, grey: np.ndarray, truth: Truth, radius: float,
                       features: dict | None = None) -> dict:
    """Joint records of the four joint methods and body records of the eight combinations."""
    joints, bodies = {}, {}
    matches = {}
    for jm in JOINT_METHODS:
        stages = _stages_for(model, detectors, jm, "SVM4")
        xy, conf = stages.detect(grey)
        joints[jm], p2t = joint_record(xy, conf, truth, radius)
        matches[jm] = (xy, conf, p2t)
    for (jm, bm), body in detectors.bodies.items():
        xy, conf, p2t = matches[jm]
        stages = _stages_for(model, detectors, jm, bm, feature_cache=features)
        pairs, pconf = stages.score_pairs(grey, xy, conf)
        bodies[f"{jm} {bm}"] = body_record(pairs, pconf, p2t, truth)
    return {"joints": joints, "bodies": bodies}


def _cached_detectors(path: Path, train: list, config: Config, progress: bool, log, subset: str) -> SubsetDetectors:
    """Train (or reload) one test subset's detectors; the file is written atomically."""
    import torch

    from linknet.fileio import atomic_write, load_grey
    from linknet.vision.bodies import BodyDetector
    from linknet.vision.joints import JointDetector

    if path.is_file():
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
            return SubsetDetectors(JointDetector.from_state(state["joints"]),
                                   {tuple(k.split("|", 1)): BodyDetector.from_state(v) for k, v in state["bodies"].items()})
        except Exception:  # a stale or foreign file: train again
            pass
    log(f"training detectors without subset {subset} on {len(train)} images")
    images = [load_grey(s.image_path) for s in train]
    labels = [s.label for s in train]
    det = train_subset_detectors(images, labels, config, config.train.seed, progress)
    state = {"joints": det.joints.to_state(), "bodies": {f"{jm}|{bm}": b.to_state() for (jm, bm), b in det.bodies.items()}}
    atomic_write(path, lambda f: torch.save(state, f))
    return det


def split_results(split: str, records: list[dict], conditions: Iterable[int], radius_fraction: float,
                  timings: dict | None = None) -> dict:
    """results.json of :func:`evaluate_split`: Tables 3/6 (joint AP), 4/7 (body AP), Figures 17/20."""
    joints = {jm: detection_summary([(r["subset"], r["joints"][jm]) for r in records]) for jm in JOINT_METHODS}
    combos = sorted({k for r in records for k in r["bodies"]},
                    key=lambda k: (BODY_METHODS.index(k.split(" ", 1)[1]), k))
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
