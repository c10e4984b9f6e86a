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


def projection_matrix(K: Tensor, camera_from_world: Tensor) -> Tensor:
    """``K [R | t]`` (3, 4): homogeneous pixels of world points, for
    :func:`project_world` (one product per call instead of two)."""
    return K @ camera_from_world[..., :3, :]


def project_world(points: Tensor, projection: Tensor) -> Tensor:
    """:func:`project` of world points (..., N, 3) through a
    :func:`projection_matrix` (3, 4): pixels (..., N, 2), z clamped at 1e-6."""
    homogeneous = points @ projection[:, :3].T + projection[:, 3]
    return homogeneous[..., :2] / homogeneous[..., 2:].clamp_min(1e-6)


def ray_directions(uv: Tensor, K: Tensor) -> Tensor:
    """Unit viewing rays ``normalise(K^-1 [u, v, 1])`` for pixels (..., N, 2)."""
    ones = torch.ones_like(uv[..., :1])
    rays = torch.cat([uv, ones], dim=-1) @ torch.linalg.inv(K).transpose(-1, -2)
    return torch.nn.functional.normalize(rays, dim=-1)


MIN_DOWN = 0.02  # a ray must point down this much (unit z) to meet the floor


def floor_hits(boxes2d: Tensor, K: Tensor, world_from_camera: Tensor):
    """Where the viewing rays through the middles of boxes' bottom edges meet
    the floor (z = 0): ``(ray_cam, down, hits, distance)``, each (N, ...): the
    unit camera-frame ray, its downward world component, whether it points
    down at least ``MIN_DOWN``, and the distance along it to the floor
    (clamped to [0.1, 20] m; meaningless where it does not hit)."""
    bottom = torch.stack([(boxes2d[:, 0] + boxes2d[:, 2]) / 2, boxes2d[:, 3]], dim=1)
    ray_cam = ray_directions(bottom[:, None], K)[:, 0]
    down = -(world_from_camera[:, 2, :3] * ray_cam).sum(dim=1)
    height = world_from_camera[:, 2, 3]
    hits = down > MIN_DOWN
    distance = (height.clamp_min(0.05) / down.clamp_min(MIN_DOWN)).clamp(0.1, 20.0)
    return ray_cam, down, hits, distance


def unproject(uv: Tensor, depth: Tensor, K: Tensor) -> Tensor:
    """Pixels (..., N, 2) at z-depths (..., N) to camera-frame points (..., N, 3)."""
    ones = torch.ones_like(uv[..., :1])
    rays = torch.cat([uv, ones], dim=-1) @ torch.linalg.inv(K).transpose(-1, -2)
    return rays * depth[..., None]


def _clip_polygons(
    polygons: Tensor, counts: Tensor, normal: Tensor, offset: float
) -> tuple[Tensor, Tensor]:
    """Clip convex polygons to the half-space ``normal . p + offset >= 0``.

    One Sutherland–Hodgman step, vectorised over polygons.

    Args:
        polygons: (F, M, 3) vertices, the first ``counts[f]`` of row f valid.
        counts: (F,) vertex counts.

    Returns:
        The clipped polygons (F, M + 1, 3) and their counts (F,).
    """
    f, m, _ = polygons.shape
    index = torch.arange(m)
    following = (index[None] + 1) % counts.clamp_min(1)[:, None]  # (F, M)
    current = polygons
    after = polygons.gather(1, following[..., None].expand(f, m, 3))
    d_current = current @ normal + offset
    d_after = after @ normal + offset
    valid = index[None] < counts[:, None]
    keep = valid & (d_current >= 0)
    cross = valid & ((d_current >= 0) != (d_after >= 0))
    t = (d_current / (d_current - d_after).where(cross, torch.ones_like(d_current)))[
        ..., None
    ]
    cut = current + t * (after - current)
    # each edge emits its start (if inside) then its crossing (if any)
    emitted = torch.stack([current, cut], 2).reshape(f, 2 * m, 3)
    emit = torch.stack([keep, cross], 2).reshape(f, 2 * m)
    new_counts = emit.sum(1)
    size = max(int(new_counts.max()) if f else 0, 1)
    slot = torch.cumsum(emit, 1) - 1
    out = torch.zeros(f, size, 3, dtype=polygons.dtype)
    rows = torch.arange(f)[:, None].expand(f, 2 * m)
    out[rows[emit], slot[emit]] = emitted[emit]
    return out, new_counts


def projected_box(
    vertices_cam: Tensor,
    faces: Tensor,
    K: Tensor,
    width: int,
    height: int,
    near: float = 0.05,
) -> Tensor | None:
    """The image box of the part of a mesh the camera sees.

    Every triangle is clipped to the view frustum (the plane ``z = near`` and
    the four image borders), so the box is that of the visible-in-frame
    geometry ignoring occlusion, exactly as an amodal mask's box.

    Args:
        vertices_cam: (V, 3) camera-frame vertices. faces: (F, 3).
        K: (3, 3) intrinsics. width, height: the image size.

    Returns:
        (4,) ``(x0, y0, x1, y1)`` in pixels, or None when nothing is in view.
    """
    vertices = vertices_cam.double()
    faces = faces.long()
    k = K.double()
    zero = torch.zeros(3, dtype=torch.float64)
    z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    # u = (K0 . p) / z >= 0 and <= W, likewise v, for points in front (z > 0)
    planes = [
        (z, -near),
        (k[0], 0.0),
        (width * z - k[0], 0.0),
        (k[1], 0.0),
        (height * z - k[1], 0.0),
    ]
    normals = torch.stack([normal + zero for normal, _ in planes])  # (5, 3)
    offsets = torch.tensor([offset for _, offset in planes], dtype=torch.float64)
    vertex_inside = vertices @ normals.T + offsets >= 0  # (V, 5)
    used = faces.unique()
    if vertex_inside[used].all():  # nothing to clip
        points = vertices[used]
        return _clamped_box(project(points, k), width, height, vertices_cam.dtype)
    corner_inside = vertex_inside[faces]  # (F, 3, 5)
    whole = corner_inside.all(dim=(1, 2))
    gone = (~corner_inside).all(dim=1).any(dim=-1)
    # only triangles that straddle a plane need clipping
    polygons = vertices[faces[~whole & ~gone]]
    counts = torch.full((len(polygons),), 3)
    for normal, offset in planes:
        polygons, counts = _clip_polygons(polygons, counts, normal + zero, offset)
    inside = torch.arange(polygons.shape[1])[None] < counts[:, None]
    points = torch.cat([vertices[faces[whole].unique()], polygons[inside]])
    if len(points) == 0:
        return None
    return _clamped_box(project(points, k), width, height, vertices_cam.dtype)


def _clamped_box(uv: Tensor, width: int, height: int, dtype) -> Tensor | None:
    """The box of pixels (N, 2) clamped to the image; None if it is empty."""
    low, high = uv.amin(0), uv.amax(0)
    box = torch.stack(
        [
            low[0].clamp(0, width),
            low[1].clamp(0, height),
            high[0].clamp(0, width),
            high[1].clamp(0, height),
        ]
    ).to(dtype)
    if box[2] <= box[0] or box[3] <= box[1]:
        return None
    return box
