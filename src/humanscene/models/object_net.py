"""ObjectNet: Total3D's object detection network with occlusion masks
(docs/spec.md §6).

Per object: the crop of its 2D box through a ResNet trunk, pooled to 2x2 (512 x
4 = 2048 numbers; at S = 256 this is the 7x7 stride-1 average pool of the
paper); with ``mask``, its occlusion mask (amodal mask minus the person)
through a small CNN, added to those features; with ``relation``, RelationNet
features over the frame's objects, added; with ``box_info``, an encoding of
the box information below, added; then the category one-hot and four heads
(FC 128, LeakyReLU 0.2, Dropout 0.5, FC): size, yaw bins, distance bins, 2D
offset. :mod:`humanscene.models.object_boxes` turns the outputs into
world-frame boxes.

``box_info`` (an extension, on by default) gives the network 6 numbers per
object, as CLIFF does for the person: the 2D box centre relative to the
principal point, its width and height, all over the focal length, and the logs
of the last two; a small MLP (6 -> 256 -> 2048) maps them onto the appearance
features, to which they are added. A crop resized to S x S has lost how large
and where the object is in the image, which is what tells its distance and its
direction from the camera; the paper's network (``box_info=False``) must guess
them from the crop's content and RelationNet's relative geometry alone.

``floor_info`` (an extension, on by default, with ``box_info``) adds 4 numbers
from the camera pose, which the decoder needs anyway: furniture stands on the
floor, so the viewing ray through the middle of the box's bottom edge meets
the floor near the object. They are the log of the distance along that ray
to the floor (0 when the ray does not point down), a flag for that, the
camera's height and the ray's vertical component. docs/results.md measures
what both extensions buy.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import Tensor, nn

from humanscene.config import ObjectNetConfig
from humanscene.constants import OBJECT_CATEGORIES
from humanscene.data.crops import crop_images, crop_masks
from humanscene.geometry.boxes2d import (
    box_centre,
    box_size,
    focal_length,
    from_principal_point,
)
from humanscene.geometry.transforms import floor_hits
from humanscene.models.backbones import build_trunk
from humanscene.models.object_boxes import DISTANCE_BINS, YAW_BINS, BoxParams
from humanscene.models.relation import RelationNet

FEATURE_DIM = 2048
BOX_INFO_DIM = 6
FLOOR_INFO_DIM = 4


def box_info(boxes2d: Tensor, K: Tensor) -> Tensor:
    """(K, 6) box information of (K, 4) image boxes under (K, 3, 3) intrinsics."""
    centre = from_principal_point(box_centre(boxes2d), K)
    size = box_size(boxes2d).clamp_min(1.0)
    scaled = torch.cat([centre, size], dim=1) / focal_length(K)[:, None]
    return torch.cat([scaled, scaled[:, 2:].log()], dim=1)


def floor_info(boxes2d: Tensor, K: Tensor, world_from_camera: Tensor) -> Tensor:
    """(K, 4) floor information of image boxes (see the module docstring)."""
    _, down, hits, distance = floor_hits(boxes2d, K, world_from_camera)
    log_distance = torch.where(hits, distance.log(), torch.zeros_like(distance))
    height = world_from_camera[:, 2, 3]
    return torch.stack([log_distance, hits.to(down), height, -down], dim=1)


def _head(in_dim: int, out_dim: int, hidden: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(in_dim, hidden),
        nn.LeakyReLU(0.2),
        nn.Dropout(dropout),
        nn.Linear(hidden, out_dim),
    )


class MaskEncoder(nn.Module):
    """A small CNN for the (K, 1, S, S) occlusion mask -> (K, 2048)."""

    def __init__(self, out_dim: int = FEATURE_DIM) -> None:
        super().__init__()
        layers, width = [], 1
        for channels in (16, 32, 64, 128):
            layers += [
                nn.Conv2d(width, channels, 3, stride=2, padding=1),
                nn.BatchNorm2d(channels),
                nn.ReLU(),
            ]
            width = channels
        self.convs = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(2), nn.Flatten())
        self.fc = nn.Linear(128 * 4, out_dim)

    def forward(self, masks: Tensor) -> Tensor:
        return self.fc(self.convs(masks))


class ObjectNet(nn.Module):
    """3D boxes of a frame's objects from their crops.

    Args:
        backbone: the image trunk, ``"resnet34"`` (paper), ``"resnet18"`` or
            ``"efficientnet_lite0"`` (ImageNet-pretrained; its pooled 1280
            channels are projected to the 2048 of ResNet's 512).
        crop_size: S, the side of the square object crops (paper 256).
        mask: encode the occlusion mask (the paper's +mask).
        relation: add RelationNet features over the frame's objects.
        box_info: add the box information (see the module docstring).
        floor_info: with ``box_info``, add the floor information too.
        head_hidden: hidden width of each head.
        dropout: dropout in the heads.
        backbone_weights: optional local torchvision weights for the trunk.

    Attributes:
        config: the :class:`~humanscene.config.ObjectNetConfig` it was built
            from, when built by :func:`build_object_net` (saved with its
            weights; ``forward`` never reads it).
    """

    config: ObjectNetConfig | None = None

    def __init__(
        self,
        backbone: str = "resnet34",
        crop_size: int = 256,
        mask: bool = False,
        relation: bool = True,
        box_info: bool = True,
        floor_info: bool = True,
        head_hidden: int = 128,
        dropout: float = 0.5,
        backbone_weights: str | Path | None = None,
    ) -> None:
        super().__init__()
        self.crop_size = crop_size
        self.trunk = build_trunk(backbone, backbone_weights)
        # EfficientNet-Lite0 in bf16 on a compiled runtime: the boxes score
        # as in float32 (docs/results.md "int8"), where HumanNet's pose does not
        self.trunk.runs_float32 = False
        pooled = self.trunk.out_channels * 4
        # a trunk of other than 512 channels is projected to Total3D's width
        self.project = (
            nn.Identity() if pooled == FEATURE_DIM else nn.Linear(pooled, FEATURE_DIM)
        )
        self.pool = (
            nn.AvgPool2d(7, stride=1) if crop_size == 256 else nn.AdaptiveAvgPool2d(2)
        )
        self.mask_encoder = MaskEncoder() if mask else None
        self.relation = RelationNet(FEATURE_DIM) if relation else None
        self.box_encoder = None
        self.floor_info = box_info and floor_info
        if box_info:
            info_dim = BOX_INFO_DIM + (FLOOR_INFO_DIM if self.floor_info else 0)
            self.box_encoder = nn.Sequential(
                nn.Linear(info_dim, 256), nn.ReLU(), nn.Linear(256, FEATURE_DIM)
            )
        in_dim = FEATURE_DIM + len(OBJECT_CATEGORIES)
        self.size_head = _head(in_dim, 3, head_hidden, dropout)
        self.yaw_head = _head(in_dim, 2 * YAW_BINS, head_hidden, dropout)
        self.distance_head = _head(in_dim, 2 * DISTANCE_BINS, head_hidden, dropout)
        self.offset_head = _head(in_dim, 2, head_hidden, dropout)

    def trunk_inputs(self) -> list[tuple[nn.Module, tuple[int, ...]]]:
        """The image trunks and the shapes of their inputs after the batch
        (what :mod:`humanscene.models.runtime` compiles)."""
        side = self.crop_size
        trunks = [(self.trunk, (3, side, side))]
        if self.mask_encoder is not None:
            trunks.append((self.mask_encoder, (1, side, side)))
        return trunks

    def forward(
        self,
        crops: Tensor,
        masks: Tensor | None,
        boxes2d: Tensor,
        categories: Tensor,
        groups: Tensor,
        K: Tensor | None = None,
        world_from_camera: Tensor | None = None,
    ) -> BoxParams:
        """Head outputs for K objects.

        Args:
            crops: (K, 3, S, S) normalised image crops.
            masks: (K, 1, S, S) occlusion masks, or None without ``mask``.
            boxes2d: (K, 4) the crops' image boxes.
            categories: (K,) indices into ``OBJECT_CATEGORIES``.
            groups: (K,) frame index of each object (relations stay in a frame).
            K: (K, 3, 3) each object's camera intrinsics (needed with ``box_info``).
            world_from_camera: (K, 4, 4) each object's camera pose (needed with
                ``floor_info``).
        """
        features = self.project(self.pool(self.trunk(crops)).flatten(1))
        if self.mask_encoder is not None:
            if masks is None:
                raise ValueError("this ObjectNet uses occlusion masks; pass masks")
            features = features + self.mask_encoder(masks.to(features.dtype))
        if self.box_encoder is not None:
            if K is None:
                raise ValueError("this ObjectNet uses box information; pass K")
            info = box_info(boxes2d.float(), K.float())
            if self.floor_info:
                if world_from_camera is None:
                    raise ValueError(
                        "this ObjectNet uses floor information; pass the pose"
                    )
                floor = floor_info(
                    boxes2d.float(), K.float(), world_from_camera.float()
                )
                info = torch.cat([info, floor], dim=1)
            features = features + self.box_encoder(info.to(features))
        if self.relation is not None:
            features = features + self.relation(features, boxes2d, groups)
        one_hot = nn.functional.one_hot(categories, len(OBJECT_CATEGORIES)).to(features)
        x = torch.cat([features, one_hot], dim=1)
        yaw, distance = self.yaw_head(x), self.distance_head(x)
        return BoxParams(
            size_delta=self.size_head(x),
            yaw_logits=yaw[:, :YAW_BINS],
            yaw_residual=yaw[:, YAW_BINS:],
            distance_logits=distance[:, :DISTANCE_BINS],
            distance_residual=distance[:, DISTANCE_BINS:],
            offset=self.offset_head(x),
        )


def build_object_net(config: ObjectNetConfig) -> ObjectNet:
    """The ObjectNet a config describes (``config`` kept on it for saving)."""
    net = ObjectNet(
        backbone=config.backbone,
        crop_size=config.crop_size,
        mask=config.mask,
        relation=config.relation,
        box_info=config.box_info,
        floor_info=config.floor_info,
        head_hidden=config.head_hidden,
        dropout=config.dropout,
    )
    net.config = config
    return net


def object_net_inputs(
    net: ObjectNet,
    images: Tensor,
    boxes2d: Tensor,
    frames: Tensor,
    occlusion: Tensor | None,
) -> tuple[Tensor, Tensor | None]:
    """Crops (channels-last) and, when ``net`` reads masks, occlusion-mask
    crops of ``boxes2d``: the one preprocessing path of training, evaluation
    and inference. ``occlusion`` is (K, H, W), needed only with masks."""
    crops = crop_images(images, boxes2d, frames, net.crop_size)
    crops = crops.contiguous(memory_format=torch.channels_last)
    if net.mask_encoder is None:
        return crops, None
    if occlusion is None:
        raise ValueError("this ObjectNet uses occlusion masks; pass them")
    return crops, crop_masks(occlusion, boxes2d, net.crop_size)
