"""Rotation representations. Matrices act on column vectors: ``x' = R @ x``."""

from __future__ import annotations

import roma
import torch
from torch import Tensor


def rot6d_to_matrix(x: Tensor) -> Tensor:
    """6D rotation (Zhou et al. 2019, HMR/CLIFF layout) to a rotation matrix.

    The 6 numbers are the first two columns of the matrix, read row-major from a
    (3, 2) array; Gram–Schmidt makes them orthonormal and the cross product
    gives the third column.

    Args:
        x: (..., 6).

    Returns:
        (..., 3, 3) rotation matrices.
    """
    a = x.reshape(*x.shape[:-1], 3, 2)
    b1 = torch.nn.functional.normalize(a[..., 0], dim=-1)
    a2 = a[..., 1]
    b2 = torch.nn.functional.normalize(
        a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1
    )
    b3 = torch.linalg.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_rot6d(rotation: Tensor) -> Tensor:
    """Inverse of :func:`rot6d_to_matrix`: (..., 3, 3) -> (..., 6)."""
    return rotation[..., :, :2].reshape(*rotation.shape[:-2], 6)


def axis_angle_to_matrix(axis_angle: Tensor) -> Tensor:
    """Rotation vectors (..., 3), angle in radians, to matrices (..., 3, 3)."""
    return roma.rotvec_to_rotmat(axis_angle)


def matrix_to_axis_angle(rotation: Tensor) -> Tensor:
    """Rotation matrices (..., 3, 3) to rotation vectors (..., 3)."""
    return roma.rotmat_to_rotvec(rotation)


def _axis_rotation(angle: Tensor, axis: int) -> Tensor:
    angle = torch.as_tensor(angle)
    if not angle.is_floating_point():
        angle = angle.to(torch.get_default_dtype())
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(c), torch.zeros_like(c)
    if axis == 0:
        rows = (one, zero, zero, zero, c, -s, zero, s, c)
    elif axis == 1:
        rows = (c, zero, s, zero, one, zero, -s, zero, c)
    else:
        rows = (c, -s, zero, s, c, zero, zero, zero, one)
    return torch.stack(rows, dim=-1).unflatten(-1, (3, 3))  # one stack: fewer ops


def rotation_x(angle: Tensor) -> Tensor:
    """Right-handed rotation about x by ``angle`` (...,) -> (..., 3, 3)."""
    return _axis_rotation(angle, 0)


def rotation_y(angle: Tensor) -> Tensor:
    """Right-handed rotation about y by ``angle`` (...,) -> (..., 3, 3)."""
    return _axis_rotation(angle, 1)


def rotation_z(yaw: Tensor) -> Tensor:
    """``Rz(yaw)``: right-handed rotation about z (...,) -> (..., 3, 3)."""
    return _axis_rotation(yaw, 2)


def yaw_of(rotation: Tensor) -> Tensor:
    """The yaw of a gravity-aligned rotation ``Rz(yaw)``: (..., 3, 3) -> (...,)."""
    return torch.atan2(rotation[..., 1, 0], rotation[..., 0, 0])


def rotation_error(rotation: Tensor) -> Tensor:
    """How far (..., 3, 3) matrices are from rotations: max of |R^T R - I|, |det-1|."""
    eye = torch.eye(3, dtype=rotation.dtype, device=rotation.device)
    orth = (rotation.transpose(-1, -2) @ rotation - eye).abs().amax(dim=(-1, -2))
    rows = rotation.unbind(-2)  # det as the rows' triple product (LAPACK's is slower)
    det = (torch.linalg.cross(rows[0], rows[1]) * rows[2]).sum(-1)
    return torch.maximum(orth, (det - 1).abs())
