"""HOG-like features (section 5.1): the image descriptor under the joint detector g1.

The descriptor follows Dalal and Triggs as the paper uses it: image gradients from a centred
[-1, 0, 1] difference (``kornia.filters.spatial_gradient``), unsigned orientations voted into 9
bins with linear interpolation between the two nearest bin centres, magnitudes averaged over
8 x 8 pixel cells, 2 x 2 cells per overlapping block, L2-Hys block normalisation. A 64 x 64
window holds 7 x 7 blocks of 36 values: the paper's 1764 features.

The map is dense: :func:`hog_map` computes every block of every window of a whole image at once,
on a grid of block positions ``stride`` pixels apart (``stride`` divides the cell size). The
descriptor of one window is then a slice of the map (:func:`window_descriptors`), and a linear
classifier over windows becomes one dilated convolution (see ``linknet.vision.joints``).

Channel order of a block is (cell row, cell column, orientation bin), and blocks of a window are
ordered by (block row, block column), so a flattened window descriptor has exactly the layout of
``skimage.feature.hog(..., feature_vector=True)``.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from kornia.filters import spatial_gradient
from torch import Tensor, nn

L2HYS_CLIP = 0.2
L2HYS_EPS = 1e-5  # the same epsilon as scikit-image's block normalisation


def _check_images(images: Tensor) -> None:
    if not isinstance(images, Tensor) or images.ndim != 4 or images.shape[1] != 1:
        raise ValueError(f"images must be a (B, 1, H, W) tensor, got {getattr(images, 'shape', type(images))}")


def orientation_votes(images: Tensor, bins: int = 9, interpolate: bool = True) -> Tensor:
    """Per-pixel gradient magnitude split over unsigned orientation bins.

    Bin ``k`` covers [k, k + 1) * 180 / bins degrees, its centre at (k + 0.5) * 180 / bins. With
    ``interpolate`` a pixel's magnitude is shared linearly between the two nearest bin centres
    (wrapping 180 to 0, as orientation is unsigned); without it, the whole magnitude goes to the
    bin that holds the orientation (scikit-image's convention).

    Args:
        images: grey images in [0, 1].
        bins: number of orientation bins over 0-180 degrees.
        interpolate: vote into the two nearest bins instead of one.

    Returns:
        The votes; summed over bins they give the gradient magnitude.

    Shape:
        images (B, 1, H, W) -> (B, bins, H, W)
    """
    _check_images(images)
    # normalized=False keeps the plain [-1, 0, 1] difference that Dalal and Triggs found best.
    grad = spatial_gradient(images, mode="diff", order=1, normalized=False)[:, 0]
    gx, gy = grad[:, 0:1], grad[:, 1:2]
    magnitude = torch.hypot(gx, gy)
    # Unsigned orientation in bin units, in [0, bins).
    position = torch.remainder(torch.atan2(gy, gx), math.pi) * (bins / math.pi)
    position = torch.clamp(position, max=bins - 1e-6)
    votes = torch.zeros(images.shape[0], bins, *images.shape[2:], dtype=images.dtype, device=images.device)
    if not interpolate:
        return votes.scatter_add_(1, position.long(), magnitude)
    t = position - 0.5
    low = torch.floor(t)
    upper_weight = t - low
    low_bin = torch.remainder(low, bins).long()
    high_bin = torch.remainder(low + 1, bins).long()
    votes.scatter_add_(1, low_bin, magnitude * (1 - upper_weight))
    votes.scatter_add_(1, high_bin, magnitude * upper_weight)
    return votes


def blocks_from_votes(votes: Tensor, cell: int = 8, block: int = 2, stride: int | None = None) -> Tensor:
    """Cell histograms and L2-Hys normalised overlapping blocks from orientation votes.

    Stages: (1) average the votes over every ``cell`` x ``cell`` square whose top-left corner is
    a multiple of ``stride``; (2) stack the ``block`` x ``block`` cells of each block, which lie
    ``cell`` pixels apart; (3) normalise each block: L2 norm, clip at 0.2, L2 norm again.

    Args:
        votes: output of :func:`orientation_votes`.
        cell: cell size in pixels.
        block: cells per block side.
        stride: distance in pixels between neighbouring block positions; divides ``cell``.
            None: ``cell`` (the classic non-dense layout).

    Returns:
        Block descriptors; entry ``[:, :, i, j]`` is the block whose top-left pixel is
        ``(i * stride, j * stride)``. The tensor is a channels-last view (``permute(0, 2, 3, 1)``
        of it is contiguous).

    Shape:
        votes (B, bins, H, W) -> (B, block * block * bins, (H - block * cell) // stride + 1,
        (W - block * cell) // stride + 1)
    """
    stride = cell if stride is None else stride
    if stride <= 0 or cell % stride:
        raise ValueError(f"stride {stride} must be a positive divisor of the cell size {cell}")
    b, bins, h, w = votes.shape
    if h < block * cell or w < block * cell:
        raise ValueError(f"need at least {block * cell} x {block * cell} pixels, got {h} x {w}")
    # Channels-last from here: the block normalisation reduces over channels, which is
    # contiguous then (several times faster than reducing over dim 1 of NCHW).
    cells = F.avg_pool2d(votes, kernel_size=cell, stride=stride)
    return blocks_from_cells(cells, block, cell // stride)


def blocks_from_cells(cells: Tensor, block: int = 2, k: int = 1) -> Tensor:
    """Stages (2, 3) of :func:`blocks_from_votes`: L2-Hys normalised blocks of ``block`` x
    ``block`` cell histograms, neighbouring cells of a block ``k`` grid steps apart.

    Shape:
        cells (B, bins, H, W) -> (B, block * block * bins, H - (block - 1) k, W - (block - 1) k),
        a channels-last view
    """
    cells = cells.permute(0, 2, 3, 1).contiguous()
    rows = cells.shape[1] - (block - 1) * k
    cols = cells.shape[2] - (block - 1) * k
    parts = [cells[:, r * k:r * k + rows, c * k:c * k + cols] for r in range(block) for c in range(block)]
    blocks = torch.cat(parts, dim=-1)
    blocks = blocks * torch.rsqrt((blocks * blocks).sum(-1, keepdim=True) + L2HYS_EPS ** 2)
    blocks = blocks.clamp_(max=L2HYS_CLIP)
    blocks = blocks * torch.rsqrt((blocks * blocks).sum(-1, keepdim=True) + L2HYS_EPS ** 2)
    return blocks.permute(0, 3, 1, 2)


def hog_map(images: Tensor, cell: int = 8, block: int = 2, bins: int = 9, stride: int | None = None,
            interpolate: bool = True, margin: int = 0) -> Tensor:
    """Dense HOG block descriptors of whole images.

    Args:
        images: grey images in [0, 1] (0 = ink).
        cell: cell size in pixels (8 in the paper).
        block: cells per block side (2).
        bins: unsigned orientation bins (9).
        stride: block grid spacing in pixels, a divisor of ``cell``; None: ``cell``.
        interpolate: linear orientation interpolation (see :func:`orientation_votes`).
        margin: pixels on every side that only serve as gradient context (a crop with
            ``margin = 1`` gives exactly the features that the same pixels have inside a larger
            image); the descriptors cover the inner ``H - 2 margin`` x ``W - 2 margin`` pixels.

    Returns:
        Block descriptors on a grid ``stride`` pixels apart (see :func:`blocks_from_votes`).

    Shape:
        images (B, 1, H, W) -> (B, block * block * bins, (H' - block * cell) // stride + 1,
        (W' - block * cell) // stride + 1), H' = H - 2 margin, W' = W - 2 margin

    Example:
        >>> hog_map(torch.rand(2, 1, 64, 64)).shape
        torch.Size([2, 36, 7, 7])
    """
    votes = orientation_votes(images, bins, interpolate)
    if margin:
        votes = votes[:, :, margin:-margin, margin:-margin]
    return blocks_from_votes(votes, cell, block, stride)


def window_blocks(cell: int = 8, block: int = 2, window: int = 64) -> int:
    """Number of blocks along one side of a square window (7 for the paper's settings)."""
    if window % cell:
        raise ValueError(f"window {window} must be a multiple of the cell size {cell}")
    return window // cell - block + 1


def descriptor_length(cell: int = 8, block: int = 2, bins: int = 9, window: int = 64) -> int:
    """Features per window: 1764 for a 64 x 64 window of 8 px cells, 2 x 2 blocks, 9 bins."""
    return window_blocks(cell, block, window) ** 2 * block * block * bins


def window_descriptors(blocks: Tensor, rows: Tensor, cols: Tensor, cell: int = 8, stride: int | None = None,
                       window: int = 64, block: int = 2, batch: Tensor | None = None) -> Tensor:
    """Slice the descriptors of chosen windows out of a dense block map.

    Args:
        blocks: a map from :func:`hog_map` computed with the same ``cell``, ``block``, ``stride``.
        rows, cols: block-grid index of each window's top-left block (pixel = index * stride).
        batch: image index of each window in ``blocks``; None: image 0.

    Returns:
        One flattened descriptor per window, in scikit-image's feature order.

    Shape:
        blocks (B, C, Hb, Wb), rows (N,), cols (N,) -> (N, nb * nb * C), nb = window blocks per side
    """
    stride = cell if stride is None else stride
    k = cell // stride
    nb = window_blocks(cell, block, window)
    offsets = torch.arange(nb, device=blocks.device) * k
    r = rows[:, None, None] + offsets[None, :, None]
    c = cols[:, None, None] + offsets[None, None, :]
    b = torch.zeros_like(rows) if batch is None else batch
    picked = blocks.permute(0, 2, 3, 1)[b[:, None, None], r, c]  # (N, nb, nb, C)
    return picked.reshape(len(rows), -1)


class HOG(nn.Module):
    """Dense HOG block map as a module; ``forward`` calls :func:`hog_map`.

    Shape:
        (B, 1, H, W) -> (B, block * block * bins, Hb, Wb)
    """

    def __init__(self, cell: int = 8, block: int = 2, bins: int = 9, stride: int | None = None,
                 interpolate: bool = True):
        super().__init__()
        self.cell, self.block, self.bins = cell, block, bins
        self.stride = cell if stride is None else stride
        self.interpolate = interpolate

    def forward(self, images: Tensor) -> Tensor:
        return hog_map(images, self.cell, self.block, self.bins, self.stride, self.interpolate)
