"""A learned pair verifier: is the straight segment between two candidate joints one rigid body?
(issue 15, section 2; line-of-interest pooling as in L-CNN wireframe parsing, Zhou et al. 2019).

SVM7 sees a pair through a handful of numbers (geodesic time and distance, the ink of a corridor
along the segment). What a person checks is the picture along the segment: a bar of even width
running from one pin glyph to the other, not a dimension line, a hatching or two bodies meeting
at a third pin. :func:`pair_strips` resamples the working-scale image along every pair's segment
into a strip of fixed size (``ALONG`` samples from a little before one joint to a little past the
other, ``ACROSS`` samples over a fixed width in working pixels, so a bar's width reads the same
in a short and a long pair), with a second channel of the ink dilated so that a thin line is
not lost between samples. :class:`PairNet`, a small convolutional network, reads the strip and the
pair's length, and gives the logit that both joints are on one body. The strip is read both ways
(joint ``a`` to ``b`` and ``b`` to ``a``) and the two logits averaged, so the score is symmetric.

The verifier learns from the pairs of out-of-fold joint detections (as SVM4 does, section 5.2.1),
so it sees the false joints the recognizer meets. Its logit joins the body classifier as one more
pair feature (``svm8``, :mod:`linknet.vision.bodies`); trained per fold, it gives that feature
out of fold.
"""

from __future__ import annotations

import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

#: samples along a pair's segment (from ``-MARGIN`` before one joint to ``MARGIN`` past the other)
ALONG = 48
#: samples across it (odd: one runs down the segment itself)
ACROSS = 13
#: half the strip's width, working pixels
HALF_WIDTH = 9.0
#: working pixels the strip reaches past each joint
MARGIN = 10.0


def _ink(grey: np.ndarray) -> Tensor:
    """``(1, 2, H, W)``: the ink (1 = black) and the ink dilated by a 5 x 5 maximum."""
    ink = 1.0 - torch.as_tensor(np.asarray(grey, np.float32))[None, None]
    return torch.cat([ink, F.max_pool2d(ink, 5, 1, 2)], 1)


def pair_strips(grey: np.ndarray, joints: np.ndarray, pairs: np.ndarray, ink: Tensor | None = None) -> Tensor:
    """The strips of ``pairs`` ``(P, 2)`` of ``joints`` ``(K, 2)`` (working pixels, pixel centres
    at ``+ 0.5``) of the working-scale grey image: ``(P, 2, ACROSS, ALONG)``, ink = 1, read from
    the first joint of each pair to the second."""
    joints = torch.as_tensor(np.asarray(joints, np.float32)).reshape(-1, 2)
    pairs = torch.as_tensor(np.ascontiguousarray(pairs, np.int64)).reshape(-1, 2)
    ink = _ink(grey) if ink is None else ink
    if not len(pairs):
        return ink.new_zeros((0, 2, ACROSS, ALONG))
    a, b = joints[pairs[:, 0]], joints[pairs[:, 1]]
    d = b - a
    length = d.norm(dim=1, keepdim=True).clamp(min=1.0)
    u = d / length
    n = torch.stack([-u[:, 1], u[:, 0]], 1)
    t = torch.linspace(0, 1, ALONG)[None, :, None]  # (1, L, 1)
    start, end = a - u * MARGIN, b + u * MARGIN
    line = start[:, None] + (end - start)[:, None] * t  # (P, L, 2)
    s = torch.linspace(-HALF_WIDTH, HALF_WIDTH, ACROSS)[None, :, None, None]  # (1, A, 1, 1)
    points = line[:, None] + s * n[:, None, None]  # (P, A, L, 2)
    h, w = ink.shape[-2:]
    grid = torch.stack([points[..., 0] * (2 / w) - 1, points[..., 1] * (2 / h) - 1], -1)  # align_corners=False
    strips = []
    for chunk in torch.split(grid, 512):
        strips.append(F.grid_sample(ink.expand(len(chunk), -1, -1, -1), chunk, mode="bilinear",
                                    padding_mode="zeros", align_corners=False))
    return torch.cat(strips)


