"""Image and mask crops of boxes, shared by training and inference.

Crops are bilinear resamplings of each box to S x S (``torchvision.ops.roi_align``,
pixel-area aligned), the whole box stretched to the square as Total3D does;
images are normalised with the ImageNet mean and deviation. By default each
output pixel averages ``ceil(box side / S)`` samples a side (roi_align's
adaptive sampling: one where the box is upsampled, as furniture crops mostly
are, more where it is shrunk); ``sampling_ratio=2`` takes a fixed 2 x 2, as
HumanNet's crops do (docs/results.md compares the two).
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchvision.ops import roi_align

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def image_tensor(image: Tensor) -> Tensor:
    """(H, W, 3) uint8 -> (3, H, W) float in [0, 1]."""
    return image.permute(2, 0, 1).float() / 255.0


def crop_images(
    images: Tensor, boxes: Tensor, frames: Tensor, size: int, sampling_ratio: int = 0
) -> Tensor:
    """Normalised crops (K, 3, S, S) of boxes (K, 4) in images (B, 3, H, W),
    box k taken from image ``frames[k]`` (``sampling_ratio``: see above)."""
    rois = torch.cat([frames[:, None].to(boxes), boxes], dim=1)
    crops = roi_align(
        images, rois, output_size=size, sampling_ratio=sampling_ratio, aligned=True
    )
    mean = crops.new_tensor(IMAGENET_MEAN)[:, None, None]
    std = crops.new_tensor(IMAGENET_STD)[:, None, None]
    return (crops - mean) / std


def crop_masks(masks: Tensor, boxes: Tensor, size: int) -> Tensor:
    """Crops (K, 1, S, S) in [0, 1] of per-box masks (K, H, W)."""
    rois = torch.cat(
        [torch.arange(len(boxes), device=boxes.device)[:, None].to(boxes), boxes], dim=1
    )
    return roi_align(
        masks[:, None].float(), rois, output_size=size, sampling_ratio=0, aligned=True
    )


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
