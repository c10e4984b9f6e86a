"""ObjectNet's loss terms (Total3D, docs/spec.md §6), unweighted.

Cross-entropy on the yaw and distance bins, SmoothL1 on the residual of the
ground-truth bin, on the size deltas and on the 2D offset. The weights (the
x10 on bin residuals, the lambdas, the x100 total) are applied in
``train.object``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor
from torch.nn.functional import cross_entropy, smooth_l1_loss

from humanscene.models.object_boxes import BoxParams


@dataclass
class ObjectLossTerms:
    size: Tensor
    yaw_bin: Tensor
    yaw_residual: Tensor
    distance_bin: Tensor
    distance_residual: Tensor
    offset: Tensor
    overlap: Tensor
    """Zero here; set with the physical terms (:mod:`humanscene.losses.physical`)."""
    floor: Tensor


def object_loss_terms(pred: BoxParams, target: BoxParams) -> ObjectLossTerms:
    """Per-term means over the K objects; ``target`` from ``encode_boxes``."""
    rows = torch.arange(len(pred.size_delta), device=pred.size_delta.device)
    yaw_bin, distance_bin = target.yaw_bin, target.distance_bin
    return ObjectLossTerms(
        size=smooth_l1_loss(pred.size_delta, target.size_delta),
        yaw_bin=cross_entropy(pred.yaw_logits, yaw_bin),
        yaw_residual=smooth_l1_loss(
            pred.yaw_residual[rows, yaw_bin], target.yaw_residual[rows, yaw_bin]
        ),
        distance_bin=cross_entropy(pred.distance_logits, distance_bin),
        distance_residual=smooth_l1_loss(
            pred.distance_residual[rows, distance_bin],
            target.distance_residual[rows, distance_bin],
        ),
        offset=smooth_l1_loss(pred.offset, target.offset),
        overlap=pred.offset.new_zeros(()),
        floor=pred.offset.new_zeros(()),
    )
