"""Joint detector g1 (section 5.1): linear SVMs over HOG windows, run as one convolution.

Detection. The image is padded with white (the paper's drawings lie on white paper), its
orientation votes are computed once, and the root classifier's weights slide over the dense HOG
block map as a single dilated convolution: the heat map of signed distances to the hyperplane for
the 64 x 64 window at every ``stride``-th pixel, bilinearly interpolated to every pixel. Pixels
with a positive distance that are the maximum of their neighbourhood survive non-maximum
suppression as joint candidates. For the CSVM of section 5.1.1 the root classifier proposes and
two context classifiers (windows 2x and 3x larger, cells scaled alike so each window still has
1764 features) score only those proposals; the confidence is a weighted sum of the three
distances, with weights fitted by logistic regression on proposals of held-out training images.

Window convention: the heat map value at pixel (x, y) belongs to the window covering pixels
x - w/2 .. x + w/2 - 1 (and the same in y); its centre is (x - 0.5, y - 0.5), the position
reported for a detection there.

Training (Figure 3): positive windows at labelled joints and their five reflections/rotations,
random negatives whose centres lie farther than ``negative_distance`` from every joint and extra
point, a soft-margin linear SVM (squared hinge + L2, full-batch L-BFGS), then rounds of hard
negatives mined from the training images and retraining.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import weakref
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import torch
import torch.nn.functional as F
from skimage.transform import rescale
from torch import Tensor, nn
from tqdm import tqdm

from linknet.errors import LinknetError
from linknet.registry import Registry
from linknet.vision.features import (
    blocks_from_cells,
    blocks_from_votes,
    descriptor_length,
    orientation_votes,
    window_blocks,
)

if TYPE_CHECKING:  # the config imports this module's registry; it is read only in linknet.pipeline
    from linknet.config import FeatureConfig, JointConfig


@dataclass(frozen=True)
class JointMethod:
    """A joint detector of section 5.1, as ``joints.method`` names it.

    ``label`` is its name in Tables 3 and 6; ``use_context``: context classifiers (windows
    ``context_scales`` times larger) re-score the root classifier's proposals (the CSVM).
    """

    name: str
    label: str
    use_context: bool

    def variant(self, foreground: bool) -> "JointVariant":
        """This detector as a joint method of Table 1, with or without the foreground filter."""
        return JointVariant(self.label + ("+FG" if foreground else ""), self.use_context, foreground)


#: The joint detectors, by config name (``joints.method``).
JOINT_METHODS: Registry[JointMethod] = Registry("joint detection method")
JOINT_METHODS.register("svm", JointMethod("svm", "SVM", use_context=False))
JOINT_METHODS.register("csvm", JointMethod("csvm", "CSVM", use_context=True))


@dataclass(frozen=True)
class JointVariant:
    """A joint method of Table 1: a detector's classifiers (``use_context``: with the context
    ones, else the root alone) with or without the foreground filter h1."""

    label: str
    use_context: bool
    foreground: bool


def joint_variants() -> tuple[JointVariant, ...]:
    """Table 1's joint methods in the order of Tables 3 and 6: each detector, then each with h1
    (``SVM``, ``CSVM``, ``SVM+FG``, ``CSVM+FG``). One detector with context classifiers serves
    them all: without them it is its root classifier, the plain SVM."""
    return tuple(m.variant(fg) for fg in (False, True) for m in JOINT_METHODS.values())


# The eight windows of Figure 3(b): the original and its five transforms.
AUGMENTATIONS = ("identity", "flip_horizontal", "flip_vertical", "rotate_90", "rotate_180", "rotate_270")


@dataclass(frozen=True)
class WindowGeometry:
    """One classifier's window: side ``window`` px, cells of ``cell`` px (same feature count)."""

    window: int
    cell: int

    @property
    def half(self) -> int:
        return self.window // 2


def _as_grey(grey: np.ndarray) -> np.ndarray:
    grey = np.asarray(grey)
    if grey.ndim != 2:
        raise ValueError(f"expected a grey (H, W) image, got shape {grey.shape}")
    return grey.astype(np.float32, copy=False)


def augment(patches: Tensor, transform: str) -> Tensor:
    """Reflect or rotate square patches about their centre (Figure 3(b)).

    Shape:
        (N, C, S, S) -> (N, C, S, S)
    """
    if transform == "identity":
        return patches
    if transform == "flip_horizontal":
        return torch.flip(patches, dims=(-1,))
    if transform == "flip_vertical":
        return torch.flip(patches, dims=(-2,))
    turns = {"rotate_90": 1, "rotate_180": 2, "rotate_270": 3}.get(transform)
    if turns is None:
        raise ValueError(f"unknown augmentation {transform!r}; known: {', '.join(AUGMENTATIONS)}")
    return torch.rot90(patches, turns, dims=(-2, -1))


