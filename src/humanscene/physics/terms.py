"""Differentiable physical terms (docs/spec.md §13), closed form and batched.

Furniture is the union of its parts' boxes (a template piece's parts, kept as
fractions of the object's box so they follow its size); the floor is the
plane z = ``floor_z``, solid below. Distances are metres, positive outside.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from humanscene.constants import CONTACT_SEGMENTS
from humanscene.furniture import template_furniture
from humanscene.geometry.boxes import CORNER_SIGNS, Box3D
from humanscene.geometry.sdf import (
    box_distance_below,
    box_signed_distance,
    raised_box_signed_distance,
)


@dataclass
class PartLayout:
    """Where each object's parts sit in its box.

    Attributes:
        owner: (K,) the object each part belongs to.
        center: (K, 3) part centres over the object's size (object frame).
        size: (K, 3) part sizes over the object's size.
    """

    owner: Tensor
    center: Tensor
    size: Tensor

    @classmethod
    def from_objects(cls, objects: Sequence) -> PartLayout:
        """From scene objects' ``params["parts"]``; an object without parts
        is one part filling its box."""
        owner, center, size = [], [], []
        for k, obj in enumerate(objects):
            extent = obj.box.size.double()
            parts = (obj.params or {}).get("parts") or [
                {"center": [0.0, 0.0, 0.0], "size": extent.tolist()}
            ]
            for part in parts:
                owner.append(k)
                center.append(
                    torch.tensor(part["center"], dtype=torch.float64) / extent
                )
                size.append(torch.tensor(part["size"], dtype=torch.float64) / extent)
        if not owner:
            empty = torch.zeros(0, 3, dtype=torch.float64)
            return cls(torch.zeros(0, dtype=torch.long), empty, empty)
        return cls(torch.tensor(owner), torch.stack(center), torch.stack(size))

    @classmethod
    def from_templates(cls, categories: Sequence[str]) -> PartLayout:
        """The parts of each category's template piece
        (:func:`~humanscene.furniture.template_furniture`): what the
        Reconstructor's objects are made of, known before their meshes."""
        layouts = [_template_layout(category) for category in categories]
        if not layouts:
            return cls.from_objects([])
        owner = torch.cat(
            [torch.full((len(c),), k) for k, (c, _) in enumerate(layouts)]
        )
        return cls(
            owner,
            torch.cat([c for c, _ in layouts]),
            torch.cat([s for _, s in layouts]),
        )

    def boxes(self, objects: Box3D) -> Box3D:
        """The parts as world boxes (K,) of objects (M,)."""
        size = objects.size[self.owner]
        rotation = objects.rotation[self.owner]
        local = (self.center.to(size) * size)[..., None]
        center = objects.center[self.owner] + (rotation @ local)[..., 0]
        return Box3D(center, self.size.to(size) * size, rotation)


@functools.cache
def _template_layout(category: str) -> tuple[Tensor, Tensor]:
    """A template piece's part centres and sizes over its box's size (the
    same for every size it is stretched to)."""
    piece = template_furniture(category, np.ones(3))
    center = torch.tensor(np.stack([p.center for p in piece.parts]))
    size = torch.tensor(np.stack([p.size for p in piece.parts]))
    return center, size


def raised_distances(
    points: Tensor, rises: Tensor, parts: Box3D | None
) -> tuple[Tensor, Tensor | None]:
    """Points (P, N, 3) raised by each of ``rises`` (G,) metres: their
    heights over the floor (G, P, N) and their signed distances to the
    nearest of the upright parts (G, P, N; None without parts)."""
    heights = points[None, ..., 2] + rises[:, None, None]
    if parts is None or not len(parts):
        return heights, None
    to_parts = raised_box_signed_distance(points.reshape(-1, 3), parts, rises)
    return heights, to_parts.amin(-1).view(heights.shape)


def scene_distance(points: Tensor, parts: Box3D | None, floor_z: float = 0.0) -> Tensor:
    """Signed distance of points (..., N, 3) to the parts (K,) and the floor:
    (..., N)."""
    distance = points[..., 2] - floor_z
    if parts is not None and len(parts):
        to_parts = box_signed_distance(points.reshape(-1, 3), parts).amin(dim=-1)
        distance = torch.minimum(distance, to_parts.view(distance.shape))
    return distance


