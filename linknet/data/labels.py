"""Labelled images and datasets in the format of SPEC section 1, and LabelMe import.

A dataset is a folder with ``images/`` and ``labels/``; each ``labels/NAME.json`` names its image
relative to the folder. Reading validates every field and raises a one-line
:class:`~linknet.errors.LinknetError` naming the file and the fault; unknown optional keys
(``source``, ``notes``, ``ghost_joints`` ...) are kept in ``extra`` and written back unchanged.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from linknet.errors import LinknetError
from linknet.fileio import atomic_write_json, open_image, read_json
from linknet.mechanics.linkage import Linkage

REQUIRED_KEYS = ("image", "width", "height", "joints", "edges")
KINDS = ("textbook", "sketch", "render")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".gif", ".tif", ".tiff", ".webp")


@dataclass(frozen=True, eq=False)
class Label:
    """One labelled image (SPEC section 1)."""

    image: str
    width: int
    height: int
    linkage: Linkage
    subset: str | None = None
    kind: str | None = None
    extra_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def joints(self) -> np.ndarray:
        return self.linkage.joints

    @property
    def edges(self) -> tuple[tuple[int, int], ...]:
        return self.linkage.edges

    @property
    def ground(self) -> tuple[int, ...]:
        return self.linkage.ground

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "image": self.image,
            "width": int(self.width),
            "height": int(self.height),
            "joints": [[round(float(x), 3), round(float(y), 3)] for x, y in self.joints],
            "edges": [[int(i), int(j)] for i, j in self.edges],
            "ground": [int(g) for g in self.ground],
        }
        if self.subset is not None:
            out["subset"] = self.subset
        if self.kind is not None:
            out["kind"] = self.kind
        if len(self.extra_points):
            out["extra_points"] = [[round(float(x), 3), round(float(y), 3)] for x, y in self.extra_points]
        for k, v in self.extra.items():
            out.setdefault(k, v)
        return out


def _points(value, key: str, path) -> np.ndarray:
    if not isinstance(value, list):
        raise LinknetError(f"'{key}' must be a list of [x, y] pairs", path)
    for k, p in enumerate(value):
        if (not isinstance(p, (list, tuple)) or len(p) != 2
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in p)):
            raise LinknetError(f"'{key}'[{k}] must be a pair of finite numbers, got {p!r}", path)
    return np.asarray(value, dtype=np.float64).reshape(-1, 2)


def parse_label(data: Any, path: str | os.PathLike = "<label>") -> Label:
    """Validate a decoded label object; every fault is a one-line error naming ``path``."""
    if not isinstance(data, dict):
        raise LinknetError("a label must be a JSON object", path)
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise LinknetError(f"missing key(s) {', '.join(repr(k) for k in missing)}", path)
    if not isinstance(data["image"], str) or not data["image"]:
        raise LinknetError("'image' must be a non-empty path string", path)
    for key in ("width", "height"):
        v = data[key]
        if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
            raise LinknetError(f"'{key}' must be a positive integer, got {v!r}", path)
    joints = _points(data["joints"], "joints", path)
    n = len(joints)
    edges = data["edges"]
    if not isinstance(edges, list):
        raise LinknetError("'edges' must be a list of [i, j] index pairs", path)
    seen = set()
    for k, e in enumerate(edges):
        if (not isinstance(e, (list, tuple)) or len(e) != 2
                or not all(isinstance(i, int) and not isinstance(i, bool) for i in e)):
            raise LinknetError(f"'edges'[{k}] must be a pair of joint indices, got {e!r}", path)
        i, j = e
        if not (0 <= i < n and 0 <= j < n):
            raise LinknetError(f"'edges'[{k}] = {e} indexes outside the {n} joints", path)
        if i == j:
            raise LinknetError(f"'edges'[{k}] = {e} is a self-loop", path)
        if i > j:
            raise LinknetError(f"'edges'[{k}] = {e} must be written with i < j", path)
        if (i, j) in seen:
            raise LinknetError(f"'edges'[{k}] = {e} is a duplicate edge", path)
        seen.add((i, j))
    ground = data.get("ground", [])
    if not isinstance(ground, list) or not all(isinstance(g, int) and not isinstance(g, bool) for g in ground):
        raise LinknetError("'ground' must be a list of joint indices", path)
    for g in ground:
        if not 0 <= g < n:
            raise LinknetError(f"'ground' index {g} is outside the {n} joints", path)
    if len(set(ground)) != len(ground):
        raise LinknetError("'ground' lists a joint twice", path)
    subset = data.get("subset")
    if subset is not None and not isinstance(subset, str):
        raise LinknetError("'subset' must be a string", path)
    kind = data.get("kind")
    if kind is not None and kind not in KINDS:
        raise LinknetError(f"'kind' must be one of {', '.join(KINDS)}, got {kind!r}", path)
    extra_points = _points(data.get("extra_points", []), "extra_points", path)
    known = set(REQUIRED_KEYS) | {"ground", "subset", "kind", "extra_points"}
    extra = {k: v for k, v in data.items() if k not in known}
    return Label(
        image=data["image"], width=data["width"], height=data["height"],
        linkage=Linkage(joints, [tuple(e) for e in edges], ground),
        subset=subset, kind=kind, extra_points=extra_points, extra=extra,
    )


def read_label(path: str | os.PathLike) -> Label:
    return parse_label(read_json(path), path)


def write_label(path: str | os.PathLike, label: Label) -> Path:
    return atomic_write_json(path, label.to_json())


@dataclass(frozen=True)
class Sample:
    """One image of a dataset: its label and the absolute path of its image."""

    name: str
    image_path: Path
    label: Label


def load_dataset(root: str | os.PathLike, check_images: bool = False) -> list[Sample]:
    """Every labelled image of a SPEC dataset folder, sorted by name.

    With ``check_images`` each image is also opened and its size compared with the label's.
    """
    root = Path(root)
    labels_dir = root / "labels"
    if not root.is_dir():
        raise LinknetError("no such dataset folder", root)
    if not labels_dir.is_dir():
        raise LinknetError("not a dataset: it has no labels/ folder (see SPEC section 1)", root)
    samples = []
    for lp in sorted(labels_dir.glob("*.json")):
        label = read_label(lp)
        image_path = (root / label.image).resolve()
        if not image_path.is_file():
            raise LinknetError(f"its image {label.image!r} does not exist", lp)
        if check_images:
            w, h = open_image(image_path).size
            if (w, h) != (label.width, label.height):
                raise LinknetError(f"image is {w} x {h} but the label says {label.width} x {label.height}", lp)
        samples.append(Sample(lp.stem, image_path, label))
    if not samples:
        raise LinknetError("dataset has no labels/*.json files", root)
    return samples


def _xy_pairs(pts) -> bool:
    return isinstance(pts, list) and all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                    and math.isfinite(v) for v in p) for p in pts)


def import_labelme(path: str | os.PathLike, ground_words=("ground", "g", "fixed", "frame")) -> Label:
    """Read a LabelMe annotation file as a label.

    Point shapes are joints; a line (or two-point linestrip) shape joins the two joints nearest to
    its ends; a point whose label or flags say ground (``ground``, ``fixed``, ``frame``; or a
    label ending in ``_ground``) is a ground pivot.
    """
    data = read_json(path)
    if not isinstance(data, dict) or not isinstance(data.get("shapes"), list):
        raise LinknetError("not a LabelMe file: no 'shapes' list", path)
    points, ground, lines = [], [], []
    for k, shape in enumerate(data["shapes"]):
        if not isinstance(shape, dict):
            raise LinknetError(f"shape {k} is not a JSON object", path)
        kind = shape.get("shape_type", "polygon")
        pts = shape.get("points") or []
        if kind in ("point", "line", "linestrip") and not _xy_pairs(pts):
            raise LinknetError(f"shape {k}'s 'points' must be a list of [x, y] pairs of finite numbers", path)
        name = str(shape.get("label", "")).strip().lower()
        flags = shape.get("flags") if isinstance(shape.get("flags"), dict) else {}
        flags = {str(f).lower() for f, on in flags.items() if on}
        if kind == "point":
            if len(pts) != 1:
                raise LinknetError(f"shape {k} is a point with {len(pts)} coordinates", path)
            if name in ground_words or name.endswith("_ground") or flags & set(ground_words):
                ground.append(len(points))
            points.append(pts[0])
        elif kind in ("line", "linestrip") and len(pts) == 2:
            lines.append((k, pts))
    if not points:
        raise LinknetError("LabelMe file has no point shapes (joints)", path)
    joints = np.asarray(points, dtype=np.float64)
    edges = set()
    for k, (a, b) in lines:
        ia = int(np.argmin(np.linalg.norm(joints - np.asarray(a), axis=1)))
        ib = int(np.argmin(np.linalg.norm(joints - np.asarray(b), axis=1)))
        if ia == ib:
            raise LinknetError(f"line shape {k} has both ends on joint {ia}", path)
        edges.add((min(ia, ib), max(ia, ib)))
    width, height = data.get("imageWidth"), data.get("imageHeight")
    image = data.get("imagePath")
    if not isinstance(width, int) or not isinstance(height, int) or not image:
        raise LinknetError("LabelMe file lacks imagePath, imageWidth or imageHeight", path)
    return Label(image=str(image), width=width, height=height,
                 linkage=Linkage(joints, sorted(edges), ground))
