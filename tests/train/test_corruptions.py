import math

import numpy as np
import pytest
import torch

from humanscene.geometry import Box3D, iou_bev
from humanscene.train.corruptions import CORRUPTIONS, corrupt, random_corruption


def scene() -> Box3D:
    """Two objects 2 m apart and a 7-box 'human'."""
    objects = Box3D.from_yaw(
        torch.tensor([[0.0, 0, 0.4], [2.0, 0, 0.5]]),
        torch.tensor([[1.0, 0.6, 0.8], [0.8, 0.8, 1.0]]),
        torch.tensor([0.0, 0.3]),
    )
    human = Box3D.from_yaw(
        torch.rand(7, 3) + torch.tensor([0.0, 1.0, 0.5]),
        torch.full((7, 3), 0.1),
        torch.zeros(7),
    )
    return Box3D.cat([objects, human])


def test_human_moves_down_or_up_by_the_magnitude():
    boxes, rng = scene(), np.random.default_rng(0)
    down = corrupt(boxes, 2, "penetration", 0.2, rng)
    up = corrupt(boxes, 2, "floating", 0.1, rng)
    assert torch.allclose(down.center[2:, 2], boxes.center[2:, 2] - 0.2)
    assert torch.allclose(up.center[2:, 2], boxes.center[2:, 2] + 0.1)
    assert torch.equal(down.center[:2], boxes.center[:2])  # objects stay


def test_overlap_pushes_an_object_into_its_neighbour():
    boxes = scene()
    assert float(iou_bev(boxes[0], boxes[1])) == 0.0
    for magnitude in CORRUPTIONS["overlap"]:
        moved = corrupt(boxes, 2, "overlap", magnitude, np.random.default_rng(1))
        assert float(iou_bev(moved[0], moved[1])) > 0.0
        assert torch.allclose(moved.center[2:], boxes.center[2:])


def test_yaw_and_scale_change_one_object():
    boxes = scene()
    turned = corrupt(boxes, 2, "yaw", 30.0, np.random.default_rng(2))
    changed = (turned.yaw[:2] - boxes.yaw[:2]).abs()
    assert sorted(changed.tolist()) == pytest.approx([0.0, math.radians(30)], abs=1e-5)
    scaled = corrupt(boxes, 2, "scale", 1.5, np.random.default_rng(2))
    i = int((scaled.size[:2, 0] != boxes.size[:2, 0]).nonzero()[0])
    assert torch.allclose(scaled.size[i], boxes.size[i] * 1.5)
    bottom = lambda b: b.center[i, 2] - b.size[i, 2] / 2  # noqa: E731
    assert float(bottom(scaled)) == pytest.approx(
        float(bottom(boxes))
    )  # still on the floor


def test_object_kinds_need_objects():
    human_only = scene()[2:]
    rng = np.random.default_rng(3)
    assert corrupt(human_only, 0, "yaw", 30.0, rng) is None
    assert corrupt(scene()[1:], 1, "overlap", 0.1, rng) is None
    boxes, kind, magnitude = random_corruption(human_only, 0, rng)
    assert kind in ("penetration", "floating") and magnitude in CORRUPTIONS[kind]


def test_rigid_motion_keeps_the_scene_shape():
    from humanscene.graph import build_scene_graph
    from humanscene.train.corruptions import random_rigid_motion

    boxes = scene()
    moved = random_rigid_motion(boxes, np.random.default_rng(4))
    assert not torch.allclose(moved.center, boxes.center)
    assert torch.allclose(moved.center[:, 2], boxes.center[:, 2])  # heights stay
    # distances between corners do not change, nor do normal crosses' z parts
    a, b = build_scene_graph(boxes).edge_attr, build_scene_graph(moved).edge_attr
    assert torch.allclose(a[:, :64], b[:, :64], atol=1e-5)
