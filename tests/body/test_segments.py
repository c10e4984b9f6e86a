import math

import numpy as np
import pytest
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from humanscene.body.segments import person_segment_boxes, segment_boxes
from humanscene.constants import CONTACT_SEGMENTS, SMPL_JOINT_NAMES
from humanscene.geometry import rotation_x, segment_box


def components(indices: torch.Tensor, faces: torch.Tensor, n: int) -> int:
    selected = np.zeros(n, dtype=bool)
    selected[indices.numpy()] = True
    f = faces.numpy()
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    edges = edges[selected[edges].all(axis=1)]
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), (n, n))
    labels = connected_components(graph, directed=False)[1]
    return len(np.unique(labels[selected]))


def posed(body, pose):
    return body(pose, torch.full((1, 6), 0.5), torch.zeros(1, 3))


def sitting_pose() -> torch.Tensor:
    pose = torch.eye(3).repeat(1, 24, 1, 1)
    for side in ("left", "right"):
        pose[0, SMPL_JOINT_NAMES.index(f"{side}_hip")] = rotation_x(
            torch.tensor(-math.pi / 2)
        )
        pose[0, SMPL_JOINT_NAMES.index(f"{side}_knee")] = rotation_x(
            torch.tensor(math.pi / 2)
        )
    return pose


def test_all_seven_segments_exist_and_are_connected(anny_body):
    n = anny_body.num_vertices
    assert tuple(anny_body.segments) == CONTACT_SEGMENTS
    for name, indices in anny_body.segments.items():
        assert len(indices) >= 50, name
        assert indices.min() >= 0 and indices.max() < n
        expected = 2 if name == "thighs" else 1  # thighs: one piece per leg
        assert components(indices, anny_body.faces, n) == expected, name


def test_soles_are_lowest_when_standing(anny_body):
    v = posed(anny_body, torch.eye(3).repeat(1, 24, 1, 1)).vertices[0]
    floor = v[:, 2].min()
    for sole in ("L_Leg", "R_Leg"):
        z = v[anny_body.segments[sole], 2]
        assert z.min() - floor < 0.005 and z.max() - floor < 0.03
    assert (v[anny_body.segments["L_Leg"], 0] > 0).all()  # left is +x


def test_gluteus_is_lowest_when_sitting(anny_body):
    out = posed(anny_body, sitting_pose())
    v = out.vertices[0]
    knee_y = out.joints[0, SMPL_JOINT_NAMES.index("left_knee"), 1]
    seat_region = v[:, 1] > knee_y + 0.15  # behind the knees: not the shins
    lowest = {name: float(v[idx, 2].min()) for name, idx in anny_body.segments.items()}
    # the perineum, between the legs, dips a few mm lower than the buttocks
    assert lowest["gluteus"] - float(v[seat_region, 2].min()) < 0.01
    for other in ("back", "thighs", "L_Hand", "R_Hand"):
        assert lowest["gluteus"] < lowest[other], other


def test_hands_are_at_the_wrists(anny_body):
    out = posed(anny_body, torch.eye(3).repeat(1, 24, 1, 1))
    v, j = out.vertices[0], out.joints[0]
    for segment, side in (("L_Hand", "left"), ("R_Hand", "right")):
        hand = v[anny_body.segments[segment]]
        wrist = j[SMPL_JOINT_NAMES.index(f"{side}_wrist")]
        elbow = j[SMPL_JOINT_NAMES.index(f"{side}_elbow")]
        assert (hand - wrist).norm(dim=-1).min() < 0.04  # the hand starts at the wrist
        assert (hand.mean(0) - wrist).norm() < 0.15
        assert (hand.mean(0) - elbow).norm() > (wrist - elbow).norm()


def test_segment_boxes_are_small_and_differentiable(anny_body):
    pose = sitting_pose().requires_grad_()
    v = anny_body(pose, torch.full((1, 6), 0.5), torch.zeros(1, 3)).vertices[0]
    boxes = [segment_box(v[idx]) for idx in anny_body.segments.values()]
    for box in boxes:
        assert (box.size > 0).all() and (box.size < 0.7).all()
    sum(box.corners().sum() for box in boxes).backward()
    assert torch.isfinite(pose.grad).all() and pose.grad.abs().sum() > 0


@pytest.mark.parametrize("name", CONTACT_SEGMENTS)
def test_segments_are_sorted_unique(anny_body, name):
    indices = anny_body.segments[name]
    assert torch.equal(indices, indices.unique())


def test_segment_boxes_of_a_batch_follow_the_segment_order(anny_body):
    pose = torch.stack([torch.eye(3).repeat(24, 1, 1), sitting_pose()[0]])
    vertices = anny_body(pose, torch.full((2, 6), 0.5), torch.zeros(2, 3)).vertices
    boxes = segment_boxes(vertices, anny_body.segments)
    assert boxes.batch_shape == (2, len(CONTACT_SEGMENTS))
    for k, name in enumerate(CONTACT_SEGMENTS):
        one = segment_box(vertices[1, anny_body.segments[name]])
        assert torch.allclose(boxes[1, k].center, one.center, atol=1e-6)
    soles = boxes.center[0, :2, 2]  # standing: the soles are the lowest segments
    assert (soles < boxes.center[0, 2:, 2].min()).all()


def test_person_segment_boxes_of_scenes(synth_root, anny_body):
    from humanscene.data.synth import SynthDataset

    data = SynthDataset(synth_root, "all")
    scenes = [data.scene(i) for i in range(3)]
    boxes = person_segment_boxes(scenes, anny_body, batch_size=2)
    assert len(boxes) == 3 and boxes[0].batch_shape == (len(CONTACT_SEGMENTS),)
    human = scenes[2].humans[0]
    vertices = anny_body(human.pose[None], human.shape[None], human.transl[None])
    again = segment_boxes(vertices.vertices[0], anny_body.segments)
    assert torch.allclose(boxes[2].center, again.center, atol=1e-5)