def _block(cin: int, cout: int, stride=1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class PairNet(nn.Module):
    """``(P, 2, ACROSS, ALONG)`` strips and ``(P, 1)`` log relative lengths -> ``(P,)`` logits."""

    def __init__(self, width: int = 16):
        super().__init__()
        w = int(width)
        self.width = w
        self.features = nn.Sequential(_block(2, w), _block(w, 2 * w, (1, 2)), _block(2 * w, 2 * w, 2),
                                      _block(2 * w, 3 * w, 2))
        with torch.no_grad():
            flat = self.features(torch.zeros(1, 2, ACROSS, ALONG)).numel()
        self.head = nn.Sequential(nn.Linear(flat + 1, 64), nn.ReLU(inplace=True), nn.Linear(64, 1))

    def forward(self, strips: Tensor, length: Tensor) -> Tensor:
        f = self.features(strips).flatten(1)
        return self.head(torch.cat([f, length], 1))[:, 0]


def _relative_length(grey: np.ndarray, joints: np.ndarray, pairs: np.ndarray) -> Tensor:
    """``(P, 1)`` log of each pair's length over the image diagonal."""
    xy = np.asarray(joints, np.float64).reshape(-1, 2)
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    length = np.linalg.norm(xy[pairs[:, 1]] - xy[pairs[:, 0]], axis=1)
    diag = float(np.hypot(*np.shape(grey)))
    return torch.as_tensor(np.log(np.maximum(length, 1.0) / diag), dtype=torch.float32)[:, None]


class PairVerifier:
    """A trained :class:`PairNet`: ``logits(grey, joints, pairs)`` the symmetric logit of each pair."""

    def __init__(self, net: PairNet | None = None):
        self.net = (net or PairNet()).eval()
        self.training: dict = {}

    @torch.no_grad()
    def logits(self, grey: np.ndarray, joints: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
        if not len(pairs):
            return np.zeros(0)
        ink = _ink(grey)
        length = _relative_length(grey, joints, pairs)
        out = []
        for order in (pairs, pairs[:, ::-1]):
            out.append(self.net(pair_strips(grey, joints, order, ink), length))
        return (0.5 * (out[0] + out[1])).double().numpy()

    def matrix(self, grey: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """``(K, K)`` the logit of every pair (symmetric; 0 on the diagonal)."""
        k = len(np.asarray(joints).reshape(-1, 2))
        i, j = np.triu_indices(k, 1)
        m = np.zeros((k, k))
        if k > 1:
            m[i, j] = m[j, i] = self.logits(grey, joints, np.stack([i, j], 1))
        return m

    def to_state(self) -> dict:
        return {"net": {k: v.clone() for k, v in self.net.state_dict().items()}, "width": self.net.width,
                "training": self.training}

    @classmethod
    def from_state(cls, state: dict) -> "PairVerifier":
        net = PairNet(int(state["width"]))
        net.load_state_dict(state["net"])
        v = cls(net)
        v.training = dict(state.get("training", {}))
        return v


def training_pairs(images: list[np.ndarray], joints: list[np.ndarray], truth: list[np.ndarray],
                   scored: list[np.ndarray]) -> tuple[Tensor, Tensor, Tensor]:
    """Every scored pair of the given joint sets (all pairs ``i < j``, row-major) as strips:
    ``(strips (N, 2, ACROSS, ALONG), lengths (N, 1), truth (N,))``."""
    strips, lengths, ys = [], [], []
    for grey, xy, y, s in zip(images, joints, truth, scored):
        k = len(xy)
        if k < 2:
            continue
        i, j = np.triu_indices(k, 1)
        pairs = np.stack([i, j], 1)[np.asarray(s, bool)]
        strips.append(pair_strips(grey, xy, pairs))
        lengths.append(_relative_length(grey, xy, pairs))
        ys.append(torch.as_tensor(np.asarray(y, bool)[np.asarray(s, bool)], dtype=torch.float32))
    if not strips:
        return torch.zeros(0, 2, ACROSS, ALONG), torch.zeros(0, 1), torch.zeros(0)
    return torch.cat(strips), torch.cat(lengths), torch.cat(ys)


def train_pair_verifier(strips: Tensor, lengths: Tensor, truth: Tensor, epochs: int = 8, batch: int = 256,
                        lr: float = 3e-3, width: int = 16, seed: int = 0, progress: bool = False,
                        log=None) -> PairVerifier:
    """Fit a :class:`PairNet` on strips (:func:`training_pairs`) with a class-balanced logistic
    loss; each batch reads half its strips the other way round and mirrored across (a pair has no
    direction, a drawing no handedness). ``log(step, dict)``: the loss of each batch."""
    from tqdm import tqdm

    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    net = PairNet(width)
    n = len(truth)
    positives = float(truth.sum())
    pos_weight = torch.tensor((n - positives) / max(positives, 1.0))
    steps = epochs * max(1, -(-n // batch))
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    bar = tqdm(total=steps, desc="train pair verifier", unit="batch", disable=not progress)
    t0, step, history = time.perf_counter(), 0, []
    net.train()
    for _ in range(epochs):
        order = torch.randperm(n, generator=g)
        for start in range(0, n, batch):
            idx = order[start:start + batch]
            x = strips[idx].clone()
            turn = torch.rand(len(idx), generator=g) < 0.5
            x[turn] = x[turn].flip(3)
            mirror = torch.rand(len(idx), generator=g) < 0.5
            x[mirror] = x[mirror].flip(2)
            loss = F.binary_cross_entropy_with_logits(net(x, lengths[idx]), truth[idx], pos_weight=pos_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            history.append(loss.item())
            if log is not None:
                log(step, {"loss": history[-1]})
            bar.update(1)
            bar.set_postfix(loss=f"{np.mean(history[-20:]):.3f}", refresh=False)
    bar.close()
    verifier = PairVerifier(net.eval())
    verifier.training = {"pairs": n, "true_pairs": int(positives), "epochs": epochs, "steps": steps,
                         "seconds": time.perf_counter() - t0,
                         "final_loss": float(np.mean(history[-20:])) if history else None}
    return verifier


def stacked_pair_verifier(images: list[np.ndarray], joints: list[np.ndarray], truth: list[np.ndarray],
                          scored: list[np.ndarray], fold: np.ndarray, extra: tuple[Tensor, Tensor, Tensor] | None = None,
                          progress: bool = False, log=None, fold_epochs: int | None = None,
                          **options) -> tuple[PairVerifier, list[np.ndarray]]:
    """The verifier of every image's pairs, and each image's logits out of fold (stacking).

    Args:
        images: working-scale grey images; joints: their ``(K, 2)`` out-of-fold detections;
            truth, scored: ``(P,)`` of their pairs (all pairs ``i < j``, row-major).
        fold: ``(N,)`` the stacking fold of each image. extra: strips that every verifier
            also learns from (:func:`training_pairs` of other images), or None.
        fold_epochs: the epochs of the fold verifiers (None: ``options``' epochs, as the final
            verifier's); their logits only teach the body classifier how far to trust the final one.
        options: of :func:`train_pair_verifier`; ``log`` goes to the final verifier's training.

    Returns:
        ``(verifier, logits)``: the verifier trained on every image, and per image the ``(K, K)``
        logits of a verifier trained on the other folds (:meth:`PairVerifier.matrix`).
    """
    per_image = [training_pairs([g], [xy], [t], [s]) for g, xy, t, s in zip(images, joints, truth, scored)]
    fold = np.asarray(fold)

    def fit(keep, fit_options: dict, log=None) -> PairVerifier:
        parts = [per_image[i] for i in keep] + ([extra] if extra is not None else [])
        strips, lengths, ys = (torch.cat([p[k] for p in parts]) for k in range(3))
        return train_pair_verifier(strips, lengths, ys, progress=progress, log=log, **fit_options)

    fold_options = dict(options, epochs=fold_epochs) if fold_epochs else options
    logits: list = [None] * len(images)
    for f in np.unique(fold):
        verifier = fit(np.flatnonzero(fold != f), fold_options)
        for i in np.flatnonzero(fold == f):
            logits[i] = verifier.matrix(images[i], joints[i])
    return fit(np.arange(len(images)), options, log), logits
