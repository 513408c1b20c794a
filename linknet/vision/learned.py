"""A learned joint detector: a small fully convolutional network's heat map of pin centres
(issue 15, section 2; CenterNet-style, Zhou et al. 2019, "Objects as Points").

The HOG templates (:mod:`linknet.vision.joints`) learn what a pin glyph of the training families
looks like. What stays the same in every style is that pins are where straight bars end or
meet; a network that sees 120 px of context around every point can learn that from a far wider
set of drawings (the randomized family, :mod:`linknet.data.render.randomized`).

:class:`PinNet` reads the working-scale grey image (ink = 1) at half resolution and gives, on a
grid of stride 4 (working pixels), three maps: the pin-centre logit, the sub-pixel offset of the
centre within its cell, and the logit that a pin there is a ground pivot. Training targets are
Gaussians at the true pins (CenterNet's penalty-reduced focal loss), the offset and ground losses
are read at the pins' cells only; tracer points drawn like pins (``extra_points``) are left out
of the loss, as the scorer leaves them out. :class:`LearnedJointDetector` decodes the peaks
(the HOG detector's suppression radius) and reports, like it, ``(xy, logit)``.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from linknet.vision import junctions
from linknet.vision.foreground import filter_by_mask
from linknet.vision.joints import JointVariant, non_maximum_suppression

#: working pixels per cell of the output maps
STRIDE = 4
#: the network reads the working-scale image at this fraction
INPUT_SCALE = 0.5
#: Gaussian of the centre targets, in cells
TARGET_SIGMA = 1.0
#: a candidate only the network proposed joins above this fused log-odds (``learned.floor``)
FUSION_FLOOR = -2.0
#: Strokes ending at a candidate counted by the fusion's fourth feature.
MAX_STROKE_ENDS = 4
#: The learned joint methods of the split protocol, beside Table 1's (both with h1): the network
#: alone and fused with the CSVM (what the shipped models detect with).
NET_VARIANT = JointVariant("NET+FG", False, True)
FUSED_VARIANT = JointVariant("FUSED+FG", True, True)
LEARNED_VARIANTS = (NET_VARIANT, FUSED_VARIANT)


def _conv(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, padding=dilation, dilation=dilation, bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class PinNet(nn.Module):
    """Half-resolution grey in, stride-4 maps out: ``(B, 1, H, W) -> (B, 4, H/2, W/2)``
    (centre logit, offset x, offset y, ground logit), ``H`` and ``W`` multiples of 4 (of the
    half-resolution input). Receptive field about 60 input pixels (120 working pixels)."""

    def __init__(self, width: int = 32):
        super().__init__()
        w = int(width)
        self.width = w
        self.stem = nn.Sequential(_conv(1, w // 2), _conv(w // 2, w, stride=2), _conv(w, w))
        self.down = nn.Sequential(_conv(w, 2 * w, stride=2), _conv(2 * w, 2 * w, dilation=2),
                                  _conv(2 * w, 2 * w, dilation=4), _conv(2 * w, 2 * w, dilation=8))
        self.fuse = nn.Sequential(nn.Conv2d(3 * w, w, 1, bias=False), nn.BatchNorm2d(w), nn.ReLU(inplace=True),
                                  _conv(w, w))
        self.head = nn.Conv2d(w, 4, 1)
        with torch.no_grad():  # CenterNet's prior: the heat starts near p = 0.01 everywhere
            self.head.bias.zero_()
            self.head.bias[0] = -4.6

    def forward(self, x: Tensor) -> Tensor:
        a = self.stem(x)
        b = self.down(a)
        b = F.interpolate(b, size=a.shape[-2:], mode="bilinear", align_corners=False)
        return self.head(self.fuse(torch.cat([a, b], 1)))


def network_input(grey: np.ndarray) -> Tensor:
    """The working-scale grey image ``(H, W)`` (0 = ink) as the network reads it:
    ``(1, 1, H', W')``, ink = 1, at :data:`INPUT_SCALE`, padded to a multiple of 4."""
    t = 1.0 - torch.as_tensor(np.asarray(grey, np.float32))[None, None]
    t = F.avg_pool2d(t, 2, ceil_mode=True)
    h, w = t.shape[-2:]
    return F.pad(t, (0, (-w) % 4, 0, (-h) % 4))


def targets(shape: tuple[int, int], joints: np.ndarray, ground: np.ndarray, ignore: np.ndarray
            ) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """Training targets on a ``shape`` grid of stride :data:`STRIDE`.

    Returns ``heat (h, w)`` (a Gaussian peak of 1 at each pin's cell), ``weight (h, w)`` (0
    around ignored points), the pins' cells ``(K, 2)`` (row, col), their offsets ``(K, 2)`` (x,
    y, in cells) and whether each is a ground pivot ``(K,)``."""
    h, w = shape
    heat = torch.zeros(h, w)
    weight = torch.ones(h, w)
    rows = torch.arange(h, dtype=torch.float32)[:, None]
    cols = torch.arange(w, dtype=torch.float32)[None, :]
    cells, offsets, is_ground = [], [], []
    grounded = {int(i) for i in np.asarray(ground).reshape(-1)}
    for k, (x, y) in enumerate(np.asarray(joints, np.float64).reshape(-1, 2)):
        cx, cy = x / STRIDE, y / STRIDE
        c, r = int(math.floor(cx)), int(math.floor(cy))
        if not (0 <= r < h and 0 <= c < w):
            continue
        g = torch.exp(-((rows - r) ** 2 + (cols - c) ** 2) / (2 * TARGET_SIGMA ** 2))
        heat = torch.maximum(heat, g)
        cells.append((r, c))
        offsets.append((cx - c, cy - r))
        is_ground.append(k in grounded)
    for x, y in np.asarray(ignore, np.float64).reshape(-1, 2):
        d2 = (rows - y / STRIDE) ** 2 + (cols - x / STRIDE) ** 2
        weight[d2 <= 9.0] = 0.0
    return (heat, weight, torch.tensor(cells, dtype=torch.long).reshape(-1, 2),
            torch.tensor(offsets, dtype=torch.float32).reshape(-1, 2), torch.tensor(is_ground, dtype=torch.float32))


def focal_loss(logit: Tensor, heat: Tensor, weight: Tensor, alpha: float = 2.0, beta: float = 4.0) -> Tensor:
    """CenterNet's penalty-reduced focal loss, normalised by the number of pins."""
    p = torch.sigmoid(logit).clamp(1e-4, 1 - 1e-4)
    pos = (heat >= 0.999).float()
    pos_loss = -torch.log(p) * (1 - p) ** alpha * pos
    neg_loss = -torch.log(1 - p) * p ** alpha * (1 - heat) ** beta * (1 - pos)
    return ((pos_loss + neg_loss) * weight).sum() / pos.sum().clamp(min=1.0)


