"""RelationNet (Hu et al. 2018, as Total3D uses it): each element's appearance
feature attends to the others', weighted by their 2D box geometry (docs/spec.md §6)."""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

GEOMETRY_DIM = 64  # 4 box relations x 16 sine/cosine channels


def box_relations(boxes: Tensor) -> Tensor:
    """The 4 numbers relating every ordered pair (m, n) of image boxes.

    ``((cx_n - cx_m) / w_m, (cy_n - cy_m) / h_m, log(w_n / w_m), log(h_n / h_m))``

    Args:
        boxes: (K, 4) ``(x0, y0, x1, y1)``.

    Returns:
        (K, K, 4), entry [m, n] for the pair (m, n).
    """
    size = (boxes[:, 2:] - boxes[:, :2]).clamp_min(1e-3)
    center = (boxes[:, :2] + boxes[:, 2:]) / 2
    offset = (center[None, :, :] - center[:, None, :]) / size[:, None, :]
    scale = torch.log(size[None, :, :] / size[:, None, :])
    return torch.cat([offset, scale], dim=-1)


def sinusoid_encoding(values: Tensor, channels: int = 16) -> Tensor:
    """Sine/cosine encoding of each number to ``channels``: (..., F) -> (..., 16 F).

    Frequencies ``exp(-2 i ln(1e4) / 16)``, i = 0..7 (docs/spec.md §6).
    """
    half = channels // 2
    i = torch.arange(half, dtype=values.dtype, device=values.device)
    frequencies = torch.exp(-2 * i * math.log(1e4) / channels)
    angles = values[..., None] * frequencies
    return torch.cat([angles.sin(), angles.cos()], dim=-1).flatten(-2)


class RelationNet(nn.Module):
    """Multi-head geometric attention between the elements of each frame.

    For head h: ``g_mn = max(FC(64 -> 16)(pair encoding), 1e-6)[h]``,
    ``w_mn = softmax_m(log g_mn + k_m . q_n / sqrt(key_dim))``, and the output
    for n sums ``w_mn`` times the h-th group of m's appearance feature; the
    groups are concatenated and mapped by a grouped 1x1 affine. Elements attend
    only within their own frame (``groups``).

    Args:
        feature_dim: D, the appearance feature size (2048).
        heads: number of heads (16); D must divide by it.
        key_dim: key and query width (64).
    """

    def __init__(
        self, feature_dim: int = 2048, heads: int = 16, key_dim: int = 64
    ) -> None:
        super().__init__()
        if feature_dim % heads:
            raise ValueError(f"feature_dim {feature_dim} must divide by heads {heads}")
        self.heads, self.key_dim = heads, key_dim
        self.geometry = nn.Linear(GEOMETRY_DIM, heads)
        self.keys = nn.Linear(feature_dim, heads * key_dim)
        self.queries = nn.Linear(feature_dim, heads * key_dim)
        self.output = nn.Conv1d(feature_dim, feature_dim, 1, groups=heads)

    def forward(self, features: Tensor, boxes: Tensor, groups: Tensor) -> Tensor:
        """Relation features (K, D) for appearance features (K, D), boxes (K, 4)
        and the frame index of each element (K,)."""
        k = len(features)
        geometry = sinusoid_encoding(
            box_relations(boxes.to(features.dtype))
        )  # (K, K, 64)
        g = self.geometry(geometry).clamp_min(1e-6)  # (K, K, heads)
        keys = self.keys(features).view(k, self.heads, self.key_dim)
        queries = self.queries(features).view(k, self.heads, self.key_dim)
        similarity = torch.einsum("mhd,nhd->mnh", keys, queries) / math.sqrt(
            self.key_dim
        )
        logits = torch.log(g) + similarity
        same_frame = groups[:, None] == groups[None, :]
        logits = logits.masked_fill(~same_frame[..., None], float("-inf"))
        weights = torch.softmax(logits, dim=0)  # over m, for each n and head
        values = features.view(k, self.heads, -1)  # (K, heads, D / heads)
        out = torch.einsum("mnh,mhc->nhc", weights, values).reshape(k, -1)
        return self.output(out[:, :, None])[:, :, 0]
