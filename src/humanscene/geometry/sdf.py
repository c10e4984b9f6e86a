"""Signed distances of points to oriented boxes (analytic) and triangle meshes,
and vertical distances down to them. Positive outside, negative inside, metres.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from humanscene.geometry.boxes import Box3D


def _to_box_frame(points: Tensor, boxes: Box3D) -> Tensor:
    """Points (..., N, 3) in the frames of boxes (..., M): (..., N, M, 3)."""
    if points.dim() == 2 and boxes.center.dim() == 2:  # one matrix product
        count = boxes.center.shape[0]
        axes = boxes.rotation.permute(1, 0, 2).reshape(3, 3 * count)
        shift = (boxes.center[:, None, :] @ boxes.rotation)[:, 0, :]
        return (points @ axes).view(-1, count, 3) - shift
    offset = points[..., :, None, :] - boxes.center[..., None, :, :]
    return (offset[..., None, :] @ boxes.rotation[..., None, :, :, :])[..., 0, :]


def box_signed_distance(points: Tensor, boxes: Box3D) -> Tensor:
    """Exact signed distance of every point to every box.

    Args:
        points: (..., N, 3).
        boxes: batch shape (..., M), broadcastable with the points' batch.

    Returns:
        (..., N, M) signed distances; differentiable in points and boxes.
    """
    q = _to_box_frame(points, boxes).abs() - boxes.size[..., None, :, :] / 2
    outside = torch.linalg.vector_norm(q.clamp_min(0), dim=-1)
    inside = q.amax(dim=-1).clamp_max(0)
    return outside + inside


def raised_box_signed_distance(points: Tensor, boxes: Box3D, rises: Tensor) -> Tensor:
    """:func:`box_signed_distance` of points (N, 3) raised by each of
    ``rises`` (G,) metres to upright boxes (M,) (turned about z alone, as
    furniture is): (G, N, M). The horizontal part is computed once, only the
    vertical one per rise."""
    local = _to_box_frame(points, boxes)  # (N, M, 3)
    half = boxes.size / 2
    q = local[..., :2].abs() - half[:, :2]  # (N, M, 2)
    flat = q.clamp_min(0).square().sum(-1)
    side = q.amax(-1)
    qz = (local[..., 2] + rises[:, None, None]).abs() - half[:, 2]  # (G, N, M)
    outside = (flat + qz.clamp_min(0).square()).sqrt()
    return outside + torch.maximum(side, qz).clamp_max(0)


def box_distance_below(points: Tensor, boxes: Box3D) -> Tensor:
    """Distance straight down (-z) from each point to each box, by the slab method.

    Args:
        points: (N, 3).
        boxes: batch shape (M,).

    Returns:
        (N, M): 0 where the point is inside the box, ``inf`` where the
        downward ray misses it.
    """
    origin = _to_box_frame(points, boxes)  # (N, M, 3)
    down = -boxes.rotation[:, 2, :]  # world -z in each box frame, (M, 3)
    half = boxes.size / 2
    parallel = down.abs() < 1e-12
    safe = torch.where(parallel, torch.ones_like(down), down)
    t1, t2 = (-half - origin) / safe, (half - origin) / safe
    inf = torch.full_like(t1, float("inf"))
    within = (origin.abs() <= half).expand_as(t1)
    t_low = torch.where(parallel, torch.where(within, -inf, inf), torch.minimum(t1, t2))
    t_high = torch.where(
        parallel, torch.where(within, inf, -inf), torch.maximum(t1, t2)
    )
    t_near, t_far = t_low.amax(-1), t_high.amin(-1)
    hit = (t_near <= t_far) & (t_far >= 0)
    return torch.where(hit, t_near.clamp_min(0), torch.full_like(t_near, float("inf")))


def mesh_signed_distance(
    points: Tensor | np.ndarray,
    vertices: Tensor | np.ndarray,
    faces: Tensor | np.ndarray,
) -> Tensor:
    """Signed distance of points to a closed triangle mesh.

    The distance is exact (libigl's AABB tree); the sign comes from the
    generalised winding number, which stays right for meshes made of several
    overlapping closed parts (where ray parity, e.g. trimesh ``contains``,
    fails). Inside overlapping parts the magnitude is the distance to the
    nearest surface of any part, a lower bound of the depth. Not differentiable.

    Args:
        points: (N, 3).
        vertices: (V, 3) mesh vertices.
        faces: (F, 3) vertex indices.

    Returns:
        (N,) float64 signed distances.
    """
    import igl  # with trimesh, loaded only where a mesh is measured

    p = np.ascontiguousarray(_numpy(points), dtype=np.float64)
    v = np.ascontiguousarray(_numpy(vertices), dtype=np.float64)
    f = np.ascontiguousarray(_numpy(faces), dtype=np.int64)
    if len(p) == 0:
        return torch.zeros(0, dtype=torch.float64)
    distance = igl.signed_distance(
        p, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_WINDING_NUMBER
    )[0]
    return torch.from_numpy(np.asarray(distance, dtype=np.float64))


def mesh_distance_below(
    points: Tensor | np.ndarray,
    vertices: Tensor | np.ndarray,
    faces: Tensor | np.ndarray,
) -> Tensor:
    """Distance straight down (-z) from each point to a mesh (ray cast, embree).

    Args:
        points: (N, 3). vertices: (V, 3). faces: (F, 3).

    Returns:
        (N,) float64 distances, ``inf`` where the ray misses the mesh.
    """
    import trimesh  # its import takes most of a second; only meshes need it

    mesh = trimesh.Trimesh(_numpy(vertices), _numpy(faces), process=False)
    origins = np.asarray(_numpy(points), dtype=np.float64)
    directions = np.tile([0.0, 0.0, -1.0], (len(origins), 1))
    locations, ray_index, _ = mesh.ray.intersects_location(
        origins, directions, multiple_hits=False
    )
    distance = np.full(len(origins), np.inf)
    if len(ray_index):
        distance[ray_index] = origins[ray_index, 2] - locations[:, 2]
    return torch.from_numpy(distance)


def _numpy(x: Tensor | np.ndarray) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, Tensor) else np.asarray(x)
