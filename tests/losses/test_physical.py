import pytest
import torch

from humanscene.constants import CONTACT_SEGMENTS, CONTACT_TOLERANCE_M
from humanscene.data.frames import FAR, padded_parts, scene_parts
from humanscene.furniture import template_furniture
from humanscene.geometry.boxes import Box3D
from humanscene.losses.physical import BodySamples, body_scene_terms, box_scene_terms
from humanscene.metrics.physical import objects_collision_scene
from humanscene.scene import SceneObject


def chair(x: float) -> SceneObject:
    box = Box3D.from_yaw(torch.tensor([x, 2.0, 0.44]), torch.tensor([0.5, 0.5, 0.88]),
                         torch.tensor(0.3))  # fmt: skip
    piece = template_furniture("chair", box.size.double().numpy())
    return SceneObject("chair", box, torch.tensor([0.0, 0, 10, 10]),
                       params=piece.params())  # fmt: skip


def test_a_frames_parts_are_the_scored_scene_and_padding_lies_far():
    objects = [chair(0.0), chair(2.0)]
    parts = scene_parts(objects)
    scored = objects_collision_scene(objects).boxes
    assert torch.allclose(parts.center.double(), scored.center, atol=1e-6)
    padded = padded_parts([parts, parts[:3]])
    assert padded.batch_shape == (2, len(parts))
    assert torch.equal(padded.center[1, :3], parts.center[:3])
    assert (padded.center[1, 3:, 2] == FAR).all()


# one vertex per contact segment: vertex i is segment i's
SEGMENTS = {name: torch.tensor([i]) for i, name in enumerate(CONTACT_SEGMENTS)}


def test_body_terms_score_depth_inside_and_touching_segments_gaps():
    seat = chair(0.0)
    parts = padded_parts([scene_parts([seat])])
    samples = BodySamples(SEGMENTS, len(CONTACT_SEGMENTS))
    inside = seat.part_boxes()[0].center.float() + 0.01  # in the seat
    vertices = torch.stack([
        torch.tensor([5.0, 5.0, 0.0]),  # on the floor: neither in nor off
        inside,
        *[torch.tensor([5.0 + i, 5.0, 0.1]) for i in range(5)],  # 10 cm up
    ])[None].requires_grad_(True)  # fmt: skip
    contact = torch.tensor([[1.0, 0, 1, 0, -1, -1, -1]])
    terms = body_scene_terms(vertices, parts, contact, samples)
    assert terms.penetration.item() > 0
    gap = 0.1 - CONTACT_TOLERANCE_M  # segment 2 floats; segment 0 rests on the floor
    assert terms.touch.item() == pytest.approx(gap**2 / 2, rel=1e-4)
    (terms.penetration + terms.touch).backward()
    assert vertices.grad[0, 2, 2] > 0  # the touching segment is pulled down
    assert vertices.grad[0, 3, 2] == 0  # a segment not touching is left alone
    assert vertices.grad[0, 1].abs().sum() > 0  # the seat's vertex is pushed out
    lifted = body_scene_terms(vertices.detach() + torch.tensor([0, 0, 2.0]), parts,
                              contact, samples)  # fmt: skip
    assert float(lifted.penetration) == 0


def test_box_terms_count_pairs_within_a_frame_and_bottoms_off_the_floor():
    boxes = Box3D.from_yaw(
        torch.tensor([[0.0, 0, 0.5], [0.5, 0, 0.5], [0, 0, 0.7]]),
        torch.ones(3, 3), torch.zeros(3),
    )  # fmt: skip
    apart = box_scene_terms(boxes[:2], torch.tensor([0, 1]))
    assert float(apart.overlap) == 0 and float(apart.floor) == 0
    together = box_scene_terms(boxes[:2], torch.tensor([0, 0]))
    assert float(together.overlap) == pytest.approx(0.5**2)  # 0.5 m deep, 1 frame
    lifted = box_scene_terms(boxes, torch.tensor([0, 1, 2]))
    assert float(lifted.floor) == pytest.approx(0.2**2 / 3)
