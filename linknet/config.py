"""Configuration: one frozen dataclass per pipeline stage, loaded from YAML.

A config file has one section per stage (``data``, ``generator``, ``render``, ``features``,
``joints``, ``learned``, ``foreground``, ``bodies``, ``optimizer``, ``train``, ``evaluate``). Every key is
checked: an unknown key or a value of the wrong type is a one-line error that names the file and
the key. Missing keys take the defaults below. The resolved config is written beside every output
and travels inside every checkpoint.
"""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from linknet.errors import LinknetError
from linknet.evaluation.metrics import MATCH_FRACTION
from linknet.fileio import atomic_write_bytes
from linknet.registry import choice
from linknet.structure.exact import ENGINES, ScoreTerm  # registers the exact engine
from linknet.structure.optimize import GROUND_RULES, ORDERING_RULES
from linknet.vision.bodies import BODY_METHODS
from linknet.vision.joints import JOINT_METHODS


@dataclass(frozen=True)
class DataConfig:
    """Which images to train and test on (the paper's MECH135 / MECHS250 stand-ins)."""

    split: Literal["textbook", "sketch", "both"] = "textbook"  # both: the two splits' images together
    seed: int = 0
    cache_dir: str = "data"          # generated splits are cached here, keyed by config hash
    dataset: str | None = None       # a user's SPEC dataset folder instead of generated data
    test_subsets: tuple[str, ...] = ()  # empty: the split's designated three test subsets


@dataclass(frozen=True)
class GeneratorConfig:
    """Random valid 1-DOF mechanisms (see linknet.mechanics.generator)."""

    width: int = 800
    height: int = 600
    min_joint_distance: float = 24.0  # px at 800 x 600
    margin: float = 40.0              # px between the mechanism and the image border
    partial_mechanism_prob: float = 0.2
    extra_point_prob: float = 0.3     # a coupler tracer point drawn like a pin
    min_plate_aspect: float = 0.08    # triangle area / longest side^2 of every plate's joints
    sweep_degrees: float = 10.0       # the crank moves at least this far both ways when drawn
    full_rotation_prob: float = 0.0   # six- and eight-bars whose crank must turn fully round


@dataclass(frozen=True)
class RenderConfig:
    """Drawing mechanisms as textbook figures and sketches (see linknet.data.render)."""

    textbook_count: int = 135
    sketchers: int = 25
    sketches_per_sketcher: int = 10
    supersample: int = 2              # drawing resolution / output resolution (anti-aliasing)


@dataclass(frozen=True)
class FeatureConfig:
    """HOG-like features (section 5.1): 64 x 64 window, 8 px cells, 2 x 2 blocks, 9 bins."""

    window: int = 64
    cell: int = 8
    block: int = 2
    bins: int = 9
    stride: int = 4                  # heat map grid spacing in px (divides cell); bilinear between
    interpolate: bool = True         # linear orientation interpolation between bin centres


@dataclass(frozen=True)
class JointConfig:
    """Joint detector g1: SVM or CSVM (section 5.1)."""

    method: str = choice(JOINT_METHODS, "svm")
    foreground: bool = True
    svm_c: float = 0.1               # chosen on held-out training families (atlas_scan, simulator)
    epochs: int = 30
    negatives_per_image: int = 60
    hard_negative_rounds: int = 1
    nms_radius: float = 20.0          # px; the match radius at 800 x 600, so one joint yields one detection
    # Root peaks above this distance are proposed. The paper keeps distances above 0; inside the
    # margin (-0.5) recall on the training families rises from 0.91 to 0.96 for 3 more
    # detections an image (bench/study_joint_threshold.py), and a missed joint is unrecoverable.
    proposal_threshold: float = -0.5
    context_scales: tuple[float, ...] = (2.0, 3.0)
    # Training images also join rescaled by these factors (1.0: as they are): pins of every size.
    scales: tuple[float, ...] = (1.0,)
    # ... only the images of these label kinds (textbook, render, sketch); empty: every image
    scaled_kinds: tuple[str, ...] = ()
    negative_distance: float = 24.0  # px at 800 x 600: negatives lie farther than this from joints
    hard_negatives_per_image: int = 60
    # heat-map peaks off the joints with a root distance above this become hard negatives
    # (inside the margin, so the windows the SVM is least sure of are mined)
    hard_negative_threshold: float = -1.0
    weight_holdout: float = 0.2      # fraction of training images whose proposals fit CSVM weights
    match_radius: float = MATCH_FRACTION  # of the diagonal: a held-out proposal is a true joint


