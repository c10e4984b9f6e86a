"""ObjectNet's box parameterisation (Total3D's ODN, docs/spec.md §6): 3D boxes to
network targets and head outputs back to world-frame boxes.

- size: ``delta`` with ``size = (1 + delta) * prior[category]`` (1 + delta
  clamped at 0.05, so a confused net still gives a real box);
- yaw: 6 bins of 60 degrees tiling [-pi, pi), class + residual in bin widths,
  relative to the camera's heading: 0 means the object's front (its -y)
  faces the camera;
- distance: camera to box centre, 6 bins of 1 m over [0, 6), class +
  residual in bin widths;
- offset: the box centre projects to ``box2d centre - (w, h) * offset``.

The 3D centre is ``d * normalise(K^-1 [u, v, 1])`` in the camera frame, then
mapped to the world. Decoding is differentiable in the head outputs (through
the residuals of the chosen bins, the size and the offset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import torch
from torch import Tensor

from humanscene.constants import OBJECT_CATEGORIES, SIZE_PRIORS
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.transforms import project, ray_directions, transform_points

YAW_BINS = 6
DISTANCE_BINS = 6
DISTANCE_BIN_WIDTH = 1.0  # metres
YAW_BIN_WIDTH = 2 * math.pi / YAW_BINS


MIN_SIZE_FACTOR = 0.05  # decoded sizes are at least 5% of the category prior


def size_priors(device=None, dtype=torch.float32) -> Tensor:
    """(C, 3) mean sizes per category, in ``OBJECT_CATEGORIES`` order."""
    return torch.tensor(
        [SIZE_PRIORS[c] for c in OBJECT_CATEGORIES], dtype=dtype, device=device
    )


@dataclass
class BoxParams:
    """Boxes in ObjectNet's terms, for K objects.

    Head outputs fill the logits; encoded ground truth fills the bins (and the
    logits are then one-hot). Residuals are given for every bin (K, 6); for
    ground truth only the true bin's entry matters.
    """

    size_delta: Tensor  # (K, 3)
    yaw_logits: Tensor  # (K, 6)
    yaw_residual: Tensor  # (K, 6), in bin widths
    distance_logits: Tensor  # (K, 6)
    distance_residual: Tensor  # (K, 6), in bin widths
    offset: Tensor  # (K, 2)

    @property
    def yaw_bin(self) -> Tensor:
        return self.yaw_logits.argmax(-1)

    def float(self) -> BoxParams:
        """All fields in float32 (after an autocast forward)."""
        return BoxParams(*(getattr(self, f.name).float() for f in fields(self)))

    @property
    def distance_bin(self) -> Tensor:
        return self.distance_logits.argmax(-1)


def camera_heading(world_from_camera: Tensor) -> Tensor:
    """Yaw (...,) of the camera's horizontal forward direction: Rz(heading) maps
    world +y onto it (so an object of world yaw ``heading`` faces the camera)."""
    forward = world_from_camera[..., :3, 2]
    return torch.atan2(-forward[..., 0], forward[..., 1])


def _wrap(angle: Tensor) -> Tensor:
    """Angles into [-pi, pi)."""
    return torch.remainder(angle + math.pi, 2 * math.pi) - math.pi


def _bin_and_residual(value: Tensor, start: float, width: float, bins: int):
    index = torch.floor((value - start) / width).long().clamp(0, bins - 1)
    center = start + (index.to(value.dtype) + 0.5) * width
    return index, (value - center) / width


def encode_boxes(
    boxes: Box3D,
    box2d: Tensor,
    categories: Tensor,
    K: Tensor,
    world_from_camera: Tensor,
) -> BoxParams:
    """Ground-truth boxes as ObjectNet targets.

    Args:
        boxes: (K,) gravity-aligned world boxes.
        box2d: (K, 4) the image boxes the network sees.
        categories: (K,) indices into ``OBJECT_CATEGORIES``.
        K, world_from_camera: (K, 3, 3) and (K, 4, 4) each object's camera.
    """
    priors = size_priors(boxes.center.device, boxes.center.dtype)[categories]
    center_cam = transform_points(
        torch.linalg.inv(world_from_camera), boxes.center[:, None]
    )[:, 0]
    uv = project(center_cam[:, None], K)[:, 0]
    wh = box2d[:, 2:] - box2d[:, :2]
    offset = ((box2d[:, :2] + box2d[:, 2:]) / 2 - uv) / wh
    relative_yaw = _wrap(boxes.yaw - camera_heading(world_from_camera))
    yaw_bin, yaw_res = _bin_and_residual(
        relative_yaw, -math.pi, YAW_BIN_WIDTH, YAW_BINS
    )
    distance = center_cam.norm(dim=-1)
    distance_bin, distance_res = _bin_and_residual(
        distance, 0.0, DISTANCE_BIN_WIDTH, DISTANCE_BINS
    )
    one_hot = torch.nn.functional.one_hot
    return BoxParams(
        size_delta=boxes.size / priors - 1,
        yaw_logits=one_hot(yaw_bin, YAW_BINS).to(distance),
        yaw_residual=yaw_res[:, None].expand(-1, YAW_BINS).clone(),
        distance_logits=one_hot(distance_bin, DISTANCE_BINS).to(distance),
        distance_residual=distance_res[:, None].expand(-1, DISTANCE_BINS).clone(),
        offset=offset,
    )


def decode_boxes(
    params: BoxParams,
    box2d: Tensor,
    categories: Tensor,
    K: Tensor,
    world_from_camera: Tensor,
) -> Box3D:
    """World-frame boxes (K,) from ObjectNet outputs or encoded targets.

    Args: as :func:`encode_boxes`.
    """
    priors = size_priors(box2d.device, params.size_delta.dtype)[categories]
    # An untrained or confused net can ask for delta <= -1: keep boxes real.
    size = (1 + params.size_delta).clamp_min(MIN_SIZE_FACTOR) * priors
    rows = torch.arange(len(box2d), device=box2d.device)
    yaw_bin, distance_bin = params.yaw_bin, params.distance_bin
    relative_yaw = (
        -math.pi
        + (yaw_bin.to(size) + 0.5 + params.yaw_residual[rows, yaw_bin]) * YAW_BIN_WIDTH
    )
    distance = (
        distance_bin.to(size) + 0.5 + params.distance_residual[rows, distance_bin]
    ) * DISTANCE_BIN_WIDTH
    wh = box2d[:, 2:] - box2d[:, :2]
    uv = (box2d[:, :2] + box2d[:, 2:]) / 2 - wh * params.offset
    center_cam = ray_directions(uv[:, None], K)[:, 0] * distance[:, None]
    center = transform_points(world_from_camera, center_cam[:, None])[:, 0]
    yaw = relative_yaw + camera_heading(world_from_camera)
    return Box3D.from_yaw(center, size, yaw)
