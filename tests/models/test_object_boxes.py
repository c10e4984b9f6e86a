import math

import pytest
import torch

from humanscene import Scene
from humanscene.data.detections import category_ids
from humanscene.geometry import iou_3d
from humanscene.models.object_boxes import (
    YAW_BIN_WIDTH,
    camera_heading,
    decode_boxes,
    encode_boxes,
)


def frame_objects(synth_root):
    scenes = [
        Scene.load(p) for p in sorted(synth_root.glob("room_*/frame_*/scene.json"))
    ]
    boxes, box2d, cats, ks, poses = [], [], [], [], []
    for scene in scenes:
        for obj in scene.objects:
            boxes.append(obj.box)
            box2d.append(obj.box2d)
            cats.append(obj.category)
            ks.append(scene.camera.K)
            poses.append(scene.camera.world_from_camera)
    from humanscene.geometry import Box3D

    return (
        Box3D.stack(boxes),
        torch.stack(box2d),
        category_ids(cats),
        torch.stack(ks),
        torch.stack(poses),
    )


def test_decode_inverts_encode_on_dataset_boxes(synth_root):
    boxes, box2d, cats, k, pose = frame_objects(synth_root)
    params = encode_boxes(boxes, box2d, cats, k, pose)
    decoded = decode_boxes(params, box2d, cats, k, pose)
    assert (iou_3d(decoded, boxes) > 0.99).all()
    assert torch.allclose(decoded.center, boxes.center, atol=1e-3)
    assert torch.allclose(decoded.size, boxes.size, atol=1e-5)
    assert (params.yaw_residual[:, 0].abs() <= 0.5 + 1e-6).all()
    assert len(boxes) > 10


def test_yaw_is_relative_to_the_camera_heading():
    pose = torch.eye(4)
    pose[:3, :3] = torch.tensor(
        [[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]
    )  # looking along +y
    assert float(camera_heading(pose)) == 0.0
    turned = pose.clone()
    turned[:3, :3] = torch.tensor(
        [[0.0, 0, -1], [1, 0, 0], [0, -1, 0]]
    )  # looking along -x
    assert float(camera_heading(turned)) == pytest.approx(math.pi / 2)
    assert math.pi / 3 == YAW_BIN_WIDTH


def test_decoding_is_differentiable(synth_root):
    boxes, box2d, cats, k, pose = frame_objects(synth_root)
    params = encode_boxes(boxes, box2d, cats, k, pose)
    for field in ("size_delta", "yaw_residual", "distance_residual", "offset"):
        getattr(params, field).requires_grad_()
    decoded = decode_boxes(params, box2d, cats, k, pose)
    decoded.corners().square().sum().backward()
    for field in ("size_delta", "yaw_residual", "distance_residual", "offset"):
        assert getattr(params, field).grad.abs().sum() > 0, field