def fit_linear_svm(x: Tensor, y: Tensor, c: float, iterations: int, init: tuple[Tensor, Tensor] | None = None
                   ) -> tuple[Tensor, Tensor, list[float]]:
    """Soft-margin linear SVM: minimise 0.5 |w|^2 + C sum_i max(0, 1 - y_i (w . x_i + b))^2.

    The squared hinge (liblinear's L2-loss SVM) is smooth, so full-batch L-BFGS converges in a few
    dozen iterations; the bias is not regularised.

    Args:
        x: features. y: labels in {-1, +1}. c: the soft-margin constant C.
        iterations: L-BFGS iterations (each one full pass over the data: an epoch).
        init: (w, b) to start from (warm start after adding hard negatives).

    Returns:
        (w, b, losses): weights ``(D,)``, bias ``()``, the objective after every evaluation.

    Shape:
        x (N, D), y (N,)
    """
    w = (init[0].clone() if init is not None else torch.zeros(x.shape[1], dtype=x.dtype)).requires_grad_(True)
    b = (init[1].clone() if init is not None else torch.zeros((), dtype=x.dtype)).requires_grad_(True)
    optimizer = torch.optim.LBFGS([w, b], lr=1.0, max_iter=iterations, history_size=20,
                                  tolerance_grad=1e-6, tolerance_change=1e-9, line_search_fn="strong_wolfe")
    losses: list[float] = []

    def closure():
        optimizer.zero_grad()
        margin = torch.clamp(1 - y * (x @ w + b), min=0)
        loss = 0.5 * (w * w).sum() + c * (margin * margin).sum()
        loss.backward()
        losses.append(float(loss.detach()))
        return loss

    optimizer.step(closure)
    return w.detach(), b.detach(), losses


def fit_logistic(x: Tensor, y: Tensor, l2: float = 1e-3, iterations: int = 100) -> tuple[Tensor, Tensor]:
    """L2-regularised logistic regression (the CSVM's weights on the three distances).

    Shape:
        x (N, D), y (N,) in {0, 1} -> weights (D,), bias ()
    """
    w = torch.zeros(x.shape[1], dtype=x.dtype, requires_grad=True)
    b = torch.zeros((), dtype=x.dtype, requires_grad=True)
    optimizer = torch.optim.LBFGS([w, b], lr=1.0, max_iter=iterations, line_search_fn="strong_wolfe")

    def closure():
        optimizer.zero_grad()
        loss = F.binary_cross_entropy_with_logits(x @ w + b, y) + l2 * (w * w).sum()
        loss.backward()
        return loss

    optimizer.step(closure)
    return w.detach(), b.detach()


def non_maximum_suppression(heat: Tensor, radius: float, threshold: float = 0.0) -> tuple[Tensor, Tensor]:
    """Local maxima of a heat map above ``threshold``, at least ``radius`` px apart.

    Stage 1 keeps pixels that equal the maximum of their (2r + 1) square neighbourhood (two
    separable max-pools, so the cost does not depend on how many pixels pass). Stage 2 is the
    greedy suppression of Felzenszwalb et al. over those few peaks, strongest first, which also
    settles plateaus where several pixels tie.

    Returns:
        (rows, cols) of the kept maxima, strongest first.

    Shape:
        heat (H, W) -> (K,), (K,)
    """
    r = max(int(math.floor(radius)), 0)
    # Blank paper gives every window the same distance; a tiny, fixed ramp (far below float32
    # resolution of real differences) makes each plateau yield one peak instead of thousands.
    height, width = heat.shape
    ramp = torch.arange(height * width, dtype=torch.float64).reshape(height, width) / (height * width)
    h = (heat.to(torch.float64) + 1e-9 * ramp)[None, None]
    pooled = F.max_pool2d(h, (1, 2 * r + 1), stride=1, padding=(0, r))
    pooled = F.max_pool2d(pooled, (2 * r + 1, 1), stride=1, padding=(r, 0))
    peaks = (h >= pooled) & (heat > threshold)[None, None]
    rows, cols = torch.nonzero(peaks[0, 0], as_tuple=True)
    if len(rows) == 0:
        return rows, cols
    order = torch.argsort(heat[rows, cols], descending=True, stable=True)
    rows, cols = rows[order], cols[order]
    xy = torch.stack([cols, rows], 1).to(torch.float32)
    close = torch.cdist(xy, xy) < radius
    keep = torch.ones(len(rows), dtype=torch.bool)
    for i in range(len(rows)):  # over the few peaks, not over windows
        if keep[i]:
            later = close[i].clone()
            later[: i + 1] = False
            keep &= ~later
    return rows[keep], cols[keep]


#: the running row sums of the last few votes tensors (:func:`row_sums`): ``(weakref, sums)``
_ROW_SUMS: list = []
_ROW_SUMS_KEPT = 4
#: whether :meth:`JointDetector.descriptors_at` pools each window from its slice (see
#: :func:`window_pooling`)
_WINDOW_POOLING = contextvars.ContextVar("window_pooling", default=False)


def row_sums(votes: Tensor) -> Tensor:
    """The running sums of ``votes`` ``(1, bins, H', W')`` along each row, channels last:
    ``(H', W', bins)``, so that ``sums[y, b] - sums[y, a]`` is the sum of row ``y`` over columns
    ``a + 1 .. b``. Memoised for the last few votes tensors (the same image's votes serve every
    level and every call of :meth:`JointDetector.descriptors_at`)."""
    for ref, sums in list(_ROW_SUMS):
        if ref() is votes:
            return sums
    sums = votes[0].permute(1, 2, 0).cumsum(1)  # contiguous, channels last
    _ROW_SUMS[:] = [(weakref.ref(votes), sums)] + [e for e in _ROW_SUMS if e[0]() is not None][:_ROW_SUMS_KEPT - 1]
    return sums


