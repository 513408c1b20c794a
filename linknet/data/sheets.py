"""Contact sheets: a dataset's images with their labels drawn over, to look at.

Joints are circles (ground pivots green, others red), edges magenta lines, tracer points
(``extra_points``) blue squares; each thumbnail carries its name and subset. Any SPEC dataset
works, generated or real (``../shared/realworld``), so synthetic and real sets can be compared
side by side.
"""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from linknet.data.labels import Sample, load_dataset
from linknet.data.render.primitives import font
from linknet.errors import LinknetError
from linknet.fileio import load_rgb, save_image

EDGE = (230, 0, 200)
JOINT = (230, 30, 30)
GROUND = (0, 170, 0)
EXTRA = (20, 90, 255)


def overlay(sample: Sample, line_width: int = 2) -> Image.Image:
    """The sample's image with its label drawn over it."""
    image = Image.fromarray(load_rgb(sample.image_path))
    draw = ImageDraw.Draw(image)
    label = sample.label
    sx, sy = image.width / label.width, image.height / label.height
    pts = label.joints * [sx, sy]
    r = max(4.0, 0.01 * np.hypot(image.width, image.height))
    for i, j in label.edges:
        draw.line([tuple(pts[i]), tuple(pts[j])], fill=EDGE, width=line_width)
    ground = set(label.ground)
    for k, (x, y) in enumerate(pts):
        colour = GROUND if k in ground else JOINT
        draw.ellipse([x - r, y - r, x + r, y + r], outline=colour, width=line_width + 1)
    for x, y in label.extra_points * [sx, sy]:
        draw.rectangle([x - r * 0.8, y - r * 0.8, x + r * 0.8, y + r * 0.8], outline=EXTRA, width=line_width + 1)
    return image


def contact_sheet(dataset_dir: str | os.PathLike, out_png: str | os.PathLike, columns: int = 6,
                  limit: int | None = None, cell: int = 300, per_subset: int | None = None) -> Path:
    """Write a PNG grid of the dataset's images with labels drawn over.

    Args:
        dataset_dir: a SPEC dataset folder (``images/``, ``labels/``).
        out_png: where to write the sheet.
        columns: thumbnails per row.
        limit: at most this many images (the first ones by name); None: all.
        cell: thumbnail width in pixels (height 3/4 of it, plus a caption line).
        per_subset: at most this many images of each subset (the first by name), so that one
            sheet shows every family or sketcher; None: no such cap.

    Returns:
        The path written.
    """
    if columns < 1:
        raise LinknetError(f"columns must be at least 1, got {columns}", "<show>")
    samples = load_dataset(dataset_dir)
    if per_subset is not None:
        taken: Counter = Counter()
        kept = []
        for sample in samples:
            taken[sample.label.subset] += 1
            if taken[sample.label.subset] <= per_subset:
                kept.append(sample)
        samples = kept
    if limit is not None:
        samples = samples[:max(int(limit), 0)]
    if not samples:
        raise LinknetError("nothing to show (limit 0)", dataset_dir)
    th, caption = int(cell * 0.75), 30
    rows = (len(samples) + columns - 1) // columns
    sheet = Image.new("RGB", (columns * cell, rows * (th + caption)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    f = font("sans", 11)
    for k, sample in enumerate(samples):
        thumb = overlay(sample, line_width=max(2, int(round(sample.label.width / 400))))
        thumb.thumbnail((cell - 6, th - 6), Image.LANCZOS)
        x, y = (k % columns) * cell, (k // columns) * (th + caption)
        sheet.paste(thumb, (x + (cell - thumb.width) // 2, y + (th - thumb.height) // 2))
        draw.rectangle([x, y, x + cell - 1, y + th + caption - 1], outline=(210, 210, 210))
        draw.text((x + 4, y + th + 2), sample.name[:48], font=f, fill=(0, 0, 0))
        sub = " / ".join(str(v) for v in (sample.label.subset, sample.label.kind) if v)
        draw.text((x + 4, y + th + 15), sub[:48], font=f, fill=(90, 90, 90))
    return save_image(out_png, sheet)
