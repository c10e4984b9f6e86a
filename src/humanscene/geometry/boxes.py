"""Oriented 3D boxes (batched) and the paper's per-plane PCA box of a point set."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import torch
from torch import Tensor

from humanscene.geometry.rotations import (
    rotation_x,
    rotation_y,
    rotation_z,
    yaw_of,
)

# docs/spec.md §1: top face (z = +1) counter-clockwise seen from above from (+,+), then
# the bottom face in the same order.
CORNER_SIGNS = torch.tensor(
    [
        [1, 1, 1],
        [-1, 1, 1],
        [-1, -1, 1],
        [1, -1, 1],
        [1, 1, -1],
        [-1, 1, -1],
        [-1, -1, -1],
        [1, -1, -1],
    ],
    dtype=torch.float64,
)
# The box surface as 12 outward-facing triangles over the corners above.
BOX_FACES = torch.tensor(
    [
        [0, 1, 2], [0, 2, 3],  # top
        [4, 6, 5], [4, 7, 6],  # bottom
        [0, 3, 7], [0, 7, 4],  # +x
        [1, 5, 6], [1, 6, 2],  # -x
        [0, 4, 5], [0, 5, 1],  # +y
        [3, 2, 6], [3, 6, 7],  # -y
    ]
)  # fmt: skip
# docs/spec.md §1: outward face normals +x, -x, +y, -y, +z, -z as signed box axes.
FACE_AXES = (0, 0, 1, 1, 2, 2)
FACE_SIGNS = torch.tensor([1, -1, 1, -1, 1, -1], dtype=torch.float64)


@functools.cache
def _corner_signs(dtype: torch.dtype, device: torch.device) -> Tensor:
    """``CORNER_SIGNS`` in a dtype and on a device, converted once."""
    return CORNER_SIGNS.to(dtype=dtype, device=device)


@dataclass(frozen=True)
class Box3D:
    """A batch of oriented boxes.

    Attributes:
        center: (..., 3) box centres.
        size: (..., 3) full extents along the box's own axes.
        rotation: (..., 3, 3) box axes as columns (box frame to parent frame).
    """

    center: Tensor
    size: Tensor
    rotation: Tensor

    def __post_init__(self) -> None:
        batch = self.center.shape[:-1]
        if (
            self.center.shape[-1:] != (3,)
            or self.size.shape != self.center.shape
            or self.rotation.shape != (*batch, 3, 3)
        ):
            raise ValueError(
                "Box3D needs center (..., 3), size (..., 3) and rotation "
                f"(..., 3, 3) with one batch shape; got {tuple(self.center.shape)}, "
                f"{tuple(self.size.shape)}, {tuple(self.rotation.shape)}"
            )

    @classmethod
    def from_yaw(cls, center: Tensor, size: Tensor, yaw: Tensor) -> Box3D:
        """Gravity-aligned boxes, ``rotation = Rz(yaw)``: (..., 3), (..., 3), (...)."""
        center = torch.as_tensor(center)
        size = torch.as_tensor(size, dtype=center.dtype)
        yaw = torch.as_tensor(yaw, dtype=center.dtype)
        return cls(center, size, rotation_z(yaw))

    @property
    def batch_shape(self) -> torch.Size:
        return self.center.shape[:-1]

    def __len__(self) -> int:
        if not self.batch_shape:
            raise TypeError("len() of an unbatched Box3D")
        return self.batch_shape[0]

    def __getitem__(self, index) -> Box3D:
        if not isinstance(index, tuple):
            index = (index,)
        return Box3D(
            self.center[(*index, Ellipsis, slice(None))],
            self.size[(*index, Ellipsis, slice(None))],
            self.rotation[(*index, Ellipsis, slice(None), slice(None))],
        )

    @property
    def yaw(self) -> Tensor:
        """(...,) yaw about z, meaningful for gravity-aligned boxes."""
        return yaw_of(self.rotation)

    @property
    def volume(self) -> Tensor:
        """(...,) volumes."""
        return self.size.prod(-1)

    def corners(self) -> Tensor:
        """(..., 8, 3) corners in the order of docs/spec.md §1."""
        signs = _corner_signs(self.center.dtype, self.center.device)
        local = signs * (self.size[..., None, :] / 2)
        return local @ self.rotation.transpose(-1, -2) + self.center[..., None, :]

    def face_normals(self) -> Tensor:
        """(..., 6, 3) outward unit normals ``+x, -x, +y, -y, +z, -z``."""
        axes = self.rotation.transpose(-1, -2)[..., FACE_AXES, :]
        return axes * FACE_SIGNS.to(self.center)[:, None]

    def transform(self, transform: Tensor) -> Box3D:
        """Boxes under a rigid transform (4, 4) or (..., 4, 4)."""
        rotation = transform[..., :3, :3]
        center = (rotation @ self.center[..., None])[..., 0] + transform[..., :3, 3]
        return Box3D(center, self.size.expand_as(center), rotation @ self.rotation)

    def to(self, *args, **kwargs) -> Box3D:
        return Box3D(
            self.center.to(*args, **kwargs),
            self.size.to(*args, **kwargs),
            self.rotation.to(*args, **kwargs),
        )

    def detach(self) -> Box3D:
        return Box3D(self.center.detach(), self.size.detach(), self.rotation.detach())

    @staticmethod
    def cat(boxes: Sequence[Box3D], dim: int = 0) -> Box3D:
        """Concatenate batched boxes along a batch dimension."""
        if dim < 0:
            raise ValueError("Box3D.cat takes a non-negative batch dim")
        return Box3D(
            torch.cat([b.center for b in boxes], dim),
            torch.cat([b.size for b in boxes], dim),
            torch.cat([b.rotation for b in boxes], dim),
        )

    @staticmethod
    def stack(boxes: Sequence[Box3D], dim: int = 0) -> Box3D:
        """Stack boxes of one batch shape into a new leading batch dimension;
        no boxes give an empty batch of shape (0,)."""
        if dim < 0:
            raise ValueError("Box3D.stack takes a non-negative batch dim")
        if not boxes:
            empty = torch.zeros(0, 3)
            return Box3D(empty, empty.clone(), torch.zeros(0, 3, 3))
        return Box3D(
            torch.stack([b.center for b in boxes], dim),
            torch.stack([b.size for b in boxes], dim),
            torch.stack([b.rotation for b in boxes], dim),
        )


def _principal_angle(s_uu: Tensor, s_vv: Tensor, s_uv: Tensor) -> Tensor:
    """Angle of the first principal axis of a 2D covariance, with finite gradients.

    ``0.5 * atan2(2 S_uv, S_uu - S_vv)``; where the covariance is isotropic the
    angle is undefined and taken as 0 (the double ``where`` keeps the gradient
    finite there).
    """
    y, x = 2 * s_uv, s_uu - s_vv
    scale = (s_uu + s_vv).detach() ** 2
    isotropic = (x * x + y * y) <= 1e-12 * scale + torch.finfo(x.dtype).tiny
    x = torch.where(isotropic, torch.ones_like(x), x)
    y = torch.where(isotropic, torch.zeros_like(y), y)
    return 0.5 * torch.atan2(y, x)


def segment_box(vertices: Tensor, method: Literal["plane", "pca"] = "plane") -> Box3D:
    """The oriented box of a point set, as the paper builds body-segment boxes.

    ``"plane"`` (paper, docs/spec.md §3): for each axis a, project the points on
    the plane perpendicular to a and take the first principal direction's angle
    ``theta_a = 0.5 * atan2(2 S_uv, S_uu - S_vv)``, with the plane coordinates
    (u, v) = (y, z), (z, x), (x, y) for a = x, y, z (so theta_a is a right-handed
    angle about a). All three angles come from the same centred points; then
    ``R = Rz(theta_z) Ry(theta_y) Rx(theta_x)``, the points are expressed in that
    frame, ``size = max - min`` and the centre is the midpoint mapped back.
    ``"pca"``: the axes are the eigenvectors of the 3x3 covariance instead.

    Differentiable from the vertices to the box (and so to its corners).

    Args:
        vertices: (..., N, 3) points, N >= 2.
        method: ``"plane"`` (default) or ``"pca"``.

    Returns:
        Box3D with batch shape (...).
    """
    mean = vertices.mean(dim=-2, keepdim=True)
    centred = vertices - mean
    cov = centred.transpose(-1, -2) @ centred / vertices.shape[-2]
    if method == "plane":
        # (u, v) index pairs for the planes perpendicular to x, y, z.
        angles = [
            _principal_angle(cov[..., u, u], cov[..., v, v], cov[..., u, v])
            for u, v in ((1, 2), (2, 0), (0, 1))
        ]
        rotation = rotation_z(angles[2]) @ rotation_y(angles[1]) @ rotation_x(angles[0])
    elif method == "pca":
        _, rotation = torch.linalg.eigh(cov)
        rotation = rotation.flip(-1)  # largest variance first
        det = torch.linalg.det(rotation)
        rotation = torch.cat(
            [rotation[..., :2], rotation[..., 2:] * det[..., None, None]], dim=-1
        )
    else:
        raise ValueError(f"segment_box method must be 'plane' or 'pca'; got {method!r}")
    local = centred @ rotation
    low, high = local.amin(dim=-2), local.amax(dim=-2)
    midpoint = ((low + high) / 2)[..., None]
    center = mean[..., 0, :] + (rotation @ midpoint)[..., 0]
    return Box3D(center, high - low, rotation)
