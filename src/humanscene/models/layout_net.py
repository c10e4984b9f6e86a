"""LayoutNet: the camera's pose over the floor and the room's box from the
whole image (Total3D's layout estimation network, on the pretrained trunk).

It predicts, from the image letterboxed to ``IMAGE_SIZE`` and the focal
length (over the image's longer side), the world's up direction in the camera
frame (pitch and roll), the camera's height over the floor, and the room's
layout box in the camera's *level frame*: origin on the floor under the
camera, z up, y the camera's forward direction made horizontal. The box is
gravity-aligned: centre (x, y), size (width, depth, height) and yaw in
[-45°, 45°) (a rectangle's yaw is defined modulo 90°; the width lies along
the box's x after the yaw), regressed as (cos 4 yaw, sin 4 yaw).

The camera pose follows (:func:`camera_pose_from_layout`): world = the level
frame, so the floor is z = 0 and the camera stands at the predicted height.
Total3D regresses the camera's pitch and roll and the layout box (centroid,
size, orientation) the same way, from a ResNet-34 trained on SUN RGB-D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from humanscene.data.crops import IMAGENET_MEAN, IMAGENET_STD
from humanscene.geometry.boxes import Box3D
from humanscene.models.backbones import build_trunk

IMAGE_SIZE = 224


@dataclass
class LayoutParams:
    """LayoutNet's outputs (or their true values) for B images.

    Attributes:
        up: (B, 3) unit world up in the camera frame (OpenCV axes).
        height: (B,) the camera's height over the floor, metres.
        center: (B, 2) the room box's centre on the floor, level frame.
        size: (B, 3) its width, depth and height, metres.
        yaw: (B, 2) (cos 4 yaw, sin 4 yaw) of its yaw in the level frame.
    """

    up: Tensor
    height: Tensor
    center: Tensor
    size: Tensor
    yaw: Tensor

    def box(self) -> Box3D:
        """The layout box (B,) in the level frame."""
        angle = torch.atan2(self.yaw[:, 1], self.yaw[:, 0]) / 4
        center = torch.cat([self.center, self.size[:, 2:] / 2], dim=1)
        return Box3D.from_yaw(center, self.size, angle)

    def pitch_roll(self) -> tuple[Tensor, Tensor]:
        """(B,) pitch (positive: looking down) and roll, radians."""
        up = F.normalize(self.up, dim=1)
        pitch = torch.atan2(-up[:, 2], -up[:, 1])
        roll = torch.asin(up[:, 0].clamp(-1, 1))
        return pitch, roll


class LayoutNet(nn.Module):
    """The layout of a room and the camera's pose over its floor from images.

    Args:
        backbone: the image trunk (``efficientnet_lite0``: ImageNet-pretrained).
        hidden: width of the head.
        dropout: dropout in the head.
        size_prior: (3,) mean room width, depth and height the size is
            regressed against (metres).
    """

    config = None

    def __init__(
        self,
        backbone: str = "efficientnet_lite0",
        hidden: int = 256,
        dropout: float = 0.2,
        size_prior: tuple[float, float, float] = (4.5, 4.0, 2.6),
    ) -> None:
        super().__init__()
        self.trunk = build_trunk(backbone)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.head = nn.Sequential(
            nn.Linear(self.trunk.out_channels + 1, hidden),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(hidden, 3 + 1 + 2 + 3 + 2),
        )
        self.register_buffer("size_prior", torch.tensor(size_prior))

    def trunk_inputs(self) -> list[tuple[nn.Module, tuple[int, ...]]]:
        """The image trunk and the shape of its input after the batch (what
        :mod:`humanscene.models.runtime` compiles)."""
        return [(self.trunk, (3, IMAGE_SIZE, IMAGE_SIZE))]

    def forward(self, images: Tensor, focal: Tensor) -> LayoutParams:
        """Outputs for letterboxed normalised images (B, 3, S, S) and their
        focal lengths over the longer side (B,)."""
        features = self.pool(self.trunk(images)).flatten(1)
        x = self.head(torch.cat([features, focal[:, None].to(features)], dim=1))
        x = x.float()
        base = torch.tensor([0.0, -1.0, -0.3], device=x.device)  # a bit down
        return LayoutParams(
            up=F.normalize(x[:, :3] + base, dim=1),
            height=1.5 + x[:, 3],
            center=x[:, 4:6] + torch.tensor([0.0, 2.0], device=x.device),
            size=self.size_prior * torch.exp(x[:, 6:9].clamp(-3, 3)),
            yaw=F.normalize(x[:, 9:11] + torch.tensor([1e-3, 0.0], device=x.device)),
        )


def layout_inputs(images: Tensor, K: Tensor) -> tuple[Tensor, Tensor]:
    """Images (B, 3, H, W) in [0, 1] letterboxed into ``IMAGE_SIZE`` squares
    (centred, black bars) and normalised, and fx over the longer side (B,):
    the one preprocessing of training, evaluation and inference."""
    height, width = images.shape[-2:]
    scale = IMAGE_SIZE / max(height, width)
    size = (round(height * scale), round(width * scale))
    resized = F.interpolate(images, size=size, mode="bilinear", antialias=True)
    mean = images.new_tensor(IMAGENET_MEAN)[:, None, None]
    std = images.new_tensor(IMAGENET_STD)[:, None, None]
    out = images.new_zeros(len(images), 3, IMAGE_SIZE, IMAGE_SIZE)
    top, left = (IMAGE_SIZE - size[0]) // 2, (IMAGE_SIZE - size[1]) // 2
    out[:, :, top : top + size[0], left : left + size[1]] = resized
    out = (out - mean) / std
    return out, K[:, 0, 0] / max(height, width)


def level_frame(world_from_camera: Tensor) -> Tensor:
    """(B, 4, 4) world_from_level of cameras (B, 4, 4) over the floor z = 0:
    the level frame's origin under the camera, y its heading."""
    forward = world_from_camera[:, :3, 2].clone()
    forward[:, 2] = 0
    y = F.normalize(forward, dim=1)
    z = torch.zeros_like(y)
    z[:, 2] = 1
    x = torch.linalg.cross(y, z, dim=1)
    out = torch.eye(4, dtype=world_from_camera.dtype).repeat(len(y), 1, 1)
    out[:, :3, :3] = torch.stack([x, y, z], dim=2)
    out[:, :2, 3] = world_from_camera[:, :2, 3]
    return out


