"""Frame changes and pinhole projection.

Frames: the camera frame is OpenCV's (x right, y down, z forward); the world
frame has z up, the floor at z = 0, metres. ``world_from_camera`` (4, 4) maps
camera coordinates to world coordinates (PROX's cam2world).
"""

from __future__ import annotations

import torch
from torch import Tensor


def transform_points(transform: Tensor, points: Tensor) -> Tensor:
    """Apply rigid transforms (..., 4, 4) to points (..., N, 3) -> (..., N, 3)."""
    rotation = transform[..., :3, :3]
    translation = transform[..., None, :3, 3]
    return points @ rotation.transpose(-1, -2) + translation


def invert_rigid(transform: Tensor) -> Tensor:
    """Inverse of rigid transforms (..., 4, 4), by transposing the rotation."""
    rotation_t = transform[..., :3, :3].transpose(-1, -2)
    translation = -(rotation_t @ transform[..., :3, 3:])
    inverse = torch.zeros_like(transform)
    inverse[..., :3, :3] = rotation_t
    inverse[..., :3, 3:] = translation
    inverse[..., 3, 3] = 1
    return inverse


def camera_to_world(points_cam: Tensor, world_from_camera: Tensor) -> Tensor:
    """Camera-frame points (..., N, 3) to the world frame."""
    return transform_points(world_from_camera, points_cam)


def world_to_camera(points_world: Tensor, world_from_camera: Tensor) -> Tensor:
    """World-frame points (..., N, 3) to the camera frame."""
    return transform_points(invert_rigid(world_from_camera), points_world)


def project(points_cam: Tensor, K: Tensor) -> Tensor:
    """Pinhole projection of camera-frame points (..., N, 3) to pixels (..., N, 2).

    Points must lie in front of the camera (z > 0); z is clamped at 1e-6.
    """
    homogeneous = points_cam @ K.transpose(-1, -2)
    return homogeneous[..., :2] / homogeneous[..., 2:].clamp_min(1e-6)


def ray_directions(uv: Tensor, K: Tensor) -> Tensor:
    """Unit viewing rays ``normalise(K^-1 [u, v, 1])`` for pixels (..., N, 2)."""
    ones = torch.ones_like(uv[..., :1])
    rays = torch.cat([uv, ones], dim=-1) @ torch.linalg.inv(K).transpose(-1, -2)
    return torch.nn.functional.normalize(rays, dim=-1)


def unproject(uv: Tensor, depth: Tensor, K: Tensor) -> Tensor:
    """Pixels (..., N, 2) at z-depths (..., N) to camera-frame points (..., N, 3)."""
    ones = torch.ones_like(uv[..., :1])
    rays = torch.cat([uv, ones], dim=-1) @ torch.linalg.inv(K).transpose(-1, -2)
    return rays * depth[..., None]
