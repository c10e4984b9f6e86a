"""Pose and mesh errors in millimetres (docs/spec.md §9). Inputs in metres."""

from __future__ import annotations

import torch
from torch import Tensor

from humanscene.geometry.procrustes import similarity_procrustes


def _mean_l2_mm(pred: Tensor, gt: Tensor) -> Tensor:
    if pred.shape != gt.shape or pred.shape[-1] != 3:
        raise ValueError(
            f"pred and gt must be (..., N, 3) of one shape; got {tuple(pred.shape)} "
            f"and {tuple(gt.shape)}"
        )
    return 1000.0 * (pred - gt).norm(dim=-1).mean(dim=-1)


def mpjpe(pred: Tensor, gt: Tensor) -> Tensor:
    """Mean per-joint position error, no root alignment: (..., J, 3) x2 -> (...) mm."""
    return _mean_l2_mm(pred, gt)


def v2v(pred: Tensor, gt: Tensor) -> Tensor:
    """Mean vertex-to-vertex error, no root alignment: (..., V, 3) x2 -> (...) mm."""
    return _mean_l2_mm(pred, gt)


def pa_mpjpe(pred: Tensor, gt: Tensor) -> Tensor:
    """MPJPE after a similarity Procrustes alignment of pred onto gt, mm."""
    return _mean_l2_mm(similarity_procrustes(pred, gt).apply(pred), gt)


def pa_v2v(pred: Tensor, gt: Tensor) -> Tensor:
    """V2V after a similarity Procrustes alignment of pred onto gt, mm."""
    return _mean_l2_mm(similarity_procrustes(pred, gt).apply(pred), gt)


HIPS, KNEES, PELVIS = (1, 2), (4, 5), 0  # SMPL joint indices


def thigh_elevation(joints: Tensor, up: Tensor) -> Tensor:
    """Degrees (..., 2) of each thigh (hip to knee, SMPL joints (..., 24, 3))
    above the plane normal to ``up`` (..., 3): 0 sitting, -90 standing."""
    thighs = joints[..., KNEES, :] - joints[..., HIPS, :]
    along = (thighs * up[..., None, :]).sum(-1) / thighs.norm(dim=-1).clamp_min(1e-9)
    return torch.rad2deg(torch.asin(along.clamp(-1.0, 1.0)))


def thigh_error(pred: Tensor, gt: Tensor, up: Tensor) -> Tensor:
    """Mean absolute error (...) of the two thighs' elevation, degrees."""
    return (thigh_elevation(pred, up) - thigh_elevation(gt, up)).abs().mean(-1)


def pelvis_height_error(pred: Tensor, gt: Tensor, up: Tensor) -> Tensor:
    """The predicted pelvis's height (...) over the true one along ``up``, m."""
    return ((pred[..., PELVIS, :] - gt[..., PELVIS, :]) * up).sum(-1)
