"""The 7 PROX contact segments (docs/spec.md §3) as vertex lists shipped as
package data, and the boxes of those segments on posed bodies.

PROX ships the segments for SMPL-X (``body_segments/*.json``); anny's are
derived once from its rest mesh (:mod:`humanscene.body.derive_segments`).
"""

from __future__ import annotations

import json
from importlib import resources

import torch
from torch import Tensor

from humanscene.constants import CONTACT_SEGMENTS
from humanscene.geometry.boxes import Box3D, segment_box

SEGMENTS_FILE = "data/{model}_segments.json"


def load_segments(model: str, num_vertices: int) -> dict[str, Tensor]:
    """The shipped contact segments of a body model, as int64 index tensors."""
    text = resources.files("humanscene.body").joinpath(
        SEGMENTS_FILE.format(model=model)
    )
    data = json.loads(text.read_text())
    if data["num_vertices"] != num_vertices:
        raise RuntimeError(
            f"{model} segments were made for {data['num_vertices']} vertices; "
            f"the model has {num_vertices}"
        )
    return {name: torch.tensor(data["segments"][name]) for name in CONTACT_SEGMENTS}


def segment_boxes(
    vertices: Tensor, segments: dict[str, Tensor], method: str = "plane"
) -> Box3D:
    """The boxes of the 7 contact segments of bodies.

    Args:
        vertices: (..., V, 3) body vertices, world frame.
        segments: the body model's ``segments``.
        method: ``"plane"`` (paper) or ``"pca"``, see ``segment_box``.

    Returns:
        Box3D of batch shape (..., 7), in ``CONTACT_SEGMENTS`` order.
    """
    boxes = [
        segment_box(vertices[..., segments[name], :], method)
        for name in CONTACT_SEGMENTS
    ]
    return Box3D.stack(boxes, dim=vertices.dim() - 2)


def person_segment_boxes(
    scenes, body, method: str = "plane", people=None, batch_size: int = 64
) -> list[Box3D]:
    """The 7 contact-segment boxes (7,) of a person of each scene (the first,
    or ``people[k]`` of scene k), from their true body (posed in batches, no
    gradients)."""
    people = [0] * len(scenes) if people is None else people
    out = []
    for start in range(0, len(scenes), batch_size):
        chunk = range(start, min(start + batch_size, len(scenes)))
        humans = [scenes[k].humans[people[k]] for k in chunk]
        with torch.no_grad():
            vertices = body(
                torch.stack([h.pose for h in humans]),
                torch.stack([h.shape for h in humans]),
                torch.stack([h.transl for h in humans]),
            ).vertices.float()
            boxes = segment_boxes(vertices, body.segments, method)
        out += [boxes[k] for k in range(len(humans))]
    return out
