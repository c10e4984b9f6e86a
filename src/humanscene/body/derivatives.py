"""How a posed body changes with its shape parameters."""

from __future__ import annotations

import torch
from torch import Tensor


def shape_derivatives(
    body, pose: Tensor, shape: Tensor, transl: Tensor, step: float = 0.02
) -> tuple[Tensor, Tensor]:
    """The change of each vertex and joint per unit of each shape parameter,
    by forward differences of ``step`` (one batched body-model call).

    Args:
        body: a :class:`~humanscene.body.BodyModel`.
        pose: (B, J, 3, 3); shape: (B, S); transl: (B, 3), as the body takes.

    Returns:
        vertices (B, V, 3, S) and joints (B, 24, 3, S), float32.
    """
    count, dims = shape.shape
    shapes = shape.float()[:, None].repeat(1, dims + 1, 1)  # (B, S + 1, S)
    shapes[:, 1:] += step * torch.eye(dims)
    with torch.no_grad(), torch.autocast(shape.device.type, enabled=False):
        out = body(
            pose.float().repeat_interleave(dims + 1, 0),
            shapes.reshape(-1, dims),
            transl.float().repeat_interleave(dims + 1, 0),
        )

    def derivative(points: Tensor) -> Tensor:
        points = points.float().view(count, dims + 1, *points.shape[1:])
        return ((points[:, 1:] - points[:, :1]) / step).permute(0, 2, 3, 1)

    return derivative(out.vertices), derivative(out.joints)
