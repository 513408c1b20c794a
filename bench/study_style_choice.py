"""Study: can the drawing's look choose the shipped model (textbook or sketch)?

    python bench/study_style_choice.py [--epochs 8] [--out docs/results/style_choice_2026-12-22.json]

A 4-block CNN on 48 patches of 64 x 64 working pixels around ink, an image's logit the mean of its
patches' (positive: sketch). It learns from the textbook split's training families and 300
randomized images (drawn by software: "textbook") and from the sketch split's training sketchers
and 40 new hands of the sketcher distribution (25-64, 6 images each: "sketch"). Reported:
accuracy on training subsets left out of its training (held-in: the basis for any choice), on
the held-out subsets, and on ``../shared/realworld`` taking the label ``kind`` sketch as sketch
and textbook or render as textbook (evaluation only). See docs/studies.md (2026-12-22).
"""
import argparse
import json
import time

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image
from torch import nn

from linknet.config import Config
from linknet.data import render
from linknet.data.datasets import build, cached_randomized, cached_split, split_subsets
from linknet.data.labels import load_dataset
from linknet.data.render.styles import sketcher_of_index
from linknet.fileio import atomic_write_json, load_grey
from linknet.vision.prepare import prepare_image

PATCH, PATCHES = 64, 48
HELD_IN = {"atlas_scan", "simulator", "sketcher03", "sketcher10", "sketcher16", "sketcher20", "sketcher25"}


def ink_patches(grey: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``(count, PATCH, PATCH)`` crops centred on random ink pixels, white beyond the border."""
    ink = np.argwhere(grey < 0.6)
    if len(ink) == 0:
        ink = np.array([[grey.shape[0] // 2, grey.shape[1] // 2]])
    centres = ink[rng.integers(0, len(ink), count)]
    padded = np.pad(grey, PATCH // 2, constant_values=1.0)
    return np.stack([padded[y:y + PATCH, x:x + PATCH] for y, x in centres]).astype(np.float32)


class StyleNet(nn.Module):
    def __init__(self, width: int = 16):
        super().__init__()
        ch = [1, width, 2 * width, 4 * width, 4 * width]
        self.body = nn.Sequential(*[m for i in range(4) for m in (
            nn.Conv2d(ch[i], ch[i + 1], 3, padding=1), nn.BatchNorm2d(ch[i + 1]), nn.ReLU(), nn.MaxPool2d(2))])
        self.head = nn.Linear(ch[-1], 1)

    def forward(self, x):
        return self.head(self.body(1.0 - x[:, None]).mean((2, 3)))[:, 0]


def images(config: Config, rng: np.random.Generator):
    """``(is_sketch, subset, held_out, patches)`` of every image the study uses but the real ones."""
    for split in ("textbook", "sketch"):
        held = set(split_subsets(split)[1])
        for s in load_dataset(cached_split(split, config, progress=True)):
            yield split == "sketch", s.label.subset, s.label.subset in held, ink_patches(load_grey(s.image_path), PATCHES, rng)
    for s in load_dataset(cached_randomized(config, 1000, config.learned.seed, progress=True))[:300]:
        yield False, "randomized", False, ink_patches(prepare_image(s.image_path).grey, PATCHES, rng)
    g = config.generator
    for k in range(25, 65):
        hand, style = sketcher_of_index(k, f"hand{k}")
        for j in range(6):
            r = np.random.default_rng([77, k, j])
            image = render.render(build(g, r), style, r, g.width, g.height, config.render.supersample, hand).image
            grey = np.asarray(Image.fromarray(image).convert("L"), np.float32) / 255
            yield True, f"hand{k}", False, ink_patches(grey, PATCHES, rng)


def fit(x: torch.Tensor, y: torch.Tensor, epochs: int, rng: np.random.Generator, per: int = 16, batch: int = 32):
    torch.manual_seed(0)
    net = StyleNet()
    opt = torch.optim.AdamW(net.parameters(), 3e-3, weight_decay=1e-4)
    steps = epochs * -(-len(x) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, 3e-3, total_steps=steps)
    pos = y.mean().item()
    for epoch in range(epochs):
        total = 0.0
        for b in np.array_split(rng.permutation(len(x)), steps // epochs):
            bi = torch.from_numpy(b)
            pick = torch.from_numpy(rng.integers(0, x.shape[1], (len(b), per)))
            xb = x[bi[:, None], pick].reshape(-1, PATCH, PATCH)
            yb = y[bi].repeat_interleave(per)
            if rng.random() < 0.5:
                xb = xb.flip(2)
            if rng.random() < 0.5:
                xb = xb.transpose(1, 2)
            xb = xb.clamp(0, 1) ** float(np.exp(rng.normal(0, 0.3)))
            w = torch.where(yb > 0, 0.5 / pos, 0.5 / (1 - pos))
            loss = (F.binary_cross_entropy_with_logits(net(xb), yb, reduction="none") * w).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(b)
        print(f"epoch {epoch}: loss {total / len(x):.3f}", flush=True)
    return net.eval()


def accuracy(net, x, y, subsets) -> dict:
    with torch.no_grad():
        logit = np.array([net(p).mean().item() for p in x])
    ok = (logit > 0) == (y.numpy() > 0)
    per = {s: float(ok[subsets == s].mean()) for s in sorted(set(subsets))}
    return {"accuracy": float(ok.mean()), "subsets": per}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--realworld", default="../shared/realworld")
    p.add_argument("--out", default="docs/results/style_choice_2026-12-22.json")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    rows = list(images(Config(), rng))
    sketch = torch.tensor([float(r[0]) for r in rows])
    subset = np.array([r[1] for r in rows])
    held = np.array([r[2] for r in rows])
    x = torch.from_numpy(np.stack([r[3] for r in rows]))
    train = np.nonzero(~held & ~np.isin(subset, list(HELD_IN)))[0]
    t0 = time.time()
    net = fit(x[train], sketch[train], args.epochs, rng)
    out = {"train_images": len(train), "fit_seconds": round(time.time() - t0, 1)}
    for name, idx in (("held_in", np.nonzero(np.isin(subset, list(HELD_IN)) & ~held)[0]), ("held_out", np.nonzero(held)[0])):
        out[name] = accuracy(net, x[idx], sketch[idx], subset[idx])
    real = load_dataset(args.realworld)
    kinds = np.array([s.label.kind for s in real])
    xr = torch.from_numpy(np.stack([ink_patches(prepare_image(s.image_path).grey, PATCHES, rng) for s in real]))
    out["realworld"] = accuracy(net, xr, torch.tensor((kinds == "sketch").astype(np.float32)), kinds)
    for name in ("held_in", "held_out", "realworld"):
        print(name, json.dumps(out[name]))
    atomic_write_json(args.out, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
