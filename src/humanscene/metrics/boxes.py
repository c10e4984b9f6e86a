"""Object box metrics for matched prediction/ground-truth pairs (docs/spec.md §2)."""

from __future__ import annotations

import math

import torch
from torch import Tensor

from humanscene.geometry.boxes import BOX_FACES, Box3D
from humanscene.geometry.iou import iou_2d, iou_3d, iou_bev
from humanscene.geometry.transforms import projected_box, world_to_camera


def image_boxes(
    boxes: Box3D, K: Tensor, world_from_camera: Tensor, width: int, height: int
) -> Tensor:
    """(N, 4) image boxes of 3D boxes (N,) seen by one camera; empty boxes are
    (0, 0, 0, 0)."""
    out = torch.zeros(len(boxes), 4)
    for i in range(len(boxes)):
        corners = world_to_camera(boxes[i].corners().float(), world_from_camera.float())
        box = projected_box(corners, BOX_FACES, K.float(), width, height)
        if box is not None:
            out[i] = box
    return out


def box_errors(pred: Box3D, gt: Box3D) -> dict[str, Tensor]:
    """Per pair (N,): IoU3D, BEV IoU, size error (mean |delta|, m), yaw error
    (degrees, wrapped to [0, 180]) and centre error (m)."""
    yaw = torch.remainder(pred.yaw - gt.yaw + math.pi, 2 * math.pi) - math.pi
    return {
        "iou3d": iou_3d(pred, gt),
        "iou_bev": iou_bev(pred, gt),
        "size_error": (pred.size - gt.size).abs().mean(-1),
        "yaw_error": torch.rad2deg(yaw.abs()),
        "center_error": (pred.center - gt.center).norm(dim=-1),
    }


__all__ = ["box_errors", "image_boxes", "iou_2d"]