@contextlib.contextmanager
def window_pooling():
    """Within this context :meth:`JointDetector.descriptors_at` pools each window's cells from
    its own slice of the votes (one pooling call a window: the sums the dense HOG map makes, to
    the bit); outside it, from the votes' running row sums (:func:`row_sums`; every window in
    one gather, 2-5x faster an image, descriptors within about 1e-5). Training runs within it,
    so that ``train.py`` reproduces the shipped checkpoints to the bit; recognition outside."""
    token = _WINDOW_POOLING.set(True)
    try:
        yield
    finally:
        _WINDOW_POOLING.reset(token)


class JointDetector(nn.Module):
    """The joint detector g1: a root SVM, and for ``method="csvm"`` two context SVMs.

    Args:
        method: "svm" (root only) or "csvm" (root proposes, context classifiers re-score).
        window, cell, block, bins: the root classifier's HOG settings (64, 8, 2, 9).
        stride: heat map grid spacing in px (divides ``cell``); values in between are bilinear.
        interpolate: linear orientation interpolation in the HOG votes.
        context_scales: window (and cell) sizes of the context classifiers relative to the root.
        nms_radius: minimum distance in px between two detections.

    Buffers ``weight (1 + S, D)`` / ``bias (1 + S,)`` hold the root and context hyperplanes;
    ``combination (1 + S,)`` / ``combination_bias ()`` the CSVM's fitted weights of the distances.
    """

    def __init__(self, method: str = "svm", window: int = 64, cell: int = 8, block: int = 2, bins: int = 9,
                 stride: int = 2, interpolate: bool = True, context_scales: tuple[float, ...] = (2.0, 3.0),
                 nms_radius: float = 20.0):
        super().__init__()
        if method not in JOINT_METHODS:
            raise ValueError(f"method must be one of {', '.join(map(repr, JOINT_METHODS))}, got {method!r}")
        if cell % stride:
            raise ValueError(f"stride {stride} must divide the cell size {cell}")
        self.method, self.block, self.bins, self.stride = method, block, bins, stride
        self.interpolate, self.nms_radius = interpolate, float(nms_radius)
        self.has_context = JOINT_METHODS[method].use_context
        self.context_scales = tuple(float(s) for s in context_scales) if self.has_context else ()
        self.geometries = [WindowGeometry(window, cell)] + [
            WindowGeometry(int(round(window * s)), int(round(cell * s))) for s in self.context_scales]
        for g in self.geometries:
            if g.window % g.cell or g.window % 2:
                raise ValueError(f"a {g.window} px window does not hold whole {g.cell} px cells")
        self.dim = descriptor_length(cell, block, bins, window)
        n = len(self.geometries)
        self.register_buffer("weight", torch.zeros(n, self.dim))
        self.register_buffer("bias", torch.zeros(n))
        combination = torch.zeros(n)
        combination[0] = 1.0
        self.register_buffer("combination", combination)
        self.register_buffer("combination_bias", torch.zeros(()))
        self.training_stats: dict = {}
        # Padding of the image: half the largest window plus one pixel of gradient context.
        self.pad = max(g.half for g in self.geometries) + 1

    # ------------------------------------------------------------------ features

    def padded(self, grey: np.ndarray) -> Tensor:
        """The image padded with white by ``self.pad`` px on every side. Shape: (1, 1, H + 2p, W + 2p)."""
        image = torch.from_numpy(np.ascontiguousarray(_as_grey(grey)))[None, None]
        return F.pad(image, (self.pad,) * 4, value=1.0)

    def votes(self, grey: np.ndarray) -> Tensor:
        """Orientation votes of the white-padded image, computed on the image alone.

        White paper has no gradient, so the votes of the padding are exactly zero: the image is
        padded by one white pixel (the gradient context of its border pixels), voted, and the
        votes are zero-padded. The result equals voting the whole padded image.

        Shape:
            grey (H, W) -> (1, bins, H + 2 pad + stride, W + 2 pad + stride)
        """
        image = torch.from_numpy(np.ascontiguousarray(_as_grey(grey)))[None, None]
        votes = orientation_votes(F.pad(image, (1, 1, 1, 1), value=1.0), self.bins, self.interpolate)
        # ``stride`` more on the right and bottom: the last heat-map grid node may lie past the
        # image's last pixel.
        p = self.pad - 1
        return F.pad(votes, (p, p + self.stride, p, p + self.stride), value=0.0)

    def descriptors_at(self, votes: Tensor, centres: Tensor, level: int = 0) -> Tensor:
        """Descriptors of the windows of classifier ``level`` at given pixels, from dense votes.

        Args:
            votes: from :meth:`votes` of the padded image.
            centres: integer pixel (x, y) of each window in the unpadded image.
            level: 0 for the root, 1.. for the context classifiers.

        Shape:
            votes (1, bins, H', W'), centres (N, 2) -> (N, D)
        """
        g = self.geometries[level]
        if len(centres) == 0:
            return torch.zeros(0, self.dim)
        if _WINDOW_POOLING.get():
            tops = (centres[:, 1] + self.pad - g.half).tolist()
            lefts = (centres[:, 0] + self.pad - g.half).tolist()
            cells = torch.cat([F.avg_pool2d(votes[:, :, t:t + g.window, s:s + g.window], g.cell)
                               for t, s in zip(tops, lefts)])
            return blocks_from_cells(cells, self.block).permute(0, 2, 3, 1).reshape(len(centres), -1)
        # Each cell's sum is a difference of the votes' running sums along its pixel rows, then
        # a sum over its rows: every window gathered at once from the row sums (computed once
        # per votes tensor), rather than one pooling call per window.
        sums = row_sums(votes)  # (H', W', bins)
        n, across, width = len(centres), g.window // g.cell, sums.shape[1]
        rows = (centres[:, 1] + self.pad - g.half)[:, None] + torch.arange(g.window)
        # the column before each cell's first (windows start at column 1 or later: self.pad)
        cols = (centres[:, 0] + self.pad - g.half - 1)[:, None] + torch.arange(across + 1) * g.cell
        flat = (rows[:, :, None] * width + cols[:, None, :]).reshape(-1)
        edges = sums.view(-1, sums.shape[2]).index_select(0, flat).view(n, g.window, across + 1, -1)
        cells = (edges[:, :, 1:] - edges[:, :, :-1]).view(n, across, g.cell, across, -1).sum(2)
        blocks = blocks_from_cells(cells.permute(0, 3, 1, 2) / (g.cell * g.cell), self.block)
        return blocks.permute(0, 2, 3, 1).reshape(n, -1)

    def augmented_descriptors(self, padded: Tensor, centres: Tensor, level: int = 0,
                              transforms: tuple[str, ...] = AUGMENTATIONS) -> Tensor:
        """Descriptors of reflected / rotated windows at given pixels, from image crops.

        Each crop carries one pixel of margin so that its gradients equal the image's; the crop
        is transformed about its centre (which is the window centre), then described.

        Shape:
            padded (1, 1, H', W'), centres (N, 2) -> (N * len(transforms), D), transform-major
        """
        g = self.geometries[level]
        if len(centres) == 0:
            return torch.zeros(0, self.dim)
        offsets = torch.arange(-g.half - 1, g.half + 1)
        rows = (centres[:, 1, None] + self.pad + offsets)[:, :, None]
        cols = (centres[:, 0, None] + self.pad + offsets)[:, None, :]
        crops = padded[0, 0][rows, cols][:, None]  # (N, 1, w + 2, w + 2)
        out = []
        for t in transforms:
            votes = orientation_votes(augment(crops, t), self.bins, self.interpolate)[:, :, 1:-1, 1:-1]
            blocks = blocks_from_votes(votes, g.cell, self.block)
            out.append(blocks.permute(0, 2, 3, 1).reshape(len(centres), -1))
        return torch.cat(out)

    # ------------------------------------------------------------------ detection

    def root_filter(self) -> Tensor:
        """The root weights as a convolution kernel. Shape: (1, C, nb, nb), C = block^2 bins."""
        g = self.geometries[0]
        nb = window_blocks(g.cell, self.block, g.window)
        return self.weight[0].reshape(nb, nb, -1).permute(2, 0, 1)[None]

    def coarse_heatmap(self, votes: Tensor, height: int, width: int) -> Tensor:
        """Root distances of the windows at pixels (i * stride, j * stride): one convolution.

        The convolution of the (1, C, nb, nb) root filter, dilated by cell / stride, over the
        block map is computed in its factored form: one 1 x 1 convolution (a single GEMM over all
        block positions, C -> nb * nb tap responses), then the nb * nb tap maps shifted into
        place and summed. It is the same sum of products, about 7x faster on a CPU than
        ``F.conv2d`` with dilation (tested against it in tests/test_joints.py).

        Shape:
            votes (1, bins, H', W') -> (ceil((H-1)/s) + 1, ceil((W-1)/s) + 1)
        """
        g, s = self.geometries[0], self.stride
        n_rows = -(-(height - 1) // s) + 1
        n_cols = -(-(width - 1) // s) + 1
        top = self.pad - g.half
        region = votes[:, :, top:top + (n_rows - 1) * s + g.window, top:top + (n_cols - 1) * s + g.window]
        blocks = blocks_from_votes(region, g.cell, self.block, s)[0].permute(1, 2, 0)  # (Hb, Wb, C)
        nb = window_blocks(g.cell, self.block, g.window)
        k = g.cell // s
        hb, wb, c = blocks.shape
        taps = (self.weight[0].reshape(nb * nb, c) @ blocks.reshape(hb * wb, c).T).reshape(nb * nb, hb, wb)
        heat = torch.full((n_rows, n_cols), float(self.bias[0]), dtype=taps.dtype)
        for m in range(nb):  # over the 49 kernel taps, not over windows
            for n in range(nb):
                heat += taps[m * nb + n, m * k:m * k + n_rows, n * k:n * k + n_cols]
        return heat

    def heatmap_from_votes(self, votes: Tensor, height: int, width: int) -> Tensor:
        coarse = self.coarse_heatmap(votes, height, width)
        if self.stride == 1:
            return coarse[:height, :width]
        size = ((coarse.shape[0] - 1) * self.stride + 1, (coarse.shape[1] - 1) * self.stride + 1)
        fine = F.interpolate(coarse[None, None], size=size, mode="bilinear", align_corners=True)
        return fine[0, 0, :height, :width]

    def peaks(self, votes: Tensor, height: int, width: int, threshold: float = 0.0
              ) -> tuple[Tensor, Tensor, Tensor]:
        """Non-maximum-suppressed root responses above ``threshold``: (rows, cols, distances).

        A bilinear interpolant takes its maxima at grid nodes, so suppressing on the coarse
        grid (radius in grid steps) finds the same peaks as on the full heat map, 16x cheaper
        at stride 4.

        Shape:
            votes (1, bins, H', W') -> (K,) pixel rows, (K,) pixel columns, (K,) distances
        """
        s = self.stride
        coarse = self.coarse_heatmap(votes, height, width)[: (height - 1) // s + 1, : (width - 1) // s + 1]
        rows, cols = non_maximum_suppression(coarse, self.nms_radius / s, threshold)
        return rows * s, cols * s, coarse[rows, cols]

    @torch.no_grad()
    def heatmap(self, grey: np.ndarray) -> np.ndarray:
        """Signed distance of the root classifier for the window at every pixel (Figure 4(b)).

        Shape:
            grey (H, W) -> (H, W) float32
        """
        grey = _as_grey(grey)
        return self.heatmap_from_votes(self.votes(grey), *grey.shape).numpy()

    @torch.no_grad()
    def distances(self, grey: np.ndarray, centres: np.ndarray) -> np.ndarray:
        """Signed distances of every classifier (root first) for windows at given pixels.

        Shape:
            centres (N, 2) integer pixel (x, y) -> (N, 1 + S)
        """
        votes = self.votes(grey)
        c = torch.as_tensor(np.asarray(centres), dtype=torch.long).reshape(-1, 2)
        return torch.stack([self.descriptors_at(votes, c, k) @ self.weight[k] + self.bias[k]
                            for k in range(len(self.geometries))], 1).numpy()

    def _use_context(self, use_context: bool | None) -> bool:
        if use_context is None:
            return self.has_context
        if use_context and not self.has_context:
            raise LinknetError(f"this joint detector has no context classifiers (method {self.method!r})",
                               "joints.method")
        return bool(use_context)

    def _combined(self, votes: Tensor, centres: Tensor, root: Tensor) -> Tensor:
        """The CSVM's fitted combination of the root distance ``root`` and the context
        classifiers' distances at ``centres`` ``(K, 2)``."""
        d = torch.stack([root] + [self.descriptors_at(votes, centres, k) @ self.weight[k] + self.bias[k]
                                  for k in range(1, len(self.geometries))], 1)
        return d @ self.combination + self.combination_bias

    @torch.no_grad()
    def confidence_at(self, votes: Tensor, xy: np.ndarray, use_context: bool | None = None) -> np.ndarray:
        """The confidence :meth:`detect` would report for windows centred at ``xy`` ``(K, 2)``
        (pixel centres at ``+ 0.5``, as it reports them), from the image's :meth:`votes`."""
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        if not len(xy):
            return np.zeros(0)
        h, w = votes.shape[-2] - 2 * self.pad - self.stride, votes.shape[-1] - 2 * self.pad - self.stride
        centres = torch.as_tensor(np.clip(np.round(xy + 0.5), 0, [w - 1, h - 1]), dtype=torch.long)
        root = self.descriptors_at(votes, centres, 0) @ self.weight[0] + self.bias[0]
        conf = self._combined(votes, centres, root) if self._use_context(use_context) else root
        return conf.to(torch.float64).numpy()

    @torch.no_grad()
    def detect(self, grey: np.ndarray, mask: np.ndarray | None = None, use_context: bool | None = None,
               threshold: float = 0.0, votes: Tensor | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Joint candidates of one image.

        Args:
            grey: grey image in [0, 1], 0 = ink.
            mask: optional foreground mask (h1); candidates outside are dropped before the
                context classifiers run.
            use_context: re-score with the context classifiers; None: when ``method="csvm"``.
                False on a CSVM gives its root classifier alone (the plain SVM).
            threshold: root distance above which peaks are proposed (the paper: 0).
            votes: the image's :meth:`votes`, where the caller has them.

        Returns:
            (xy, confidence): window centres ``(K, 2)`` in pixels and confidences ``(K,)``,
            most confident first. Root-only confidence is the signed distance; with context it
            is the fitted weighted sum of the three distances (a logit: > 0 means more likely
            a joint than not).
        """
        grey = _as_grey(grey)
        use_context = self._use_context(use_context)
        height, width = grey.shape
        votes = self.votes(grey) if votes is None else votes
        rows, cols, confidence = self.peaks(votes, height, width, threshold=threshold)
        if mask is not None:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != grey.shape:
                raise ValueError(f"mask shape {mask.shape} differs from the image's {grey.shape}")
            inside = torch.from_numpy(mask[rows.numpy(), cols.numpy()])
            rows, cols, confidence = rows[inside], cols[inside], confidence[inside]
        if use_context and len(rows):
            confidence = self._combined(votes, torch.stack([cols, rows], 1), confidence)
            order = torch.argsort(confidence, descending=True, stable=True)
            rows, cols, confidence = rows[order], cols[order], confidence[order]
        xy = torch.stack([cols, rows], 1).to(torch.float64) - 0.5
        return xy.numpy().reshape(-1, 2), confidence.to(torch.float64).numpy()

    # ------------------------------------------------------------------ state

    def config_dict(self) -> dict:
        g = self.geometries[0]
        return {"method": self.method, "window": g.window, "cell": g.cell, "block": self.block,
                "bins": self.bins, "stride": self.stride, "interpolate": self.interpolate,
                "context_scales": list(self.context_scales), "nms_radius": self.nms_radius}

    def to_state(self) -> dict:
        """Plain tensors and a config dict (saved inside the pipeline checkpoint)."""
        return {"config": self.config_dict(),
                "tensors": {k: v.detach().clone() for k, v in self.state_dict().items()}}

    @classmethod
    def from_state(cls, state: dict) -> "JointDetector":
        try:
            config, tensors = dict(state["config"]), state["tensors"]
            config["context_scales"] = tuple(config["context_scales"])
            detector = cls(**config)
            detector.load_state_dict(tensors)
        except (KeyError, TypeError, RuntimeError, ValueError) as e:
            raise LinknetError(f"joint detector state does not match the code ({e})", "checkpoint") from None
        return detector


def build_joint_detector(joint_config: JointConfig, feature_config: FeatureConfig) -> JointDetector:
    """An untrained detector with the settings of the config."""
    return JointDetector(
        method=joint_config.method, window=feature_config.window, cell=feature_config.cell,
        block=feature_config.block, bins=feature_config.bins, stride=feature_config.stride,
        interpolate=feature_config.interpolate, context_scales=joint_config.context_scales,
        nms_radius=joint_config.nms_radius)


# ---------------------------------------------------------------------- training


def _scale(label) -> float:
    """Pixel distances in the config are for 800 x 600; scale them with the image diagonal."""
    return math.hypot(label.width, label.height) / 1000.0


def _window_pixels(points: np.ndarray) -> np.ndarray:
    """The heat-map pixel whose window is centred nearest each point (see the module docstring)."""
    return np.floor(np.asarray(points, dtype=np.float64).reshape(-1, 2) + 1.0).astype(np.int64)


def _far_from(candidates: np.ndarray, points: np.ndarray, distance: float) -> np.ndarray:
    if len(points) == 0 or len(candidates) == 0:
        return np.ones(len(candidates), dtype=bool)
    d = np.linalg.norm(candidates[:, None, :].astype(np.float64) - points[None, :, :], axis=2)
    return d.min(axis=1) > distance


def _avoid(label) -> np.ndarray:
    """Points no negative may sit on: the joints and the pin-like extra points.

    Extra points (tracer points, feet) look exactly like pins, but are not joints; the metrics
    ignore detections there, so training neither rewards nor punishes them: they are excluded
    from the negatives and are not positives.
    """
    return np.concatenate([np.asarray(label.joints, float).reshape(-1, 2),
                           np.asarray(label.extra_points, float).reshape(-1, 2)])


def _clip_centres(centres: np.ndarray, width: int, height: int) -> np.ndarray:
    return np.stack([np.clip(centres[:, 0], 0, width - 1), np.clip(centres[:, 1], 0, height - 1)], 1)


def rescaled_copies(images: list[np.ndarray], labels: list, scales: tuple[float, ...],
                    kinds: tuple[str, ...] = ()) -> tuple[list[np.ndarray], list, list[int]]:
    """Every training image and its label at every scale (1: the image itself), and the index of
    the original of each copy, originals' copies in order; with ``kinds``, only the images whose
    label is of one of those kinds are rescaled (the others join once, as they are).

    A drawing's pins and bars come in every size; the HOG window does not. Copies drawn larger
    and smaller (bilinear, anti-aliased when shrinking) teach the classifiers pins of sizes no
    training family draws.
    """
    out_images, out_labels, origin = [], [], []
    for k, (grey, label) in enumerate(zip(images, labels)):
        for f in (scales if not kinds or label.kind in kinds else (1.0,)):
            if f == 1.0:
                out_images.append(grey)
                out_labels.append(label)
            else:
                copy = rescale(np.asarray(grey, np.float32), f, order=1, anti_aliasing=f < 1).astype(np.float32)
                h, w = copy.shape
                fx, fy = w / grey.shape[1], h / grey.shape[0]
                out_images.append(copy)
                out_labels.append(replace(
                    label, width=w, height=h, linkage=label.linkage.transformed(np.array([[fx, 0, 0], [0, fy, 0]])),
                    extra_points=np.asarray(label.extra_points, float).reshape(-1, 2) * [fx, fy]))
            origin.append(k)
    return out_images, out_labels, origin


class _ImageData:
    """Training windows of one image, as descriptors per classifier level."""

    def __init__(self):
        self.positives: list[Tensor] = []
        self.negatives: list[list[Tensor]] = []


class _JointTraining:
    """The stages of :func:`train_joint_detector` over one training set.

    Holds the detector being fitted, the (rescaled) training images, their windows per image and
    the statistics; ``rng`` is drawn from in a fixed order (the held-out split, then the random
    negatives image by image).
    """

    def __init__(self, detector: JointDetector, images: list[np.ndarray], labels: list,
                 joint_config: "JointConfig", rng: np.random.Generator, progress: bool):
        self.detector, self.images, self.labels = detector, images, labels
        self.config, self.rng, self.progress = joint_config, rng, progress
        self.levels = len(detector.geometries)
        self.data = [_ImageData() for _ in images]
        self.stats: dict = {}

    def bar(self, it, desc):
        return tqdm(it, desc=desc, leave=False) if self.progress else it

    def _negative_distance(self, label) -> float:
        return self.config.negative_distance * _scale(label)

    def _descriptors(self, votes: Tensor, xy: np.ndarray) -> list[Tensor]:
        c = torch.from_numpy(xy)
        return [self.detector.descriptors_at(votes, c, lv) for lv in range(self.levels)]

    def random_negatives(self, i: int, votes: Tensor) -> list[Tensor]:
        """(c) Random windows of image ``i`` away from its joints and extra points."""
        label, (h, w) = self.labels[i], self.images[i].shape
        k = self.config.negatives_per_image
        xy = np.stack([self.rng.integers(0, w, 4 * k), self.rng.integers(0, h, 4 * k)], 1)
        xy = xy[_far_from(xy - 0.5, _avoid(label), self._negative_distance(label))][:k]
        return self._descriptors(votes, xy)

    def collect(self, i: int) -> None:
        """(a, b, c) The positive windows of image ``i`` (augmented) and its random negatives."""
        detector, grey = self.detector, self.images[i]
        padded = detector.padded(grey)
        votes = detector.votes(grey)
        h, w = grey.shape
        c = torch.from_numpy(_clip_centres(_window_pixels(self.labels[i].joints), w, h))
        self.data[i].positives = [detector.augmented_descriptors(padded, c, lv) for lv in range(self.levels)]
        self.data[i].negatives.append(self.random_negatives(i, votes))

    def mine(self, i: int, votes: Tensor | None = None) -> None:
        """(f) Hard negatives of image ``i`` under the current root: heat-map peaks off the joints."""
        if votes is None:
            votes = self.detector.votes(self.images[i])
        rows, cols, _ = self.detector.peaks(votes, *self.images[i].shape,
                                            threshold=self.config.hard_negative_threshold)
        xy = torch.stack([cols, rows], 1).numpy()
        label = self.labels[i]
        keep = _far_from(xy - 0.5, _avoid(label), self._negative_distance(label))
        self.data[i].negatives.append(self._descriptors(votes, xy[keep][: self.config.hard_negatives_per_image]))

    def training_set(self, indices: list[int], level: int) -> tuple[Tensor, Tensor]:
        pos = [self.data[i].positives[level] for i in indices]
        neg = [n[level] for i in indices for n in self.data[i].negatives]
        x = torch.cat(pos + neg)
        n_pos = sum(len(p) for p in pos)
        y = torch.cat([torch.ones(n_pos), -torch.ones(len(x) - n_pos)])
        return x, y

    def fit_level(self, indices: list[int], level: int) -> None:
        """(d, e) The SVM of classifier ``level`` on the windows of ``indices`` (warm started)."""
        detector = self.detector
        x, y = self.training_set(indices, level)
        init = (detector.weight[level], detector.bias[level]) if detector.weight[level].any() else None
        with torch.enable_grad():
            w, b, losses = fit_linear_svm(x, y, self.config.svm_c, self.config.epochs, init)
        detector.weight[level], detector.bias[level] = w, b
        name = "root" if level == 0 else f"context_{detector.context_scales[level - 1]:g}"
        entry = self.stats.setdefault(name, {"rounds": []})
        entry["loss"] = losses
        entry["rounds"].append(losses[-1])
        entry["windows"] = (int((y > 0).sum()), int((y < 0).sum()))

    def held_out_distances(self, i: int, votes: Tensor) -> tuple[Tensor, Tensor]:
        """The root proposals of held-out image ``i``: every classifier's distance ``(K, 1 + S)``
        and whether each lies on a joint ``(K,)``; proposals on extra points are left out."""
        detector, label, (h, w) = self.detector, self.labels[i], self.images[i].shape
        rows, cols, root = detector.peaks(votes, h, w)
        centres = torch.stack([cols, rows], 1)
        xy = centres.numpy() - 0.5
        radius = self.config.match_radius * math.hypot(w, h)
        near_joint = ~_far_from(xy, np.asarray(label.joints, float).reshape(-1, 2), radius)
        near_extra = ~_far_from(xy, np.asarray(label.extra_points, float).reshape(-1, 2), radius)
        usable = torch.from_numpy(near_joint | ~near_extra)
        centres = centres[usable]
        d = torch.stack([root[usable]] + [
            detector.descriptors_at(votes, centres, k) @ detector.weight[k] + detector.bias[k]
            for k in range(1, self.levels)], 1)
        return d, torch.from_numpy(near_joint[usable.numpy()]).float()

    def fit_combination(self, features: list[Tensor], targets: list[Tensor]) -> None:
        """The CSVM's weights of the distances: logistic regression on held-out proposals."""
        detector = self.detector
        x, y = torch.cat(features), torch.cat(targets)
        if len(y) and 0 < y.sum() < len(y):
            with torch.enable_grad():
                a, b = fit_logistic(x, y)
            detector.combination.copy_(a)
            detector.combination_bias.copy_(b)
        else:
            # Held-out proposals of one class only: fall back to the root distance alone.
            detector.combination.zero_()
            detector.combination[0] = 1.0
        self.stats["combination"] = {"weights": detector.combination.tolist(),
                                     "bias": float(detector.combination_bias),
                                     "proposals": int(len(y)), "true": int(y.sum())}

    def held_out(self, held: list[int]) -> None:
        """Held-out images: their proposals fit the CSVM weights, their peaks become hard negatives."""
        features, targets = [], []
        for i in self.bar(held, "held-out proposals"):
            votes = self.detector.votes(self.images[i])
            if self.levels > 1:
                d, t = self.held_out_distances(i, votes)
                features.append(d)
                targets.append(t)
            self.mine(i, votes)
        if self.levels > 1:
            self.fit_combination(features, targets)


def _held_out_count(n: int, fraction: float) -> int:
    """Images held out to fit the CSVM weights: ``fraction`` of ``n``, at least one, never all."""
    n_hold = int(round(fraction * n)) if n > 1 else 0
    return min(max(n_hold, 1 if n > 1 else 0), n - 1)


def train_joint_detector(images: list[np.ndarray], labels: list, joint_config: "JointConfig",
                         feature_config: "FeatureConfig", seed: int, progress: bool = False) -> JointDetector:
    """Train the joint detector of Figure 3 (and the CSVM of section 5.1.1).

    Stages: (a, b) positive windows at every labelled joint and their five reflections and
    rotations; (c) ``negatives_per_image`` random negatives per image, centred farther than
    ``negative_distance`` from joints and extra points; (d, e) HOG features and a squared-hinge
    linear SVM; (f) ``hard_negative_rounds`` rounds of mining: the non-maximum-suppressed peaks of
    each training image's heat map with distance above ``hard_negative_threshold`` (-1: inside the
    margin), away from joints,
    become negatives, and the SVM is retrained from its previous weights.

    With ``scales`` other than ``(1.0,)``, every image (of ``scaled_kinds``, where named) joins at
    each scale (:func:`rescaled_copies`);
    the copies of one image are all fitted on or all held out.

    CSVM: the context classifiers train on the same windows at their larger sizes. The weights of
    the three distances come from logistic regression on the root proposals of held-out images
    (``weight_holdout`` of the training images: proposals within the match radius of a joint
    are positives); the classifiers are then refit on all images with those weights kept.
    For ``method="svm"`` the held-out images simply join the final fit.

    Args:
        images: grey training images in [0, 1].
        labels: their :class:`linknet.data.labels.Label`.
        joint_config, feature_config: the stage configs.
        seed: seeds every random choice (negatives, the held-out split).
        progress: tqdm progress bars.

    Returns:
        The trained :class:`JointDetector`. Its ``training_stats`` dict holds, per classifier
        (``"root"``, ``"context_2.0"``...), ``"loss"``: the objective after each L-BFGS
        evaluation of the final fit, ``"rounds"``: the final objective of each fit, and
        ``"windows"``: (positives, negatives) counts; for CSVM also ``"combination"``.
    """
    if len(images) != len(labels):
        raise ValueError("one label per training image")
    if not images:
        raise LinknetError("no training images for the joint detector", "joints")
    rng = np.random.default_rng(seed)
    detector = build_joint_detector(joint_config, feature_config)
    order = rng.permutation(len(images))
    n_hold = _held_out_count(len(images), joint_config.weight_holdout)
    if not joint_config.scales or min(joint_config.scales) <= 0:
        raise LinknetError(f"scales must be positive factors, got {list(joint_config.scales)}", "joints.scales")
    held_originals = set(order[:n_hold].tolist())
    images, labels, origin = rescaled_copies(images, labels, tuple(joint_config.scales),
                                             tuple(joint_config.scaled_kinds))
    held = [k for k, o in enumerate(origin) if o in held_originals]
    fit = [k for k, o in enumerate(origin) if o not in held_originals]
    run = _JointTraining(detector, images, labels, joint_config, rng, progress)
    with torch.no_grad():
        for i in run.bar(range(len(images)), "joint windows"):
            run.collect(i)
        run.fit_level(fit, 0)
        for r in range(joint_config.hard_negative_rounds):
            for i in run.bar(fit, f"hard negatives {r + 1}"):
                run.mine(i)
            run.fit_level(fit, 0)
        for lv in range(1, run.levels):
            run.fit_level(fit, lv)
        run.held_out(held)
        if held:
            everything = sorted(fit + held)
            for lv in range(run.levels):
                run.fit_level(everything, lv)
    detector.training_stats = run.stats
    return detector
