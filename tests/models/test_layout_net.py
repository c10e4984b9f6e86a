import math

import pytest
import torch

from humanscene.geometry.boxes import Box3D
from humanscene.geometry.iou import iou_3d
from humanscene.models.layout_net import (
    IMAGE_SIZE,
    LayoutNet,
    camera_pose_from_layout,
    layout_inputs,
    layout_loss,
    level_frame,
    true_layout,
)
from humanscene.synth.room import look_camera

ROOM = torch.tensor([[4.5, 3.2, 2.6]])


def camera(x=1.0, y=-1.2, yaw=0.4, pitch=0.3, height=1.6):
    pose = look_camera(torch.tensor([x, y, height]).numpy(), yaw, pitch, 320, 240)
    return pose.world_from_camera[None]


@pytest.mark.parametrize("yaw", [0.4, -1.3, 2.0, 3.0])
def test_the_true_layout_is_the_room_seen_from_the_level_frame(yaw):
    """The layout box, carried from the camera's level frame into the world,
    is the room (centred on the origin, axis-aligned): IoU 1 whatever way the
    camera looks; its yaw lies in [-45°, 45°)."""
    pose = camera(yaw=yaw)
    true = true_layout(pose, ROOM)
    box = true.box()
    world_from_level = level_frame(pose.double()).float()[0]
    center = world_from_level[:3, :3] @ box.center[0] + world_from_level[:3, 3]
    rotation = world_from_level[:3, :3] @ box.rotation[0]
    in_world = Box3D(center[None], box.size, rotation[None])
    room = Box3D(torch.tensor([[0.0, 0, 1.3]]), ROOM, torch.eye(3)[None])
    assert float(iou_3d(in_world, room)) == pytest.approx(1.0, abs=1e-4)
    angle = math.atan2(float(true.yaw[0, 1]), float(true.yaw[0, 0])) / 4
    assert -math.pi / 4 <= angle < math.pi / 4
    assert float(true.height[0]) == pytest.approx(1.6)


def test_pitch_roll_and_the_pose_they_give():
    """A camera pitched 0.3 rad down, level: pitch 0.3, roll 0; the pose from
    its up and height has the world up as z and the camera at that height,
    looking along +y."""
    true = true_layout(camera(pitch=0.3), ROOM)
    pitch, roll = true.pitch_roll()
    assert float(pitch[0]) == pytest.approx(0.3, abs=1e-5)
    assert float(roll[0]) == pytest.approx(0.0, abs=1e-5)
    pose = camera_pose_from_layout(true.up, true.height)[0]
    assert torch.allclose(
        pose[:3, :3] @ true.up[0], torch.tensor([0.0, 0, 1]), atol=1e-5
    )
    assert torch.allclose(pose[:3, :3] @ pose[:3, :3].T, torch.eye(3), atol=1e-5)
    assert float(pose[2, 3]) == pytest.approx(1.6)
    forward = pose[:3, 2]
    assert forward[0] == pytest.approx(0.0, abs=1e-5) and forward[1] > 0.9
    assert torch.allclose(level_frame(pose[None])[0], torch.eye(4), atol=1e-5)


def test_network_outputs_inputs_and_loss(rng):
    net = LayoutNet(backbone="resnet18").eval()
    images = torch.rand(2, 3, 120, 200, generator=rng)
    K = torch.tensor([[300.0, 0, 100], [0, 300, 60], [0, 0, 1]]).expand(2, 3, 3)
    x, focal = layout_inputs(images, K)
    assert x.shape == (2, 3, IMAGE_SIZE, IMAGE_SIZE)
    assert torch.allclose(focal, torch.tensor([1.5, 1.5]))
    # letterboxed: rows above and below the image are black (normalised)
    assert torch.allclose(x[:, :, 0], x[:, :, 0, :1].expand_as(x[:, :, 0]))
    pred = net(x, focal)
    assert torch.allclose(pred.up.norm(dim=1), torch.ones(2))
    assert (pred.size > 0).all() and pred.center.shape == (2, 2)
    terms = layout_loss(pred, true_layout(camera().expand(2, 4, 4), ROOM.expand(2, 3)))
    assert set(terms) == {"up", "height", "center", "size", "yaw"}
    assert all(torch.isfinite(t) and t >= 0 for t in terms.values())
    assert (
        float(
            layout_loss(true_layout(camera(), ROOM), true_layout(camera(), ROOM))["up"]
        )
        == 0
    )