def true_layout(world_from_camera: Tensor, rooms: Tensor) -> LayoutParams:
    """The true outputs for cameras (B, 4, 4) in rooms (B, 3) (width, depth,
    height) centred on the world origin, axis-aligned."""
    level = level_frame(world_from_camera.double())
    level_from_world = torch.linalg.inv(level)
    up = world_from_camera[:, :3, :3].double().transpose(1, 2)[:, :, 2]
    origin = torch.zeros(len(rooms), 4, dtype=torch.float64)
    origin[:, 3] = 1
    center = (level_from_world @ origin[:, :, None])[:, :2, 0]
    heading = torch.atan2(level_from_world[:, 1, 0], level_from_world[:, 0, 0])
    quarter = torch.floor((heading + math.pi / 4) / (math.pi / 2))
    yaw = heading - quarter * math.pi / 2  # in [-45°, 45°)
    odd = (quarter.remainder(2) == 1)[:, None]
    size = rooms.double()
    size = torch.where(odd, size[:, [1, 0, 2]], size)
    return LayoutParams(
        up=up.float(),
        height=world_from_camera[:, 2, 3].float(),
        center=center.float(),
        size=size.float(),
        yaw=torch.stack([torch.cos(4 * yaw), torch.sin(4 * yaw)], dim=1).float(),
    )


def camera_pose_from_layout(up: Tensor, height: Tensor) -> Tensor:
    """world_from_camera (B, 4, 4) whose world is the level frame: z along
    ``up`` (B, 3, camera frame), the heading along +y (the optical axis made
    level; any heading when it looks straight down), the camera at
    ``height`` (B,) over the floor z = 0."""
    z = F.normalize(up, dim=1)
    axis = torch.zeros_like(z)
    axis[:, 2] = 1
    forward = axis - z * z[:, 2:]
    down = forward.norm(dim=1, keepdim=True) < 1e-3
    image_up = torch.zeros_like(z)
    image_up[:, 1] = -1
    forward = torch.where(down, image_up - z * z[:, 1:2], forward)
    y = F.normalize(forward, dim=1)
    x = torch.linalg.cross(y, z, dim=1)
    out = torch.eye(4, dtype=up.dtype).repeat(len(up), 1, 1)
    out[:, :3, :3] = torch.stack([x, y, z], dim=1)  # rows: the world's axes
    out[:, 2, 3] = height
    return out


def layout_loss(pred: LayoutParams, true: LayoutParams) -> dict[str, Tensor]:
    """The L1 terms: up vector, height (m), centre (m), log size, yaw code."""
    return {
        "up": (pred.up - true.up).abs().sum(1).mean(),
        "height": (pred.height - true.height).abs().mean(),
        "center": (pred.center - true.center).abs().sum(1).mean(),
        "size": (pred.size.log() - true.size.log()).abs().sum(1).mean(),
        "yaw": (pred.yaw - true.yaw).abs().sum(1).mean(),
    }


def build_layout_net(config) -> LayoutNet:
    """The LayoutNet a :class:`~humanscene.config.LayoutNetConfig` describes
    (``config`` kept on it for saving)."""
    net = LayoutNet(config.backbone, config.hidden, config.dropout)
    net.config = config
    return net