@dataclass(frozen=True)
class LearnedConfig:
    """The learned pin detector fused with g1 (linknet.vision.learned, issue 15): a small network
    trained on images of the randomized family drawn for it (never the split's own images), whose
    candidates and logits join the HOG detector's through a logistic fitted on the training images."""

    enabled: bool = False
    images: int = 1000               # randomized images it learns from (cached under data.cache_dir)
    seed: int = 5                    # of those images
    epochs: int = 6
    width: int = 24                  # channels of the network's first stage
    crop: int = 192                  # training patches, in network-input pixels (twice in working pixels)
    # a candidate only the network proposed joins above this fused log-odds (bench/study_fusion_fit.py)
    floor: float = -2.0
    # weigh the straight strokes ending at a candidate in the fusion (linknet.vision.junctions)
    strokes: bool = False
    # fit the fusion on the candidates of fold HOG detectors trained without each image's subset
    # (bodies.folds folds of whole subsets; random folds where the labels name fewer than two),
    # not of the final detector, which has seen them all
    fit_out_of_subset: bool = False


@dataclass(frozen=True)
class ForegroundConfig:
    """Greedy foreground extraction h1 (section 5.1.2)."""

    saturate: float = 0.01
    dilate: int = 7
    fill_holes: bool = False
    small_holes: float = 0.02        # fill holes up to a disc of this fraction of the diagonal (pin rings)
    # Drop the edges of horizontal / vertical rules (axes, frames, grid lines) whose rows or
    # columns are covered over this fraction of the image; 0 keeps the paper's filter.
    rules: float = 0.5


@dataclass(frozen=True)
class BodyConfig:
    """Body detector g2 (section 5.2): svm4, svm2, the unsupervised dg / tg scores, or ours: svm6
    (svm4 plus the joint the pair's path passes), svm7 (svm6 plus the straight segment's ink,
    on a quadratic feature map) and svm8 (svm7 plus the learned pair verifier's logit,
    linknet.vision.pairnet); see linknet.vision.bodies."""

    method: str = choice(BODY_METHODS, "svm4")
    folds: int = 5
    # stacking folds of whole subsets (each label's subset): out-of-fold detections of looks the
    # fold detector has not seen, as a held-out family's are
    folds_by_subset: bool = False
    # only the calibration's folds of whole subsets: the Platt maps read the pair scores of body
    # SVMs fitted without each image's subset (the stacking folds stay as folds_by_subset says)
    calibrate_by_subset: bool = False
    svm_c: float = 1.0
    svm_iterations: int = 200        # L-BFGS iterations of the pair SVM
    balanced: bool = True            # weigh true and false connections equally in the SVM loss
    dg_threshold: float = 0.95       # unsupervised |d_g| keeps pairs above this
    tg_threshold: float = 0.25       # unsupervised |t_g| keeps pairs below this
    geodesic_scale: int | None = None  # coarsest grid cell (px); None: by image size; 1: exact
    intensity_floor: float = 0.02    # cost of black ink in the geodesic landscape
    paper_white: bool = True         # the paper's grey level (median) counts as white
    # svm8's pair verifier also learns from the pairs of g1's detections on this many images of
    # the randomized family (learned.seed's; 0: the training images' pairs only)
    verifier_images: int = 200
    verifier_negatives: float = 0.25  # of those images' false pairs (most are far apart and easy)
    verifier_train_negatives: float = 1.0  # of the training images' false pairs (each fit's time)
    verifier_epochs: int = 12
    # epochs of the k fold verifiers whose out-of-fold logits train the body classifier (0: as
    # verifier_epochs); k fits of the k + 1 are the fold verifiers'
    verifier_fold_epochs: int = 0
    verifier_width: int = 16         # channels of the verifier's first convolution


