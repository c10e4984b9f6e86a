"""Pose and mesh errors in millimetres (docs/spec.md §9). Inputs in metres."""

from __future__ import annotations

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
