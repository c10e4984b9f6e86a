"""Image and mask crops of boxes, shared by training and inference.

Crops are bilinear resamplings of each box to S x S (``torchvision.ops.roi_align``,
pixel-area aligned), the whole box stretched to the square as Total3D does;
images are normalised with the ImageNet mean and deviation. By default each
output pixel averages ``ceil(box side / S)`` samples a side (roi_align's
adaptive sampling: one where the box is upsampled, as furniture crops mostly
are, more where it is shrunk); ``sampling_ratio=2`` takes a fixed 2 x 2, as
HumanNet's crops do (docs/results.md compares the two).

On the CPU the same samples are taken as two matrix products per crop
(:func:`resample`: roi_align's bilinear weights and sample averaging are
separable along the axes), up to 2.5x faster than torchvision's CPU kernel
(as fast for a shrunk person crop); other devices use roi_align itself.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchvision.ops import roi_align

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def image_tensor(image: Tensor) -> Tensor:
    """(H, W, 3) uint8 -> (3, H, W) float in [0, 1]."""
    return image.permute(2, 0, 1).to(torch.float32, copy=True).div_(255.0)


def _axis_weights(
    start: Tensor, length: Tensor, size: int, grid: Tensor, extent: int
) -> tuple[Tensor, list[int], int]:
    """Along one axis of ``extent`` pixels: (K, S, B) weights taking each crop
    pixel from a band of B pixels, each band's first pixel and B, for crops
    starting at ``start`` (pixel centres at integers) ``length`` long, with
    ``grid`` (K,) samples per crop pixel, as roi_align takes them (a sample
    more than a pixel outside the image counts as zero, one nearer is
    clamped to the edge)."""
    step = length / size
    samples = torch.arange(int(grid.max()), dtype=start.dtype)
    pixels = torch.arange(size, dtype=start.dtype)
    at = (
        start[:, None, None]
        + pixels[:, None] * step[:, None, None]
        + (samples + 0.5) * (step / grid)[:, None, None]
    )  # (K, S, G)
    valid = (samples < grid[:, None, None]) & (at >= -1) & (at <= extent)
    at = at.clamp(min=0)
    low = at.floor().long().clamp(max=extent - 1)
    edge = low == extent - 1
    high = torch.where(edge, low, low + 1)
    fraction = torch.where(edge, 0.0, at - low)
    weight = valid / grid[:, None, None]
    first = torch.where(valid, low, extent).flatten(1).amin(1)
    last = torch.where(valid, high, -1).flatten(1).amax(1)
    first = torch.where(last < 0, 0, first)
    band = min(max(int((last - first).max()) + 1, 1), extent)
    first = first.clamp(max=extent - band)
    weights = at.new_zeros(len(at), size, band)
    offset = first[:, None, None]
    weights.scatter_add_(2, (low - offset).clamp(0, band - 1), weight * (1 - fraction))
    weights.scatter_add_(2, (high - offset).clamp(0, band - 1), weight * fraction)
    return weights, first.tolist(), band


CHUNK = 8  # most crops resampled together, their bands padded to the largest
PATCH_LIMIT = 2**24  # most values in a chunk's patches (64 MB)


def resample(
    images: Tensor, boxes: Tensor, frames: Tensor, size: int, sampling_ratio: int = 0
) -> Tensor:
    """(K, C, S, S) float32: ``roi_align(images, [frames, boxes], size,
    sampling_ratio, aligned=True)`` as ``rows @ patch @ columns`` per crop,
    where the patch is the band of the image its samples read (one slice per
    crop, a few crops padded to one size) and ``rows``, ``columns`` the
    samples' bilinear weights, averaged; equal to roi_align to float32
    rounding. images (N, C, H, W), any dtype."""
    if len(boxes) == 0:
        return images.new_zeros(0, images.shape[1], size, size, dtype=torch.float32)
    return _resample_chunk(images, boxes, frames, size, sampling_ratio)


def _resample_chunk(
    images: Tensor, boxes: Tensor, frames: Tensor, size: int, sampling_ratio: int
) -> Tensor:
    """:func:`resample` of at least one crop, halved until at most ``CHUNK``
    crops, whose patches hold at most ``PATCH_LIMIT`` values, go together."""
    if len(boxes) > CHUNK:
        return _halves(images, boxes, frames, size, sampling_ratio)
    height, width = images.shape[-2:]
    x1, y1, x2, y2 = boxes.float().unbind(1)
    extent = torch.stack([x2 - x1, y2 - y1])
    grid = (
        torch.full_like(extent, sampling_ratio)
        if sampling_ratio > 0
        else torch.ceil(extent / size).clamp(min=1)
    )
    rows, top, tall = _axis_weights(y1 - 0.5, extent[1], size, grid[1], height)
    columns, left, wide = _axis_weights(x1 - 0.5, extent[0], size, grid[0], width)
    if len(boxes) > 1 and len(boxes) * images.shape[1] * tall * wide > PATCH_LIMIT:
        return _halves(images, boxes, frames, size, sampling_ratio)  # large boxes
    patches = torch.stack([
        images[f, :, y:y + tall, x:x + wide]
        for f, y, x in zip(frames.tolist(), top, left, strict=True)
    ]).float()  # fmt: skip
    count, channels = patches.shape[:2]
    columns = columns.transpose(1, 2)  # (K, wide, S)
    if tall <= wide:  # the cheaper order: columns first
        across = patches.reshape(count, channels * tall, wide) @ columns
        across = across.view(count, channels, tall, size).transpose(1, 2)
        out = rows @ across.reshape(count, tall, channels * size)  # (K, S, C * S)
        return out.view(count, size, channels, size).transpose(1, 2).contiguous()
    down = rows[:, None] @ patches  # (K, C, S, wide)
    return (down.reshape(count, channels * size, wide) @ columns).view(
        count, channels, size, size
    )


def _halves(
    images: Tensor, boxes: Tensor, frames: Tensor, size: int, sampling_ratio: int
) -> Tensor:
    half = len(boxes) // 2
    return torch.cat([
        _resample_chunk(images, boxes[:half], frames[:half], size, sampling_ratio),
        _resample_chunk(images, boxes[half:], frames[half:], size, sampling_ratio),
    ])  # fmt: skip


def _crops(
    images: Tensor, boxes: Tensor, frames: Tensor, size: int, sampling_ratio: int
) -> Tensor:
    if len(boxes) and images.device.type == "cpu":
        return resample(images, boxes, frames, size, sampling_ratio)
    rois = torch.cat([frames[:, None].to(boxes), boxes], dim=1)
    return roi_align(
        images.float(), rois.float(), output_size=size,
        sampling_ratio=sampling_ratio, aligned=True,
    )  # fmt: skip


def crop_images(
    images: Tensor, boxes: Tensor, frames: Tensor, size: int, sampling_ratio: int = 0
) -> Tensor:
    """Normalised crops (K, 3, S, S) of boxes (K, 4) in images (B, 3, H, W),
    box k taken from image ``frames[k]`` (``sampling_ratio``: see above)."""
    crops = _crops(images, boxes, frames, size, sampling_ratio)
    mean = crops.new_tensor(IMAGENET_MEAN)[:, None, None]
    std = crops.new_tensor(IMAGENET_STD)[:, None, None]
    return (crops - mean) / std


def crop_masks(masks: Tensor, boxes: Tensor, size: int) -> Tensor:
    """Crops (K, 1, S, S) in [0, 1] of per-box masks (K, H, W)."""
    frames = torch.arange(len(boxes), device=boxes.device)
    return _crops(masks[:, None], boxes, frames, size, 0)


def jitter_boxes(
    boxes: Tensor, width: int, height: int, scale: float, shift: float, generator=None
) -> Tensor:
    """Boxes (K, 4) randomly rescaled by up to ``scale`` and moved by up to
    ``shift`` of their size (training augmentation), clipped to the image."""
    center = (boxes[:, :2] + boxes[:, 2:]) / 2
    size = boxes[:, 2:] - boxes[:, :2]
    factor = 1 + scale * (2 * torch.rand(len(boxes), 1, generator=generator) - 1)
    move = shift * (2 * torch.rand(len(boxes), 2, generator=generator) - 1) * size
    center, size = center + move, size * factor
    out = torch.cat([center - size / 2, center + size / 2], dim=1)
    limit = boxes.new_tensor([width, height, width, height])
    out = torch.minimum(out.clamp_min(0), limit)
    degenerate = (out[:, 2:] - out[:, :2] < 2).any(dim=1)
    return torch.where(degenerate[:, None], boxes, out)


def occlusion_masks(amodal: Tensor, person: Tensor) -> Tensor:
    """Each object's amodal mask minus the person (docs/spec.md §6).

    Args: amodal (K, H, W), person (H, W). Returns (K, H, W).
    """
    return amodal & ~person[None]


def box_masks(boxes: Tensor, height: int, width: int) -> Tensor:
    """Filled boxes as masks (K, H, W): the mask to use when an object has none."""
    ys = torch.arange(height, device=boxes.device)[None, :, None] + 0.5
    xs = torch.arange(width, device=boxes.device)[None, None, :] + 0.5
    b = boxes[:, :, None, None]
    return (xs >= b[:, 0]) & (xs < b[:, 2]) & (ys >= b[:, 1]) & (ys < b[:, 3])


def box_occlusion(
    boxes: Tensor, frames: Tensor, person_masks: Tensor, height: int, width: int
) -> Tensor:
    """Occlusion masks (K, H, W) from boxes alone, as a real detector gives
    them: each object's filled 2D box (K, 4) minus the visible person of its
    frame (``person_masks`` (B, H, W), ``frames`` (K,) indexing them)."""
    return box_masks(boxes, height, width) & ~person_masks[frames]