@dataclass(frozen=True)
class OptimizerConfig:
    """NSGA-II structure optimization h3 (section 5.3, Table 2)."""

    constraints: Literal["naive", "graph"] = "graph"
    engine: str = choice(ENGINES, "fast")
    population_factor: int = 200
    generations: int = 20
    crossover_prob: float = 0.9
    mutation_prob: float = 0.1
    tournament_fraction: float = 0.02
    runs: int = 5
    min_joint_distance: float = 20.0
    # log prior of a hypothesis: minus this many nats per rigid body (Occam's razor; chosen on the
    # label-made study of bench/bench_optimize.py --study, seed 0: top-1 on the selection set 0.50
    # at 0 and 0.69 from 1 to 2, on two held-out sets 0.45 / 0.55 at 0 and 0.74 / 0.74 at 1.5)
    body_prior: float = 1.5
    # how the distinct solutions of the final front are ranked, and how ground pivots are
    # inferred (see linknet.structure.optimize.ORDERING_RULES / GROUND_RULES, chosen by measured top-1)
    ordering: str = choice(ORDERING_RULES, "feasibility_groundable_then_posterior")
    ground: str = choice(GROUND_RULES, "mobility_search")
    # the exact engine (linknet.structure.exact): how many answers, the frame body's prior in nats,
    # the mechanism's degrees of freedom, the largest plate (joints of one body)
    k_best: int = 5
    frame_prior: float = 0.0
    dof: int = 1
    max_body_joints: int = 4
    # the exact engine's edge evidence: "marginal", each edge's calibrated probability; or
    # "conditional", its probability given both its joints (the calibration's pairs_given_joints),
    # with the pairs of two used joints left out of every body paying log(1 - q)
    # (bench/study_conditional_evidence.py)
    edge_evidence: Literal["marginal", "conditional"] = "marginal"
    # with the conditional score, this weight times each candidate edge's evidence that both its
    # joints are true (the calibration's joint_support: log P(score | both true) / P(score | not),
    # for every pair of two used joints); 0: none (bench/study_pair_support.py)
    pair_support: float = 0.0
    # the exact engine reads the drawn ground symbols: each chosen pivot adds its log-odds of
    # being a ground pivot (the model's ground detector, linknet.vision.ground; none: no term)
    ground_evidence: bool = True
    # the exact engine may mark a free end of a plate as a tracer (a coupler point drawn like a
    # pin, on one body: not a joint of the answer) for this many nats, rather than ground it;
    # null: no tracers, every free end is a ground pivot
    tracer_prior: float | None = None
    # the exact engine's answers re-ranked: its rerank_pool best by the score above, then ordered
    # by the sum of these weights times each answer's score parts (linknet.structure.exact.TERMS;
    # a part not named weighs 0), fitted on new images of the training subsets (python
    # bench/study_ranker.py fit); empty: the score's own order
    rerank: dict[ScoreTerm, float] = field(default_factory=dict)
    rerank_pool: int = 30


@dataclass(frozen=True)
class TrainConfig:
    """Where training writes its checkpoint and TensorBoard logs."""

    out: str = "runs/textbook"      # TensorBoard logs and the resolved config
    checkpoint: str = ""            # the model file; empty: OUT/model.pt
    seed: int = 0
    threads: int = 0                # torch threads; 0: torch's default
    validate: bool = True           # PR curves on the split's test subsets after training


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation protocol (section 6): conditions of Table 5, matching radius."""

    conditions: tuple[int, ...] = (1, 5, 9, 10)  # NAIVE vs GRAPH-THEORETIC at SVM+FG / SVM4; ours
    match_radius: float = MATCH_FRACTION  # fraction of the image diagonal (SPEC section 3)
    max_images: int = 0         # per test subset; 0: every image
    # training images per held-out subset (drawn at random from the other subsets); 0: all.
    # The default keeps `python evaluate.py --split S` within 30 minutes on 2 cores.
    train_images: int = 30
    # labelled frame links between ground pivots: scored as edges (SPEC), optional, or dropped
    ground_ground_edges: Literal["keep", "optional", "drop"] = "keep"
    ghost_joints: Literal["keep", "ignore"] = "keep"
    tensorboard_images: int = 3  # example images (detections, top solution) in TensorBoard


@dataclass(frozen=True)
class Config:
    data: DataConfig = field(default_factory=DataConfig)
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    joints: JointConfig = field(default_factory=JointConfig)
    learned: LearnedConfig = field(default_factory=LearnedConfig)
    foreground: ForegroundConfig = field(default_factory=ForegroundConfig)
    bodies: BodyConfig = field(default_factory=BodyConfig)
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    evaluate: EvalConfig = field(default_factory=EvalConfig)


def _convert(value: Any, hint: Any, where: str, source: str) -> Any:
    """Check ``value`` against the type ``hint``; return it converted (lists to tuples)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if dataclasses.is_dataclass(hint):
        return _build(hint, value, where, source)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(value, a, where, source)
            except LinknetError as e:
                errors.append(str(e))
        raise LinknetError(f"key '{where}' has the wrong type: got {value!r}, expected {hint}", source)
    if origin is Literal:
        if value not in args:
            raise LinknetError(f"key '{where}' must be one of {', '.join(map(repr, args))}, got {value!r}", source)
        return value
    if origin is dict:
        if not isinstance(value, dict):
            raise LinknetError(f"key '{where}' must be a mapping, got {value!r}", source)
        return {_convert(k, args[0], where, source): _convert(v, args[1], f"{where}.{k}", source)
                for k, v in value.items()}
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise LinknetError(f"key '{where}' must be a list, got {value!r}", source)
        item = args[0] if args else Any
        return tuple(_convert(v, item, f"{where}[{k}]", source) for k, v in enumerate(value))
    if hint is Any:
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise LinknetError(f"key '{where}' must be true or false, got {value!r}", source)
        return value
    if hint is int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise LinknetError(f"key '{where}' must be an integer, got {value!r}", source)
        return value
    if hint is float:
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise LinknetError(f"key '{where}' must be a number, got {value!r}", source)
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise LinknetError(f"key '{where}' must be a string, got {value!r}", source)
        return value
    raise TypeError(f"unsupported config type {hint} at {where}")


