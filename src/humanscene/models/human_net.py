"""HumanNet: the CLIFF regressor with object awareness (docs/spec.md §7).

The person's square crop goes through a ResNet trunk (2048 numbers: ResNet-50
pooled globally, ResNet-18/34 pooled to 2x2); with ``relation``, RelationNet's
feature of the person against the frame's objects (their crops through a
ResNet-18/34 trunk, pooled to 2x2) is added; CLIFF's box information is
appended; then HMR's iterative regressor refines 6D joint rotations, shape and
the crop camera ``(s, tx, ty)`` from mean parameters in 3 steps.

``floor_info`` (an extension, on by default; the paper's network has none)
adds, through a small MLP (8 -> 256 -> 2048), what the camera pose says about
where the person is: the viewing ray through the middle of the person box's
bottom edge meets the floor where the feet usually are. The 8 numbers are a
flag that the pose is known (all zero otherwise, as without a camera), a flag
that the ray meets the floor, the log of that point's depth, the camera's
height, the crop scale ``s`` a root at that depth would have, and the world's
up direction in the camera frame. Where the floor point is known, the
regressed crop scale is also taken relative to it
(:func:`floor_scaled_camera`), so the network predicts the root's depth as a
ratio to the feet's rather than from nothing. With ``positive_scale`` the crop
scale is also positive by construction, ``s = 0.9 exp((s' - 0.9) / 0.9)`` of
the regressed ``s'`` (equal to it, with slope 1, at the mean): the linear
``s`` of CLIFF can cross zero.

``heading_bins`` (an extension, 12 by default; 0 is the paper's pure 6D
regression) classifies the root's heading, its turn about the vertical, into
bins of ``360 / heading_bins`` degrees, as ObjectNet classifies object yaw: a
regressed rotation hedges between headings a crop cannot tell apart. The root
rotation is ``level @ Rz(bin centre) @ R6D`` with ``level``
(:func:`level_frames`) the frame of an upright person facing the camera along
the ray through the crop's centre (upright from the camera pose's gravity
where it is known, the camera's up otherwise) and ``R6D`` the regressor's
rotation, left with the heading within half a bin and the tilt. In training the
true bin is used (:func:`heading_targets`), at inference the most likely one.
docs/results.md measures what each extension buys.

``pose_input`` and ``mask_input`` (extensions, off in the paper's network)
give it what BlazePose (:mod:`humanscene.data.detect`) sees of the person,
inputs that look alike in renders and photos (as STRAPS, Sengupta et al. 2020,
learns from silhouettes and joints): the 33 keypoints in the crop's [-1, 1]
coordinates with their visibility, the 33 metric world landmarks and a flag
that BlazePose found the person (199 numbers, zero where it did not), through
an MLP (199 -> 512 -> 2048) added to the feature; and the person mask, cut to
the crop, as a fourth input plane of the trunk (its weights start at zero).
Training drops them at random (:mod:`humanscene.train.human`), so missing or
wrong keypoints do not break it. ``backbone="efficientnet_lite0"`` is the
ImageNet-pretrained trunk (:mod:`humanscene.models.backbones`), its 1280
pooled numbers taken to 2048 by a linear layer.

Frames: the regressed root rotation is in the *camera-aligned body frame*: the
body model's canonical frame (z up, facing -y) turned by ``CAMERA_FROM_BODY``
into the camera's (x right, y down, z forward), so identity is a person
upright and facing the camera, the regressor's natural mean. The crop camera
gives the root's camera-frame position (docs/spec.md §7); ``world_from_camera``
then places the body in the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import roma
import torch
from torch import Tensor, nn

from humanscene.body import BodyModel, load_body_model
from humanscene.config import HumanNetConfig
from humanscene.constants import BLAZEPOSE_LANDMARKS, CONTACT_SEGMENTS
from humanscene.data.crops import crop_images, crop_masks
from humanscene.geometry.boxes2d import (
    box_centre,
    box_size,
    focal_length,
    from_principal_point,
)
from humanscene.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix, rotation_z
from humanscene.geometry.transforms import floor_hits, ray_directions
from humanscene.models.backbones import ResNetTrunk, build_trunk
from humanscene.models.relation import RelationNet

FEATURE_DIM = 2048
BOX_INFO_DIM = 3
FLOOR_INFO_DIM = 8
POSE_INPUT_DIM = 2 * BLAZEPOSE_LANDMARKS * 3 + 1
KEYPOINT_RANGE = 3.0  # crop coordinates are clamped to [-3, 3]
CROP_SAMPLING = 2  # roi_align samples a side per crop pixel (data/crops.py)
CAMERA_INIT = (0.9, 0.0, 0.0)

CAMERA_FROM_BODY = torch.tensor([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
"""Rotation from the body models' canonical frame (z up, facing -y, left +x)
to the camera frame: up becomes -y, facing becomes -z (towards the camera)."""


def person_crop_boxes(boxes: Tensor, scale: float = 1.1) -> Tensor:
    """Square crop boxes (B, 4) around person boxes (B, 4): side ``scale`` x the
    longer side, same centre (CLIFF's crop for square inputs)."""
    centre = box_centre(boxes)
    half = scale * box_size(boxes).amax(dim=1, keepdim=True) / 2
    return torch.cat([centre - half, centre + half], dim=1)


def bbox_info(crop_boxes: Tensor, K: Tensor) -> Tensor:
    """CLIFF's standardised box information (B, 3) of square crop boxes.

    ``[(cx - px)/f * 2.8, (cy - py)/f * 2.8, (b - 0.24 f) / (0.06 f)]`` with
    (px, py) the principal point (docs/spec.md: the image centre, which it is unless the
    camera says otherwise).
    """
    f = focal_length(K)[:, None]
    centre = from_principal_point(box_centre(crop_boxes), K)
    side = crop_boxes[:, 2:3] - crop_boxes[:, 0:1]
    return torch.cat([centre / f * 2.8, (side - 0.24 * f) / (0.06 * f)], dim=1)


def person_floor_info(
    person_boxes: Tensor,
    crop_boxes: Tensor,
    K: Tensor,
    world_from_camera: Tensor | None = None,
) -> Tensor:
    """(B, 8) floor information of person boxes (see the module docstring);
    zeros when the camera pose is unknown (``world_from_camera`` None)."""
    if world_from_camera is None:
        return person_boxes.new_zeros(len(person_boxes), FLOOR_INFO_DIM)
    ray_cam, _, hits, distance = floor_hits(person_boxes, K, world_from_camera)
    rotation, height = world_from_camera[:, :3, :3], world_from_camera[:, 2, 3]
    depth = (distance * ray_cam[:, 2]).clamp_min(0.1)
    side = crop_boxes[:, 2] - crop_boxes[:, 0]
    scale = 2 * focal_length(K) / (side.clamp_min(1.0) * depth)
    zero = torch.zeros_like(depth)
    numbers = [
        torch.ones_like(depth),
        hits.to(depth),
        torch.where(hits, depth.log(), zero),
        height,
        torch.where(hits, scale, zero),
    ]
    return torch.cat([torch.stack(numbers, dim=1), rotation[:, 2]], dim=1)


def floor_scaled_camera(
    camera: Tensor, floor: Tensor, positive: bool = False
) -> Tensor:
    """The regressed crop camera (B, 3) with its scale taken relative to the
    floor's: ``s * s_floor / 0.9`` where the floor point is known (0.9 is the
    regressor's mean scale), unchanged elsewhere. The regressor then predicts
    the root's depth as a ratio to the feet's, near 1 for a standing person.
    With ``positive``, ``s`` is first mapped to ``0.9 exp((s - 0.9) / 0.9)``."""
    mean = CAMERA_INIT[0]
    scale = camera[:, :1]
    if positive:
        scale = mean * torch.exp((scale - mean) / mean)
    known = (floor[:, 0] > 0) & (floor[:, 1] > 0)
    ratio = torch.where(known, floor[:, 4] / mean, torch.ones_like(floor[:, 4]))
    return torch.cat([scale * ratio[:, None], camera[:, 1:]], dim=1)


def _horizontal(vectors: Tensor, up: Tensor) -> Tensor:
    """Vectors (B, 3) with their component along ``up`` (B, 3) removed."""
    return vectors - (vectors * up).sum(-1, keepdim=True) * up


def level_frames(crop_boxes: Tensor, K: Tensor, floor: Tensor | None) -> Tensor:
    """(B, 3, 3) root rotations, in the camera-aligned body frame, of upright
    people facing the camera along the ray through each crop's centre: upright
    is the world's up where ``floor`` (:func:`person_floor_info`) knows it, the
    camera's up (-y) elsewhere. The heading bins turn about their vertical."""
    batch, device = len(crop_boxes), crop_boxes.device
    crop_boxes, K = crop_boxes.float(), K.float()
    up = torch.tensor([0.0, -1.0, 0.0], device=device).expand(batch, 3)
    if floor is not None:
        up = torch.where(floor[:, :1] > 0, floor[:, 5:8].float(), up)
    up = torch.nn.functional.normalize(up, dim=-1)
    forward = _horizontal(ray_directions(box_centre(crop_boxes)[:, None], K)[:, 0], up)
    image_up = _horizontal(torch.tensor([0.0, -1.0, 0.0], device=device), up)
    steep = forward.norm(dim=-1, keepdim=True) < 1e-4  # looking straight down
    forward = torch.nn.functional.normalize(
        torch.where(steep, image_up, forward), dim=-1
    )
    camera_axes = torch.stack(
        [torch.linalg.cross(forward, up, dim=-1), forward, up], dim=-1
    )
    return CAMERA_FROM_BODY.to(camera_axes).T @ camera_axes


def heading_centres(bins: Tensor, count: int) -> Tensor:
    """Heading (rad) of bin indices (B,); bin 0 faces the camera."""
    return bins.float() * (2 * math.pi / count)


def heading_targets(root: Tensor, level: Tensor, count: int) -> Tensor:
    """The heading bin (B,) of true root rotations (B, 3, 3) (camera-aligned
    body frame): the twist about the vertical of ``level^T @ root``, rounded to
    the nearest of ``count`` bin centres."""
    quaternion = roma.rotmat_to_unitquat(level.transpose(1, 2) @ root)  # x y z w
    heading = 2 * torch.atan2(quaternion[:, 2], quaternion[:, 3])
    return torch.round(heading / (2 * math.pi / count)).long() % count


def headed_roots(level: Tensor, bins: Tensor, count: int, rotation: Tensor) -> Tensor:
    """Root rotations ``level @ Rz(bin centre) @ rotation`` (B, 3, 3)."""
    return level @ rotation_z(heading_centres(bins, count)).to(level) @ rotation


def crop_to_full_translation(camera: Tensor, crop_boxes: Tensor, K: Tensor) -> Tensor:
    """Camera-frame root position (B, 3) from crop cameras ``(s, tx, ty)`` (B, 3).

    ``tz = 2 f / (b s)``, ``Tx = tx + 2 (cx - px) / (b s)``, ``Ty = ty + 2 (cy -
    py) / (b s)`` (CLIFF; docs/spec.md §7).
    """
    f = focal_length(K)
    centre = from_principal_point(box_centre(crop_boxes), K)
    bs = (crop_boxes[:, 2] - crop_boxes[:, 0]) * camera[:, 0]
    bs = torch.where(bs.abs() < 1e-6, torch.full_like(bs, 1e-6), bs)
    tz = 2 * f / bs
    txy = camera[:, 1:] + 2 * centre / bs[:, None]
    return torch.cat([txy, tz[:, None]], dim=1)


@dataclass
class HumanParams:
    """HumanNet's output for B people.

    Attributes:
        pose: (B, J, 3, 3) joint rotations; ``pose[:, 0]`` in the camera-aligned
            body frame (see the module docstring).
        shape: (B, S) body-model shape parameters.
        camera: (B, 3) crop camera ``(s, tx, ty)``.
        transl: (B, 3) the root's camera-frame position.
        heading_logits: (B, heading_bins) with ``heading_bins``, else None.
        contact_logits: (B, 7) per contact segment (``CONTACT_SEGMENTS``)
            with ``contact_head``, else None.
    """

    pose: Tensor
    shape: Tensor
    camera: Tensor
    transl: Tensor
    heading_logits: Tensor | None = None
    contact_logits: Tensor | None = None


def _pool(trunk: nn.Module) -> nn.Module:
    """Pool a trunk's map to 2048 numbers: 2048 x 1 x 1 or 512 x 2 x 2 for the
    ResNets, 1280 x 1 x 1 then a linear layer for EfficientNet."""
    if trunk.out_channels in (FEATURE_DIM, FEATURE_DIM // 4):
        return nn.AdaptiveAvgPool2d(1 if trunk.out_channels == FEATURE_DIM else 2)
    return nn.Sequential(
        nn.AdaptiveAvgPool2d(1),
        nn.Flatten(),
        nn.Linear(trunk.out_channels, FEATURE_DIM),
    )


def pose_input(keypoints: Tensor, world: Tensor, crop_boxes: Tensor) -> Tensor:
    """(B, 199) BlazePose input of people: keypoints (B, 33, 3) (pixels and
    visibility, all zero where BlazePose found nobody) in the crop's [-1, 1]
    coordinates, world landmarks (B, 33, 3) and a found flag."""
    centre = box_centre(crop_boxes)[:, None]
    half = box_size(crop_boxes)[:, None, :1] / 2
    found = (keypoints[..., 2] > 0).any(dim=1, keepdim=True).to(keypoints)
    uv = ((keypoints[..., :2] - centre) / half).clamp(-KEYPOINT_RANGE, KEYPOINT_RANGE)
    points = torch.cat([uv, keypoints[..., 2:]], dim=-1) * found[:, :, None]
    return torch.cat(
        [points.flatten(1), (world * found[:, :, None]).flatten(1), found], 1
    )


class HumanNet(nn.Module):
    """Body pose, shape and camera-frame position of people from their crops.

    Args:
        pose_joints: J, the body model's number of pose joints.
        shape_dim: S, its number of shape parameters.
        shape_range: ``(low, high)`` when the shape parameters are bounded
            (anny's phenotypes lie in [0, 1]): the regressor then works on
            logits and a sigmoid maps them into the range; None for unbounded
            shapes (SMPL betas).
        backbone: the person trunk, ``"resnet50"`` (paper), ``"resnet18"``,
            ``"resnet34"`` or ``"efficientnet_lite0"`` (ImageNet-pretrained).
        crop_size: side of the square person crop (paper 224).
        crop_scale: crop side over the longer side of the person box.
        relation: add the RelationNet feature against the frame's objects.
        object_backbone: the objects' trunk for that feature (resnet18/34).
        object_crop_size: side of the object crops it reads.
        floor_info: read the floor information (see the module docstring).
        positive_scale: with ``floor_info``, keep the crop scale positive.
        heading_bins: classify the root's heading into this many bins (0: none).
        pose_input: read BlazePose's keypoints and world landmarks.
        mask_input: read BlazePose's person mask as a fourth input plane.
        contact_head: predict the contact segments that touch something.
        iterations: iterative-regressor steps.
        hidden: width of the regressor's two hidden layers.
        dropout: dropout after each of them.
        backbone_weights: optional local torchvision weights for the person trunk.

    Attributes:
        config: the :class:`~humanscene.config.HumanNetConfig` it was built
            from, when built by :func:`build_human_net` (saved with its
            weights; ``forward`` never reads it).
    """

    config: HumanNetConfig | None = None

    def __init__(
        self,
        pose_joints: int = 24,
        shape_dim: int = 6,
        shape_range: tuple[float, float] | None = (0.0, 1.0),
        backbone: str = "resnet50",
        crop_size: int = 224,
        crop_scale: float = 1.1,
        relation: bool = True,
        object_backbone: str = "resnet34",
        object_crop_size: int = 128,
        floor_info: bool = True,
        positive_scale: bool = True,
        heading_bins: int = 12,
        pose_input: bool = False,
        mask_input: bool = False,
        contact_head: bool = False,
        iterations: int = 3,
        hidden: int = 1024,
        dropout: float = 0.5,
        backbone_weights: str | Path | None = None,
    ) -> None:
        super().__init__()
        self.pose_joints, self.shape_dim, self.shape_range = (
            pose_joints,
            shape_dim,
            shape_range,
        )
        self.crop_size, self.crop_scale = crop_size, crop_scale
        self.object_crop_size = object_crop_size
        self.positive_scale = positive_scale
        self.heading_bins, self.iterations = heading_bins, iterations
        self.mask_input = mask_input
        self.trunk = build_trunk(backbone, backbone_weights, int(mask_input))
        self.pool = _pool(self.trunk)
        self.object_trunk = self.relation = None
        if relation:
            self.object_trunk = ResNetTrunk(object_backbone)
            if self.object_trunk.out_channels * 4 != FEATURE_DIM:
                raise ValueError("object_backbone must be resnet18 or resnet34")
            self.object_pool = nn.AdaptiveAvgPool2d(2)
            self.relation = RelationNet(FEATURE_DIM)
        self.floor_encoder = None
        if floor_info:
            self.floor_encoder = nn.Sequential(
                nn.Linear(FLOOR_INFO_DIM, 256), nn.ReLU(), nn.Linear(256, FEATURE_DIM)
            )
        self.pose_encoder = None
        if pose_input:
            self.pose_encoder = nn.Sequential(
                nn.Linear(POSE_INPUT_DIM, 512), nn.ReLU(), nn.Linear(512, FEATURE_DIM)
            )
        state_dim = 6 * pose_joints + shape_dim + 3
        self.regressor = nn.Sequential(
            nn.Linear(FEATURE_DIM + BOX_INFO_DIM + state_dim, hidden),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Dropout(dropout),
        )
        self.decoders = nn.ModuleList(
            nn.Linear(hidden, n) for n in (6 * pose_joints, shape_dim, 3)
        )
        for decoder in self.decoders:
            nn.init.xavier_uniform_(decoder.weight, gain=0.01)
            nn.init.zeros_(decoder.bias)
        self.heading = None
        if heading_bins:
            self.heading = nn.Linear(hidden, heading_bins)
        self.contact = None
        if contact_head:
            self.contact = nn.Linear(hidden, len(CONTACT_SEGMENTS))
        mean_pose = matrix_to_rot6d(torch.eye(3).expand(pose_joints, 3, 3))
        self.register_buffer("mean_pose", mean_pose.reshape(-1).clone())
        self.register_buffer("mean_shape", torch.zeros(shape_dim))
        self.register_buffer("mean_camera", torch.tensor(CAMERA_INIT))

    @property
    def reads_blazepose(self) -> bool:
        """Whether it reads BlazePose's keypoints or mask."""
        return self.pose_encoder is not None or self.mask_input

    def shape_values(self, raw: Tensor) -> Tensor:
        """Body-model shape parameters from the regressor's raw numbers."""
        if self.shape_range is None:
            return raw
        low, high = self.shape_range
        return low + (high - low) * torch.sigmoid(raw)

    def trunk_inputs(self) -> list[tuple[nn.Module, tuple[int, ...]]]:
        """The image trunks and the shapes of their inputs after the batch
        (what :mod:`humanscene.models.runtime` compiles)."""
        side = self.crop_size
        trunks = [(self.trunk, (3 + int(self.mask_input), side, side))]
        if self.object_trunk is not None:
            side = self.object_crop_size
            trunks.append((self.object_trunk, (3, side, side)))
        return trunks

    def features(
        self,
        crops: Tensor,
        crop_boxes: Tensor,
        object_crops: Tensor | None,
        object_boxes: Tensor | None,
        object_frames: Tensor | None,
        object_features: Tensor | None = None,
    ) -> Tensor:
        """(B, 2048) person features, with the relation feature when enabled."""
        features = self.pool(self.trunk(crops)).flatten(1)
        if self.relation is None:
            return features
        given = object_crops is not None or object_features is not None
        if not given or object_boxes is None or object_frames is None:
            raise ValueError("this HumanNet relates people to objects; pass them")
        people = len(features)
        objects = object_features
        if objects is None:
            objects = self.object_features(object_crops)
        relation = self.relation(
            torch.cat([features, objects.to(features.dtype)]),
            torch.cat([crop_boxes, object_boxes]),
            torch.cat([torch.arange(people, device=features.device), object_frames]),
        )
        return features + relation[:people]

    def object_features(self, object_crops: Tensor) -> Tensor:
        """(K, 2048) the objects' features (the object trunk, pooled) from
        their crops: what ``forward`` makes of ``object_crops``, made apart
        where the same objects serve several people."""
        return self.object_pool(self.object_trunk(object_crops)).flatten(1)

    def forward(
        self,
        crops: Tensor,
        crop_boxes: Tensor,
        K: Tensor,
        object_crops: Tensor | None = None,
        object_boxes: Tensor | None = None,
        object_frames: Tensor | None = None,
        floor: Tensor | None = None,
        heading: Tensor | None = None,
        pose: Tensor | None = None,
        object_features: Tensor | None = None,
    ) -> HumanParams:
        """Regress B people.

        Args:
            crops: (B, 3, S, S) normalised square person crops (with
                ``mask_input``, a fourth plane: the person mask in [0, 1]).
            crop_boxes: (B, 4) their image boxes (square, see
                :func:`person_crop_boxes`).
            K: (B, 3, 3) each person's camera intrinsics.
            object_crops: (K, 3, s, s) crops of the frames' objects (relation).
            object_boxes: (K, 4) their image boxes.
            object_frames: (K,) which person's frame each object is in.
            floor: (B, 8) :func:`person_floor_info` (with ``floor_info``; None
                is an unknown camera pose).
            heading: (B,) heading bins to build the root from (training, see
                :func:`heading_targets`); None takes the most likely ones.
            pose: (B, 199) :func:`pose_input` (with ``pose_input``; None is
                BlazePose finding nobody).
            object_features: (K, 2048) :meth:`object_features` of the
                objects' crops, in place of ``object_crops``.
        """
        x = self.features(
            crops, crop_boxes, object_crops, object_boxes, object_frames,
            object_features,
        )  # fmt: skip
        if self.floor_encoder is not None:
            if floor is None:
                floor = x.new_zeros(len(x), FLOOR_INFO_DIM)
            x = x + self.floor_encoder(floor.to(x))
        if self.pose_encoder is not None:
            if pose is None:
                pose = x.new_zeros(len(x), POSE_INPUT_DIM)
            x = x + self.pose_encoder(pose.to(x))
        x = torch.cat([x, bbox_info(crop_boxes.float(), K.float()).to(x)], dim=1)
        batch = len(x)
        joints = self.mean_pose.expand(batch, -1).to(x)
        shape = self.mean_shape.expand(batch, -1).to(x)
        camera = self.mean_camera.expand(batch, -1).to(x)
        for _ in range(self.iterations):
            hidden = self.regressor(torch.cat([x, joints, shape, camera], dim=1))
            joints = joints + self.decoders[0](hidden)
            shape = shape + self.decoders[1](hidden)
            camera = camera + self.decoders[2](hidden)
        joints, shape, camera = joints.float(), shape.float(), camera.float()
        if floor is not None and self.floor_encoder is not None:
            camera = floor_scaled_camera(camera, floor.float(), self.positive_scale)
        rotations = rot6d_to_matrix(joints.view(batch, self.pose_joints, 6))
        logits = None
        if self.heading is not None:
            logits = self.heading(hidden).float()
            bins = logits.argmax(dim=1) if heading is None else heading
            with torch.autocast(x.device.type, enabled=False):  # rotations: float32
                level = level_frames(crop_boxes, K, floor)
                root = headed_roots(level, bins, self.heading_bins, rotations[:, 0])
            rotations = torch.cat([root[:, None], rotations[:, 1:]], dim=1)
        return HumanParams(
            pose=rotations,
            shape=self.shape_values(shape),
            camera=camera,
            transl=crop_to_full_translation(camera, crop_boxes.float(), K.float()),
            heading_logits=logits,
            contact_logits=None
            if self.contact is None
            else self.contact(hidden).float(),
        )


def camera_frame_body(body, params: HumanParams):
    """Vertices and joints (camera frame) of HumanNet's output through ``body``,
    in float32 even under autocast (bfloat16 skinning is off by millimetres)."""
    rest = torch.zeros_like(params.transl)
    with torch.autocast(rest.device.type, enabled=False):
        out = body(params.pose.float(), params.shape.float(), rest.float())
    turn = CAMERA_FROM_BODY.to(params.transl)
    vertices = out.vertices.to(rest) @ turn.T + params.transl[:, None]
    joints = out.joints.to(rest) @ turn.T + params.transl[:, None]
    return vertices, joints


def pose_in_camera(pose: Tensor, transl: Tensor, world_from_camera: Tensor):
    """World-frame pose (B, J, 3, 3) and root (B, 3) -> HumanNet's frames: root
    rotation in the camera-aligned body frame and camera-frame root position."""
    camera_from_world = world_from_camera[:, :3, :3].transpose(1, 2)
    turn = CAMERA_FROM_BODY.to(pose)
    root = turn.T @ camera_from_world @ pose[:, 0]
    position = (camera_from_world @ (transl - world_from_camera[:, :3, 3])[..., None])[
        ..., 0
    ]
    return torch.cat([root[:, None], pose[:, 1:]], dim=1), position


def params_in_camera(
    pose: Tensor, shape: Tensor, transl: Tensor, world_from_camera: Tensor
) -> HumanParams:
    """World-frame bodies as HumanNet's output would give them (the ground truth
    of its loss and metrics): root in the camera-aligned body frame, root
    position in the camera frame, no crop camera."""
    pose, position = pose_in_camera(pose, transl, world_from_camera)
    return HumanParams(pose, shape, torch.zeros_like(position), position)


def pose_in_world(pose: Tensor, transl: Tensor, world_from_camera: Tensor):
    """The inverse of :func:`pose_in_camera`: world-frame pose and root."""
    rotation = world_from_camera[:, :3, :3]
    root = rotation @ CAMERA_FROM_BODY.to(pose) @ pose[:, 0]
    position = (rotation @ transl[..., None])[..., 0] + world_from_camera[:, :3, 3]
    return torch.cat([root[:, None], pose[:, 1:]], dim=1), position


def human_net_inputs(
    net: HumanNet,
    images: Tensor,
    person_boxes: Tensor,
    K: Tensor,
    object_boxes: Tensor | None = None,
    object_frames: Tensor | None = None,
    world_from_camera: Tensor | None = None,
    keypoints: Tensor | None = None,
    world: Tensor | None = None,
    masks: Tensor | None = None,
    person_images: Tensor | None = None,
    object_images: Tensor | None = None,
    object_features: Tensor | None = None,
) -> dict:
    """``net``'s keyword inputs for B people (their (B, 4) boxes and (B, 3, 3)
    intrinsics) in images (N, 3, H, W): person b is in image
    ``person_images[b]`` (by default image b); with ``relation`` the object
    boxes, the person each is related to (``object_frames``) and the image it
    is cut from (``object_images``, by default the same), with ``floor_info``
    the (B, 4, 4) camera poses (None: unknown), with ``pose_input``
    BlazePose's keypoints and world landmarks (B, 33, 3) and with
    ``mask_input`` its person masks (B, H, W) (None: not found): the one
    preprocessing path of training, evaluation and inference. Given the
    objects' ``object_features`` (:meth:`HumanNet.object_features`), their
    crops are not cut."""
    crop_boxes = person_crop_boxes(person_boxes, net.crop_scale)
    frames = person_images
    if frames is None:
        frames = torch.arange(len(person_boxes), device=images.device)
    if object_images is None:
        object_images = object_frames
    crops = crop_images(images, crop_boxes, frames, net.crop_size, CROP_SAMPLING)
    if net.mask_input:
        if masks is None or not masks.any():  # nobody found: empty planes
            planes = crops.new_zeros(len(person_boxes), 1, *crops.shape[-2:])
        else:
            planes = crop_masks(masks, crop_boxes.float(), net.crop_size)
        crops = torch.cat([crops, planes.to(crops)], dim=1)
    inputs = {
        "crops": crops.contiguous(memory_format=torch.channels_last),
        "crop_boxes": crop_boxes,
        "K": K,
    }
    if net.floor_encoder is not None:
        pose = None if world_from_camera is None else world_from_camera.float()
        inputs["floor"] = person_floor_info(
            person_boxes.float(), crop_boxes.float(), K.float(), pose
        )
    if net.relation is not None:
        if object_boxes is None or object_frames is None:
            raise ValueError("this HumanNet relates people to objects; pass them")
        inputs.update(object_boxes=object_boxes, object_frames=object_frames)
        if object_features is not None:
            inputs["object_features"] = object_features
        else:
            inputs["object_crops"] = object_crops(
                net, images, object_boxes, object_images
            )
    if net.pose_encoder is not None and keypoints is not None:
        world = torch.zeros_like(keypoints) if world is None else world
        inputs["pose"] = pose_input(
            keypoints.float(), world.float(), crop_boxes.float()
        )
    return inputs


def object_crops(
    net: HumanNet, images: Tensor, boxes: Tensor, frames: Tensor
) -> Tensor:
    """The crops (K, 3, s, s) of HumanNet's object trunk: objects' boxes (K, 4)
    in images (N, 3, H, W), box k in image ``frames[k]``."""
    crops = crop_images(images, boxes, frames, net.object_crop_size, CROP_SAMPLING)
    return crops.contiguous(memory_format=torch.channels_last)


def body_model_for(config: HumanNetConfig) -> BodyModel:
    """The body model a HumanNet config names (with its model files, if any)."""
    kwargs = {"model_path": config.body_model_path} if config.body_model_path else {}
    return load_body_model(config.body_model, **kwargs)


def build_human_net(config: HumanNetConfig, body: BodyModel | None = None) -> HumanNet:
    """The HumanNet a config describes, sized for its body model (loaded from
    the config when not given); ``config`` is kept on it for saving."""
    body = body_model_for(config) if body is None else body
    net = HumanNet(
        pose_joints=len(body.pose_joints),
        shape_dim=body.shape_dim,
        shape_range=(0.0, 1.0) if body.name == "anny" else None,
        backbone=config.backbone,
        crop_size=config.crop_size,
        crop_scale=config.crop_scale,
        relation=config.relation,
        object_backbone=config.object_backbone,
        object_crop_size=config.object_crop_size,
        floor_info=config.floor_info,
        positive_scale=config.positive_scale,
        heading_bins=config.heading_bins,
        pose_input=config.pose_input,
        mask_input=config.mask_input,
        contact_head=config.contact_head,
        iterations=config.iterations,
        hidden=config.hidden,
        dropout=config.dropout,
    )
    net.config = config
    return net
