"""Image boxes ``(x0, y0, x1, y1)`` in pixels and the camera quantities read
with them: box centres and sizes, the focal length, offsets from the principal
point."""

from __future__ import annotations

from torch import Tensor


def box_centre(boxes: Tensor) -> Tensor:
    """Centres (..., 2) of boxes (..., 4)."""
    return (boxes[..., :2] + boxes[..., 2:]) / 2


def box_size(boxes: Tensor) -> Tensor:
    """Widths and heights (..., 2) of boxes (..., 4)."""
    return boxes[..., 2:] - boxes[..., :2]


def focal_length(K: Tensor) -> Tensor:
    """(...,) the mean of fx and fy of intrinsics (..., 3, 3)."""
    return (K[..., 0, 0] + K[..., 1, 1]) / 2


def from_principal_point(uv: Tensor, K: Tensor) -> Tensor:
    """Pixels (..., 2) relative to the principal point of intrinsics (..., 3, 3)."""
    return uv - K[..., :2, 2]