def scene_drop(points: Tensor, parts: Box3D | None, floor_z: float = 0.0) -> Tensor:
    """How far points (..., N, 3) move straight down to meet the parts (K,) or
    the floor: (..., N); for a point inside one, its signed distance
    (negative) as :func:`scene_distance` gives it. Where the nearest surface
    is a side (a foot beside a cabinet), this is the floor's or a top's
    distance below, not the side's."""
    distance = scene_distance(points, parts, floor_z)
    drop = points[..., 2] - floor_z
    if parts is not None and len(parts):
        below = box_distance_below(points.reshape(-1, 3), parts).amin(dim=-1)
        drop = torch.minimum(drop, below.view(drop.shape))
    return torch.where(distance < 0, distance, drop)


def penetration(distance: Tensor, tolerance: float = 0.0) -> Tensor:
    """Sum of squared depths beyond ``tolerance`` over the last dimension."""
    return (-(distance + tolerance)).clamp_min(0).square().sum(dim=-1)


def robust_gap(distance: Tensor, sigma: float) -> Tensor:
    """Geman-McClure ``d^2 / (d^2 + sigma^2)``: pulls what is near, ignores
    what is far (PROX's contact term)."""
    squared = distance.square()
    return squared / (squared + sigma**2)


SEGMENT_SAMPLES = 60  # vertices per contact segment in the contact terms


