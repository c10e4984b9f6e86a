"""Similarity Procrustes alignment (docs/spec.md §9), as SPIN's
``compute_similarity_transform``."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass(frozen=True)
class Similarity:
    """``x -> scale * rotation @ x + translation``.

    Attributes:
        scale: (...,). rotation: (..., 3, 3). translation: (..., 3).
    """

    scale: Tensor
    rotation: Tensor
    translation: Tensor

    def apply(self, points: Tensor) -> Tensor:
        """Transform points (..., N, 3)."""
        rotated = points @ self.rotation.transpose(-1, -2)
        return self.scale[..., None, None] * rotated + self.translation[..., None, :]


def similarity_procrustes(source: Tensor, target: Tensor) -> Similarity:
    """The similarity that best maps ``source`` onto ``target`` in least squares.

    Both sets are centred; ``K = X1^T X2`` is the cross covariance, ``U S V^T``
    its SVD, a reflection is removed by the sign of ``det(U V^T)``, ``R = V Z U^T``
    and ``scale = trace(R K) / ||X1||^2``.

    Args:
        source: (..., N, 3). target: (..., N, 3).

    Returns:
        The batched Similarity; ``.apply(source)`` is the aligned source.
        Computed in at least float32, also under autocast.
    """
    dtype = torch.promote_types(source.dtype, torch.float32)
    with torch.autocast(source.device.type, enabled=False):
        return _similarity(source.to(dtype), target.to(dtype))


def _similarity(source: Tensor, target: Tensor) -> Similarity:
    mu_source = source.mean(dim=-2, keepdim=True)
    mu_target = target.mean(dim=-2, keepdim=True)
    x1, x2 = source - mu_source, target - mu_target
    variance = (x1**2).sum(dim=(-1, -2))
    k = x1.transpose(-1, -2) @ x2
    u, _, vh = torch.linalg.svd(k)
    v = vh.transpose(-1, -2)
    z = torch.eye(3, dtype=source.dtype, device=source.device).expand_as(k).clone()
    z[..., 2, 2] = torch.sign(torch.linalg.det(u @ vh))
    rotation = v @ z @ u.transpose(-1, -2)
    scale = (rotation @ k).diagonal(dim1=-2, dim2=-1).sum(-1) / variance
    translation = (
        mu_target[..., 0, :]
        - scale[..., None] * (mu_source @ rotation.transpose(-1, -2))[..., 0, :]
    )
    return Similarity(scale, rotation, translation)