class LearnedJointDetector:
    """A trained :class:`PinNet` and how to decode it. ``detect(grey)`` gives pin centres
    ``(K, 2)`` in working pixels (pixel centres at ``+ 0.5``, as the HOG detector reports them)
    and their centre logits ``(K,)``, most confident first."""

    def __init__(self, net: PinNet | None = None, nms_radius: float = 20.0, threshold: float = -6.0):
        self.net = (net or PinNet()).eval()
        self.nms_radius = float(nms_radius)
        self.threshold = float(threshold)
        self.training: dict = {}

    @torch.no_grad()
    def maps(self, grey: np.ndarray) -> Tensor:
        """The network's four maps ``(4, h, w)`` on the stride-4 grid of ``grey``."""
        h, w = np.shape(grey)
        out = self.net(network_input(grey))[0]
        return out[:, : (h - 1) // STRIDE + 1, : (w - 1) // STRIDE + 1]

    def peaks(self, maps: Tensor) -> tuple[np.ndarray, np.ndarray]:
        """The suppressed peaks of :meth:`maps` above the threshold: ``(xy (K, 2), logit (K,))``."""
        rows, cols = non_maximum_suppression(maps[0], self.nms_radius / STRIDE, self.threshold)
        off = maps[1:3, rows, cols].clamp(0, 1)
        x = (cols.float() + off[0]) * STRIDE - 0.5
        y = (rows.float() + off[1]) * STRIDE - 0.5
        return torch.stack([x, y], 1).double().numpy().reshape(-1, 2), maps[0, rows, cols].double().numpy()

    def detect(self, grey: np.ndarray, mask: np.ndarray | None = None, use_context: bool | None = None,
               threshold: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The suppressed peaks of ``grey`` (those inside ``mask`` where given), as a joint
        detector gives them; ``use_context`` and ``threshold`` (the HOG detector's) do not apply."""
        xy, logit = self.peaks(self.maps(grey))
        return (xy, logit) if mask is None else filter_by_mask(xy, logit, mask)

    def logits_at(self, maps: Tensor, xy: np.ndarray) -> np.ndarray:
        """The largest centre logit of :meth:`maps` within half the suppression radius of each
        point ``(K, 2)``."""
        return _max_near(maps[0], xy, self.nms_radius / 2)

    def to_state(self) -> dict:
        return {"net": {k: v.clone() for k, v in self.net.state_dict().items()}, "width": self.net.width,
                "nms_radius": self.nms_radius, "threshold": self.threshold, "training": self.training}

    @classmethod
    def from_state(cls, state: dict) -> "LearnedJointDetector":
        net = PinNet(int(state["width"]))
        net.load_state_dict(state["net"])
        det = cls(net, state["nms_radius"], state["threshold"])
        det.training = dict(state.get("training", {}))
        return det


def _max_near(m: Tensor, xy: np.ndarray, radius: float) -> np.ndarray:
    """The largest value of the stride-4 map ``m`` within ``radius`` working pixels of each point
    (the square of cells within the radius of the point's cell, clipped to the map): one max
    pooling of the map, read at the points' cells."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    if not len(xy):
        return np.zeros(0)
    h, w = m.shape
    r = max(1, int(round(radius / STRIDE)))
    pooled = F.max_pool2d(m[None, None], 2 * r + 1, stride=1, padding=r)[0, 0]  # pads with -inf
    cells = np.rint((xy + 0.5) / STRIDE)
    cols = np.clip(cells[:, 0], 0, w - 1).astype(np.int64)
    rows = np.clip(cells[:, 1], 0, h - 1).astype(np.int64)
    return pooled[torch.from_numpy(rows), torch.from_numpy(cols)].double().numpy()


def _augment(rng: np.random.Generator, img: Tensor, pts: list[np.ndarray], crop: int):
    """A random crop of ``crop`` x ``crop`` input pixels (zero padded), flip and quarter turn;
    ``pts`` (working pixels) moved with it."""
    _, h, w = img.shape
    y0 = int(rng.integers(0, max(1, h - crop + 1)))
    x0 = int(rng.integers(0, max(1, w - crop + 1)))
    patch = img[:, y0:y0 + crop, x0:x0 + crop]
    patch = F.pad(patch, (0, crop - patch.shape[2], 0, crop - patch.shape[1]))
    size = crop / INPUT_SCALE  # working pixels across the patch
    moved = [np.asarray(p, np.float64).reshape(-1, 2) - [x0 / INPUT_SCALE, y0 / INPUT_SCALE] for p in pts]
    if rng.random() < 0.5:
        patch = patch.flip(2)
        moved = [np.column_stack([size - p[:, 0], p[:, 1]]) for p in moved]
    for _ in range(int(rng.integers(0, 4))):  # a quarter turn: (x, y) -> (y, size - x)
        patch = torch.rot90(patch, 1, (1, 2))
        moved = [np.column_stack([p[:, 1], size - p[:, 0]]) for p in moved]
    return patch, moved


def train_learned_detector(images: list[np.ndarray], labels: list, epochs: int = 10, crop: int = 192,
                           batch: int = 8, lr: float = 2e-3, width: int = 32, seed: int = 0,
                           progress: bool = False, log=None) -> LearnedJointDetector:
    """Fit a :class:`PinNet` on working-scale grey images and their labels (points in working
    pixels). ``crop``: the side of the training patches in network-input pixels (twice that in
    working pixels). ``log(step, dict)``: called with the losses of each batch."""
    from tqdm import tqdm

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = PinNet(width)
    inputs = [network_input(g)[0] for g in images]
    points = [(lab.linkage.joints, np.asarray(lab.extra_points, np.float64).reshape(-1, 2)) for lab in labels]
    grounds = [np.asarray(lab.linkage.ground, np.int64) for lab in labels]
    steps = epochs * math.ceil(len(images) / batch)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    bar = tqdm(total=steps, desc="train pin net", unit="batch", disable=not progress)
    t0, step, history = time.perf_counter(), 0, []
    net.train()
    for _ in range(epochs):
        order = rng.permutation(len(images))
        for start in range(0, len(order), batch):
            idx = order[start:start + batch]
            xs, tg = [], []
            for i in idx:
                patch, (joints, extra) = _augment(rng, inputs[i], list(points[i]), crop)
                xs.append(patch)
                tg.append(targets((crop // 2, crop // 2), joints, grounds[i], extra))
            out = net(torch.stack(xs))
            heat_loss = sum(focal_loss(out[b, 0], t[0], t[1]) for b, t in enumerate(tg)) / len(tg)
            off_loss, ground_loss, n = out.new_zeros(()), out.new_zeros(()), 0
            for b, (_, _, cells, offsets, is_ground) in enumerate(tg):
                if len(cells):
                    at = out[b, :, cells[:, 0], cells[:, 1]]
                    off_loss = off_loss + F.l1_loss(at[1:3].T, offsets, reduction="sum")
                    ground_loss = ground_loss + F.binary_cross_entropy_with_logits(at[3], is_ground, reduction="sum")
                    n += len(cells)
            loss = heat_loss + (off_loss + ground_loss) / max(n, 1)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            record = {"loss": loss.item(), "heat": heat_loss.item(), "offset": off_loss.item() / max(n, 1),
                      "ground": ground_loss.item() / max(n, 1)}
            history.append(record["loss"])
            if log is not None:
                log(step, record)
            bar.update(1)
            bar.set_postfix(loss=f"{np.mean(history[-20:]):.3f}", refresh=False)
    bar.close()
    det = LearnedJointDetector(net.eval())
    det.training = {"images": len(images), "epochs": epochs, "steps": steps, "seconds": time.perf_counter() - t0,
                    "final_loss": float(np.mean(history[-20:])) if history else None}
    return det


class FusedJointDetector:
    """g1 fused: the HOG detector's candidates and the network's, merged, each scored by
    ``hog_weight * HOG confidence + net_weight * network logit + bias`` (a logistic fitted on the
    training images, :func:`fit_fusion`: the log-odds that the candidate is a true joint).

    A network peak within the suppression radius of a HOG candidate is that candidate; the others
    join with the HOG confidence of a window centred on them. Where the network's peak is off a
    HOG candidate, the candidate reads the largest logit within half the radius. ``floor``: a
    candidate the HOG detector did not propose joins only with a fused score above it (so the
    network adds the pins it is sure of, not a cloud of weak ones).

    ``weights`` of four: ``(hog, net, bias, ends)``, the last on the number of the drawing's
    straight strokes that end at the candidate (:func:`~linknet.vision.junctions.stroke_ends`,
    at most :data:`MAX_STROKE_ENDS`): pins are where bars end, whatever the glyph."""

    def __init__(self, hog, net: LearnedJointDetector, weights=(1.0, 1.0, 0.0), floor: float = FUSION_FLOOR):
        self.hog, self.net = hog, net
        self.weights = tuple(float(w) for w in weights)
        self.floor = float(floor)
        self.training: dict = {}

    @property
    def has_context(self) -> bool:
        return self.hog.has_context

    @property
    def training_stats(self) -> dict:
        return getattr(self.hog, "training_stats", {})

    def parts(self, grey: np.ndarray, mask: np.ndarray | None = None, use_context: bool | None = None,
              threshold: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The merged candidates before scoring: ``xy (K, 2)``, HOG confidence ``(K,)``, network
        logit ``(K,)`` and whether the HOG detector proposed each ``(K,)``."""
        votes = self.hog.votes(grey)
        hxy, hconf = self.hog.detect(grey, mask, use_context, threshold, votes=votes)
        maps = self.net.maps(grey)
        nxy, _ = self.net.peaks(maps)
        if mask is not None:  # as the HOG detector's proposals are
            nxy, _ = filter_by_mask(nxy, np.zeros(len(nxy)), mask)
        if len(hxy) and len(nxy):
            nxy = nxy[np.linalg.norm(nxy[:, None] - hxy[None], axis=2).min(1) > self.net.nms_radius]
        xy = np.concatenate([np.asarray(hxy, np.float64).reshape(-1, 2), nxy])
        hog = np.concatenate([hconf, self.hog.confidence_at(votes, nxy, use_context)])
        proposed = np.arange(len(xy)) < len(hxy)
        return xy, hog, self.net.logits_at(maps, xy), proposed

    @property
    def uses_strokes(self) -> bool:
        """Whether the fusion weighs the strokes ending at a candidate (a fourth weight)."""
        return len(self.weights) == 4

    def score(self, hog: np.ndarray, net: np.ndarray, ends: np.ndarray | None = None) -> np.ndarray:
        """The fused log-odds; ``ends``: :func:`stroke_ends` of the candidates (needed where
        :attr:`uses_strokes`)."""
        a, b, c = self.weights[:3]
        out = a * np.asarray(hog) + b * np.asarray(net) + c
        if self.uses_strokes:
            out = out + self.weights[3] * np.asarray(ends, np.float64)
        return out

    @torch.no_grad()
    def detect(self, grey: np.ndarray, mask: np.ndarray | None = None, use_context: bool | None = None,
               threshold: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`linknet.vision.joints.JointDetector.detect`: ``(xy (K, 2), fused log-odds
        (K,))``, most confident first."""
        xy, hog, net, proposed = self.parts(grey, mask, use_context, threshold)
        conf = self.score(hog, net, stroke_ends(grey, xy) if self.uses_strokes else None)
        keep = proposed | (conf > self.floor)
        xy, conf = xy[keep], conf[keep]
        order = np.argsort(-conf, kind="stable")
        return xy[order], conf[order]

    def to_state(self) -> dict:
        return {"net": self.net.to_state(), "weights": list(self.weights), "floor": self.floor,
                "training": self.training}

    @classmethod
    def from_state(cls, hog, state: dict) -> "FusedJointDetector":
        det = cls(hog, LearnedJointDetector.from_state(state["net"]), state["weights"], state["floor"])
        det.training = dict(state.get("training", {}))
        return det


def stroke_ends(grey: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """How many of the drawing's straight strokes end at each candidate ``xy (K, 2)``, at most
    :data:`MAX_STROKE_ENDS` (:func:`linknet.vision.junctions.stroke_ends`): the fusion's fourth part."""
    return np.minimum(junctions.stroke_ends(grey, xy), MAX_STROKE_ENDS).astype(np.float64)


def fit_fusion(hog, net: LearnedJointDetector, images: list[np.ndarray], labels: list, parts,
               match_fraction: float, progress: bool = False, strokes: bool = False) -> tuple[tuple[float, ...], dict]:
    """The fusion's logistic ``(hog_weight, net_weight, bias)`` on the merged candidates of
    labelled working-scale images (a candidate is true where it matches a true joint within the
    match radius; those by a tracer point are left out), and what the fit measured. ``hog``: the
    HOG detector, or one per image (each image's out-of-fold detector).
    ``parts(fused, grey)``: :meth:`FusedJointDetector.parts` as the caller's stages call it.
    ``strokes``: also weigh the strokes ending at each candidate (:func:`stroke_ends`; the
    weights are then ``(hog, net, bias, ends)``)."""
    from tqdm import tqdm

    from linknet.evaluation.metrics import match_joints, match_radius
    from linknet.vision.joints import fit_logistic

    hogs = hog if isinstance(hog, (list, tuple)) else [hog] * len(images)
    feats, truth = [], []
    for grey, lab, det in tqdm(list(zip(images, labels, hogs)), desc="fit fusion", unit="image",
                               disable=not progress):
        xy, h, n, _ = parts(FusedJointDetector(det, net), grey)
        m = match_joints(xy, h + n, lab.linkage.joints, match_radius(*grey.shape[::-1], match_fraction),
                         np.asarray(lab.extra_points, np.float64).reshape(-1, 2))
        keep = np.asarray(m.scored, bool)
        cols = [h, n] + ([stroke_ends(grey, xy)] if strokes else [])
        feats.append(np.column_stack(cols)[keep])
        truth.append(np.asarray(m.is_tp, bool)[keep])
    x = torch.as_tensor(np.concatenate(feats))
    y = torch.as_tensor(np.concatenate(truth), dtype=x.dtype)
    w, b = fit_logistic(x, y, l2=1e-3)
    weights = (float(w[0]), float(w[1]), float(b)) + ((float(w[2]),) if strokes else ())
    return weights, {"candidates": int(len(y)), "true": int(y.sum())}