def _build(cls, data: Any, where: str, source: str):
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise LinknetError(f"section '{where or 'top level'}' must be a mapping, got {data!r}", source)
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            prefix = f"{where}." if where else ""
            raise LinknetError(f"unknown config key '{prefix}{key}' (known: {', '.join(sorted(names))})", source)
    kwargs = {k: _convert(v, hints[k], f"{where}.{k}" if where else k, source) for k, v in data.items()}
    for f in dataclasses.fields(cls):
        registry = f.metadata.get("registry")
        if registry is not None and f.name in kwargs and kwargs[f.name] not in registry:
            key = f"{where}.{f.name}" if where else f.name
            raise LinknetError(f"key '{key}' must name a {registry.kind} ({', '.join(map(repr, registry))}), "
                               f"got {kwargs[f.name]!r}", source)
    return cls(**kwargs)


def config_from_dict(data: dict, source: str = "<config>") -> Config:
    return _build(Config, data, "", source)


def missing_keys(data: Any, cls=Config, where: str = "") -> list[str]:
    """Dotted keys of ``cls`` that ``data`` lacks (a resolved config names every key)."""
    if not isinstance(data, dict):
        return [where or "top level"]
    hints = typing.get_type_hints(cls)
    missing = []
    for f in dataclasses.fields(cls):
        key = f"{where}.{f.name}" if where else f.name
        if f.name not in data:
            missing.append(key)
        elif dataclasses.is_dataclass(hints[f.name]):
            missing += missing_keys(data[f.name], hints[f.name], key)
    return missing


def load_config(path: str | os.PathLike | None = None, overrides: dict | None = None) -> Config:
    """Load a YAML config (defaults where ``path`` is None), then apply ``overrides``.

    ``overrides`` maps dotted keys to values, e.g. ``{"joints.method": "csvm"}``.
    """
    data: dict = {}
    source = str(path) if path is not None else "<defaults>"
    if path is not None:
        try:
            text = Path(path).read_text()
        except FileNotFoundError:
            raise LinknetError("no such config file", path) from None
        except (OSError, UnicodeDecodeError) as e:
            raise LinknetError(f"cannot read config ({e})", path) from None
        try:
            data = yaml.safe_load(text) or {}
        except yaml.YAMLError as e:
            raise LinknetError(f"not valid YAML ({' '.join(str(e).split())})", path) from None
    for dotted, value in (overrides or {}).items():
        node = data
        *parents, last = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise LinknetError(f"cannot set '{dotted}': '{p}' is not a section", source)
        node[last] = value
    return config_from_dict(data, source)


def config_to_dict(config) -> dict:
    """A plain, YAML-safe dict of a config (tuples as lists)."""
    def plain(v):
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        return v
    return plain(config)


def save_config(path: str | os.PathLike, config) -> Path:
    """Write the resolved config as YAML, atomically."""
    text = yaml.safe_dump(config_to_dict(config), sort_keys=False)
    return atomic_write_bytes(path, text.encode())