def sample_vertices(
    count: int, vertices: int, segments: dict[str, Tensor] | None
) -> Tensor:
    """Indices of about ``count`` spread vertices and up to ``SEGMENT_SAMPLES``
    of each contact segment's."""
    spread = torch.arange(0, vertices, max(1, vertices // count))
    segments = segments or {}
    parts = [v[:: max(1, len(v) // SEGMENT_SAMPLES)] for v in segments.values()]
    return torch.unique(torch.cat([spread, *parts]))


def segment_rows(sampled: Tensor, segments: dict[str, Tensor]) -> Tensor:
    """(7, S): per segment, rows of ``sampled`` that hold its vertices
    (repeated to one length). By numpy: a quarter of torch's time."""
    sampled = sampled.cpu().numpy()
    position = np.full(int(sampled.max()) + 1, -1, dtype=np.int64)
    position[sampled] = np.arange(len(sampled))
    rows = []
    for name in CONTACT_SEGMENTS:
        index = segments[name].cpu().numpy()
        index = position[index[index < len(position)]]
        if not (index >= 0).any():
            raise ValueError(f"no sampled vertex lies in the segment {name!r}")
        rows.append(index[index >= 0])
    longest = max(len(r) for r in rows)
    return torch.from_numpy(np.stack([r[np.arange(longest) % len(r)] for r in rows]))


SAMPLE_SIGNS = torch.cat([torch.zeros(1, 3), CORNER_SIGNS.float()])  # centre, corners


def part_samples(parts: Box3D, shrink: float = 0.9) -> Tensor:
    """(K, 9, 3): each part's centre and its corners pulled in by ``shrink``."""
    offsets = SAMPLE_SIGNS.to(parts.size) * (parts.size[:, None, :] * (shrink / 2))
    return offsets @ parts.rotation.transpose(-1, -2) + parts.center[:, None, :]


def other_objects(owner: Tensor, samples: int = 9) -> Tensor:
    """(K * samples, K) bool: whether each sample point's part and each part
    belong to different objects (for :func:`objects_overlap`)."""
    return owner.repeat_interleave(samples)[:, None] != owner[None, :]


def objects_overlap(parts: Box3D, other: Tensor) -> Tensor:
    """Sum of squared depths of each part's sample points inside the parts of
    the other objects (0 when no two objects overlap); ``other`` from
    :func:`other_objects`."""
    if len(parts) == 0:
        return parts.size.new_zeros(())
    points = part_samples(parts)  # (K, 9, 3)
    distance = box_signed_distance(points.reshape(-1, 3), parts)  # (K*9, K)
    depth = (-distance).clamp_min(0).square() * other
    return depth.amax(dim=-1).sum()


def _pair_overlaps(boxes: Box3D, a: Tensor, b: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """For pairs (a, b) of gravity-aligned boxes: the overlaps (P, 5) of their
    extents along the four edge normals of the two footprints and the
    vertical (all positive for boxes that interpenetrate), those normals
    (P, 4, 2), and b's centre from a's along them (P, 4)."""
    both = torch.stack([a, b])  # (2, P): one gather per field, elementwise after
    rotation, size, center = boxes.rotation[both], boxes.size[both], boxes.center[both]
    x, y = rotation[..., :2, 0], rotation[..., :2, 1]  # (2, P, 2): the edges
    normals = torch.stack([x[0], y[0], x[1], y[1]], dim=1)  # (P, 4, 2)
    edges = torch.stack([x, y])[..., None, :]  # (2 edges, 2 boxes, P, 1, 2)
    cosines = (edges * normals).sum(-1).abs()  # (2, 2, P, 4)
    half = (size[..., :2] / 2).permute(2, 0, 1)[..., None]  # (2, 2, P, 1)
    extent = (cosines * half).sum((0, 1))  # (P, 4): both half widths summed
    offset = center[1] - center[0]  # b's centre from a's
    gap = (normals * offset[:, None, :2]).sum(-1)  # (P, 4)
    overlap_xy = extent - gap.abs()
    overlap_z = size[..., 2].sum(0) / 2 - offset[:, 2].abs()
    return torch.cat([overlap_xy, overlap_z[:, None]], dim=1), normals, gap


def boxes_overlap(
    boxes: Box3D, margin: float = 0.0, frames: Tensor | None = None
) -> Tensor:
    """Sum over pairs of gravity-aligned boxes of the squared depth by which
    they interpenetrate (0 for boxes apart): the separating-axis depth, the
    least overlap of their extents along the four edge directions of the two
    footprints and the vertical, plus ``margin``. What the overlapping-pairs
    metric counts (docs/spec.md §13). With ``frames`` (one per box), only
    pairs of one frame count."""
    count = len(boxes)
    if count < 2:
        return boxes.size.new_zeros(())
    a, b = torch.triu_indices(count, count, offset=1, device=boxes.size.device)
    if frames is not None:
        same = frames[a] == frames[b]
        a, b = a[same], b[same]
    depth = _pair_overlaps(boxes, a, b)[0].amin(dim=1)
    return (depth + margin).clamp_min(0).square().sum()


def separating_moves(boxes: Box3D, margin: float = 0.0) -> Tensor:
    """(M, 3) horizontal moves that part every two gravity-aligned boxes that
    interpenetrate: along the footprint normal of their least overlap, by
    that overlap plus ``margin``, the smaller box (by volume) taking the
    larger share (furniture stands on the floor: none moves up or down)."""
    count = len(boxes)
    moves = boxes.size.new_zeros(count, 3)
    if count < 2:
        return moves
    a, b = torch.triu_indices(count, count, offset=1, device=boxes.size.device)
    overlaps, normals, gap = _pair_overlaps(boxes, a, b)
    inside = (overlaps > 0).all(dim=1)
    least = overlaps[:, :4].argmin(dim=1)[:, None]
    depth = overlaps[:, :4].gather(1, least)[:, 0] + margin
    away = torch.where(gap.gather(1, least) < 0, -1.0, 1.0)  # from a to b
    pairs = torch.arange(len(a))
    push = normals[pairs, least[:, 0]] * (away * (depth * inside)[:, None])
    volume = boxes.size.prod(-1)
    share = volume[b] / (volume[a] + volume[b]).clamp_min(1e-12)  # a's share
    moves[:, :2].index_add_(0, a, -push * share[:, None])
    moves[:, :2].index_add_(0, b, push * (1 - share)[:, None])
    return moves


def off_floor(objects: Box3D, floor_z: float = 0.0) -> Tensor:
    """Sum of squared heights of the objects' bottoms over (or under) the floor."""
    bottom = objects.center[:, 2] - objects.size[:, 2] / 2
    return (bottom - floor_z).square().sum()
