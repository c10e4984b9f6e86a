"""Physical loss terms for training (docs/spec.md §7 and §8, extensions; the
paper has none): the predicted body against the frame's true furniture and
floor, and the predicted boxes against each other and the floor. Closed form
and batched over frames (the furniture as its parts' boxes, padded per
frame); float32 under autocast."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from humanscene.constants import CONTACT_TOLERANCE_M
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.sdf import box_signed_distance
from humanscene.physics.terms import boxes_overlap, sample_vertices, segment_rows

BODY_SAMPLES = 500  # spread body vertices in the penetration term


@dataclass
class BodySceneTerms:
    """Averaged over people (and over the sampled vertices, or segments).

    Attributes:
        penetration: mean squared depth (m^2) of the body's vertices inside
            the furniture or under the floor.
        touch: mean squared gap (m^2) beyond ``CONTACT_TOLERANCE_M`` of each
            truly touching contact segment's nearest vertex to a surface.
    """

    penetration: Tensor
    touch: Tensor


class BodySamples:
    """Which body vertices the terms read: about ``BODY_SAMPLES`` spread ones
    and each contact segment's (``rows``: (7, S) positions among them)."""

    def __init__(self, segments: dict[str, Tensor], vertices: int) -> None:
        self.index = sample_vertices(BODY_SAMPLES, vertices, segments)
        self.rows = segment_rows(self.index, segments)


def frame_distance(points: Tensor, parts: Box3D) -> Tensor:
    """Signed distance (B, N) of each frame's points (B, N, 3) to its parts
    (B, P) and the floor z = 0."""
    to_parts = box_signed_distance(points, parts).amin(dim=-1)
    return torch.minimum(points[..., 2], to_parts)


def body_scene_terms(
    vertices: Tensor, parts: Box3D, contact: Tensor, samples: BodySamples
) -> BodySceneTerms:
    """The terms of bodies (B, V, 3, world frame) in their frames' furniture
    (parts (B, P)); ``contact`` (B, 7): 1 where a segment truly touches
    something (0 not, -1 unknown)."""
    with torch.autocast(vertices.device.type, enabled=False):
        points = vertices[:, samples.index.to(vertices.device)].float()
        distance = frame_distance(points, parts.to(torch.float32))
        depth = (-distance).clamp_min(0).square().mean()
        nearest = distance[:, samples.rows.to(vertices.device)].amin(dim=-1)
        touching = (contact == 1).float()
        gap = (nearest - CONTACT_TOLERANCE_M).clamp_min(0).square()
        touch = (gap * touching).sum() / touching.sum().clamp_min(1)
    return BodySceneTerms(penetration=depth, touch=touch)


@dataclass
class BoxSceneTerms:
    """Averaged over frames (overlap) or objects (floor).

    Attributes:
        overlap: summed squared interpenetration depth (m^2) of a frame's
            box pairs (:func:`~humanscene.physics.terms.boxes_overlap`).
        floor: mean squared height (m^2) of a box's bottom off the floor.
    """

    overlap: Tensor
    floor: Tensor


def box_scene_terms(boxes: Box3D, frames: Tensor) -> BoxSceneTerms:
    """The terms of predicted world boxes (K,) of ``frames`` (K,)."""
    with torch.autocast(boxes.center.device.type, enabled=False):
        boxes = boxes.to(torch.float32)
        count = int(frames.max()) + 1 if len(frames) else 1
        overlap = boxes_overlap(boxes, frames=frames) / count
        bottom = boxes.center[:, 2] - boxes.size[:, 2] / 2
        floor = bottom.square().mean() if len(frames) else bottom.sum()
    return BoxSceneTerms(overlap=overlap, floor=floor)
