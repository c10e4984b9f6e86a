"""Overlap of boxes: 3D and bird's-eye-view IoU of gravity-aligned boxes
(docs/spec.md §2), and IoU of image boxes.

The BEV polygons are intersected exactly (shapely, float64); these are metrics,
not losses, so they carry no gradient.
"""

from __future__ import annotations

import numpy as np
import shapely
import torch
from torch import Tensor

from humanscene.geometry.boxes import Box3D

_GRAVITY_ATOL = 1e-4


def _check_gravity_aligned(boxes: Box3D, name: str) -> None:
    r = boxes.rotation
    off = torch.stack([r[..., 2, 0], r[..., 2, 1], r[..., 0, 2], r[..., 1, 2]], -1)
    if off.numel() and off.abs().max() > _GRAVITY_ATOL:
        raise ValueError(
            f"{name}: iou_3d/iou_bev need gravity-aligned boxes (rotation Rz(yaw)); "
            "build them with Box3D.from_yaw"
        )


def _bev_overlap(a: Box3D, b: Box3D) -> tuple[np.ndarray, ...]:
    """Broadcast a and b; return (intersection area, area a, area b, batch shape)."""
    _check_gravity_aligned(a, "first boxes")
    _check_gravity_aligned(b, "second boxes")
    shape = torch.broadcast_shapes(a.batch_shape, b.batch_shape)
    quads = []
    for boxes in (a, b):
        corners = boxes.corners()[..., :4, :2].detach().cpu().double()
        quads.append(corners.expand(*shape, 4, 2).reshape(-1, 4, 2).numpy())
    polygons_a, polygons_b = shapely.polygons(quads[0]), shapely.polygons(quads[1])
    intersection = shapely.area(shapely.intersection(polygons_a, polygons_b))
    areas = [
        (boxes.size[..., 0] * boxes.size[..., 1])
        .detach()
        .cpu()
        .double()
        .expand(shape)
        .reshape(-1)
        .numpy()
        for boxes in (a, b)
    ]
    return intersection, areas[0], areas[1], shape


def _as_output(values: np.ndarray, shape: torch.Size, like: Tensor) -> Tensor:
    return torch.from_numpy(values).reshape(shape).to(like.dtype)


def iou_bev(a: Box3D, b: Box3D) -> Tensor:
    """Bird's-eye-view IoU ``A_int / (A1 + A2 - A_int)`` (the paper's "IoU2D").

    Args:
        a, b: gravity-aligned boxes with broadcastable batch shapes.

    Returns:
        (...) IoU per broadcast pair. For all pairs use ``a[:, None], b[None]``.
    """
    intersection, area_a, area_b, shape = _bev_overlap(a, b)
    union = area_a + area_b - intersection
    iou = np.divide(intersection, union, out=np.zeros_like(union), where=union > 0)
    return _as_output(iou, shape, a.center)


def iou_3d(a: Box3D, b: Box3D) -> Tensor:
    """3D IoU of gravity-aligned boxes (Total3D's ``get_iou_cuboid``, docs/spec.md §2).

    ``A_int * h_int / (V1 + V2 - A_int * h_int)`` with ``h_int`` the overlap of
    the boxes' z ranges.

    Args:
        a, b: gravity-aligned boxes with broadcastable batch shapes.

    Returns:
        (...) IoU per broadcast pair.
    """
    intersection, _, _, shape = _bev_overlap(a, b)
    tops, bottoms, volumes = [], [], []
    for boxes in (a, b):
        z = boxes.center[..., 2].detach().cpu().double().expand(shape).reshape(-1)
        h = boxes.size[..., 2].detach().cpu().double().expand(shape).reshape(-1)
        tops.append((z + h / 2).numpy())
        bottoms.append((z - h / 2).numpy())
        volumes.append(boxes.volume.detach().cpu().double().expand(shape).reshape(-1))
    h_int = np.maximum(
        0.0, np.minimum(tops[0], tops[1]) - np.maximum(bottoms[0], bottoms[1])
    )
    overlap = intersection * h_int
    union = (volumes[0] + volumes[1]).numpy() - overlap
    iou = np.divide(overlap, union, out=np.zeros_like(union), where=union > 0)
    return _as_output(iou, shape, a.center)


def iou_2d(a: Tensor, b: Tensor) -> Tensor:
    """IoU of image boxes ``(x0, y0, x1, y1)``: (..., 4), (..., 4) -> (...)."""
    a, b = torch.broadcast_tensors(torch.as_tensor(a), torch.as_tensor(b))
    width = torch.minimum(a[..., 2], b[..., 2]) - torch.maximum(a[..., 0], b[..., 0])
    height = torch.minimum(a[..., 3], b[..., 3]) - torch.maximum(a[..., 1], b[..., 1])
    intersection = width.clamp_min(0) * height.clamp_min(0)
    area_a = (a[..., 2] - a[..., 0]) * (a[..., 3] - a[..., 1])
    area_b = (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1])
    union = area_a + area_b - intersection
    return torch.where(union > 0, intersection / union.clamp_min(1e-12), 0.0)
