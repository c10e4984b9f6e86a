"""Nested dataclass configs. Each is saved beside the checkpoints it made and read
back by ``load_config``; ``--set key=value`` edits them from the command line."""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from humanscene.errors import InputError
from humanscene.files import write_atomic


@dataclass
class GraphConfig:
    """How scenes become graphs (docs/spec.md §4)."""

    center: bool = True
    """Subtract the mean of all the scene's corners from the node features."""
    node_type: bool = False
    """Append a one-hot of the node's category or segment (an extension)."""
    segment_box: str = "plane"
    """Body-segment boxes: "plane" (paper's per-plane PCA) or "pca" (3D PCA)."""


@dataclass
class DiscriminatorConfig:
    """The PNA graph discriminator (docs/spec.md §5)."""

    hidden: int = 75
    """Width of every PNAConv layer."""
    layers: int = 4
    """Number of PNAConv layers."""
    towers: int = 5
    """PNAConv towers (hidden must divide by it)."""
    divide_input: bool = True
    """Split each layer's input across the towers (PNAConv's divide_input)."""
    pre_layers: int = 1
    """PNAConv pre-aggregation layers."""
    post_layers: int = 1
    """PNAConv post-aggregation layers."""
    aggregators: tuple[str, ...] = ("mean", "min", "max", "std")
    """PNA aggregators."""
    scalers: tuple[str, ...] = ("identity", "amplification", "attenuation")
    """PNA degree scalers."""
    head: tuple[int, ...] = (50, 25)
    """Hidden widths of the fully connected head after pooling (then 1)."""


@dataclass
class ObjectNetConfig:
    """ObjectNet (docs/spec.md §6): the paper's network, with two extensions on
    by default (``box_info``, ``floor_info``; False for the paper's)."""

    backbone: str = "resnet34"
    """Image trunk: "resnet34" (paper), "resnet18" (light) or
    "efficientnet_lite0" (ImageNet-pretrained, photo)."""
    crop_size: int = 256
    """Side of the square object crops, pixels (paper 256)."""
    mask: bool = False
    """Feed the occlusion mask (the paper's +mask); off is the Total3D baseline."""
    relation: bool = True
    """Add RelationNet features over the frame's objects."""
    box_info: bool = True
    """Give the heads the 2D box's place and size in the full image, divided by the
    focal length (CLIFF's box information; an extension: the paper's network
    sees crops only, which carry no absolute scale). False is the paper's."""
    floor_info: bool = True
    """Also give them where the viewing ray through the box's bottom edge meets the
    floor (z = 0), from the camera pose (an extension: furniture stands on the
    floor). Only used with ``box_info``."""
    head_hidden: int = 128
    """Hidden width of each head."""
    dropout: float = 0.5
    """Dropout in the heads."""


@dataclass
class TrainerConfig:
    """Where training runs: Lightning's Trainer settings (its DDP across
    devices and nodes). ``batch_size`` stays the global batch: each of the
    ``devices * num_nodes`` processes takes its share, and the learning rate
    is the rate for that global batch."""

    accelerator: str = "auto"
    """"auto", "cpu" or "gpu"."""
    devices: int = 1
    """Devices (processes) per node."""
    num_nodes: int = 1
    """Machines (under SLURM or torchrun, their environment names the ranks)."""
    strategy: str = "auto"
    """Lightning's strategy: "auto" (one device) or "ddp" (several)."""
    max_steps: int = -1
    """Stop after this many optimiser steps (-1: the epochs decide)."""


@dataclass
class TrainConfig:
    """What every trainer takes: data as graphs, passes, batches, rate, seed,
    and where it runs."""

    graph: GraphConfig = field(default_factory=GraphConfig)
    trainer: TrainerConfig = field(default_factory=TrainerConfig)
    epochs: int = 10
    """Passes over the training frames."""
    batch_size: int = 32
    """Frames per batch, over all processes together."""
    lr: float = 1e-4
    """Adam learning rate (of the global batch)."""
    seed: int = 0
    """Random seed (initialisation, order, augmentation)."""


@dataclass
class DiscriminatorTrainConfig(TrainConfig):
    """The standalone plausibility check (``humanscene train discriminator``)."""

    model: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    epochs: int = 60
    """Passes over the training frames (each frame once real, once corrupted)."""
    batch_size: int = 64
    """Frames per batch; each gives a real and a corrupted graph."""
    lr: float = 1e-3
    """Adam learning rate."""
    weight_decay: float = 0.0
    """Adam weight decay."""
    augment: bool = True
    """Move each training scene rigidly at random (turn about z, slide on the floor)."""
    eval_copies: int = 4
    """Corrupted copies of each test frame per corruption kind and magnitude."""
    compile: bool = True
    """torch.compile the discriminator: about 40 s once, then faster steps."""


@dataclass
class NetworkTrainConfig(TrainConfig):
    """What the ObjectNet and HumanNet trainers share (one recipe,
    :mod:`humanscene.train.recipe`): the optional graph discriminator, the
    adversarial weights, the schedule, the time budget and the augmentation."""

    discriminator: DiscriminatorConfig = field(default_factory=DiscriminatorConfig)
    gan: bool = False
    """Train the graph discriminator alongside (fake: the network's prediction
    with the true rest of the scene)."""
    lambda_gen: float = 0.1
    """Weight of the non-saturating generator term."""
    lambda_disc: float = 0.1
    """Weight of the discriminator loss."""
    loss_scale: float = 1.0
    """The total loss is scaled by this (the paper: 100 objects, 60 human)."""
    disc_lr: float = 1e-4
    """Adam learning rate of the discriminator."""
    schedule: str = "constant"
    """Learning-rate schedule: "constant" (paper) or "cosine" (to 0 over the run)."""
    warmup_steps: int = 0
    """Linear learning-rate warm-up over this many steps first (0: none)."""
    minutes: float = 0.0
    """Stop training after this many minutes (0: no limit); for equal budgets."""
    augment_scale: float = 0.1
    """Training boxes are rescaled by up to this share."""
    augment_shift: float = 0.1
    """Training boxes move by up to this share of their size."""
    precision: str = "bf16-mixed"
    """Lightning precision: "bf16-mixed" (fast on CPUs with AMX and on GPUs) or "32"."""
    photometric: bool = False
    """Change each training image's exposure, contrast, colour, noise, blur and
    JPEG quality at random (:mod:`humanscene.data.augment`)."""
    init: str = ""
    """Start from the weights of this network file (a run's ``humannet.pt`` or
    ``objectnet.pt``, or a packed ``.safetensors``: fine-tuning) instead of
    random ones; its architecture must equal the configured one."""


@dataclass
class ObjectTrainConfig(NetworkTrainConfig):
    """ObjectNet training (``humanscene train object``); weights from the paper."""

    RENAMED: ClassVar[dict] = {"frames_per_batch": "batch_size"}
    """Settings saved under an earlier name."""
    model: ObjectNetConfig = field(default_factory=ObjectNetConfig)
    batch_size: int = 8
    """Frames per batch (all their objects go in together)."""
    loss_scale: float = 100.0
    """The total object loss is scaled by this (paper)."""
    lambda_size: float = 1.0
    """Weight of the size term."""
    lambda_ori: float = 1.0
    """Weight of the orientation terms (yaw bin + residual)."""
    lambda_centroid: float = 1.0
    """Weight of the centroid terms (distance bin + residual, 2D offset)."""
    residual_ratio: float = 10.0
    """Factor on the bin-residual terms (Total3D's cls_reg_ratio)."""
    lambda_overlap: float = 0.0
    """Weight of the predicted boxes' interpenetration (summed squared depth
    of a frame's box pairs, m^2): an extension, 0 in the paper."""
    lambda_floor: float = 0.0
    """Weight of the predicted boxes' bottoms off the floor (mean squared, m^2):
    an extension, 0 in the paper."""
    box_mask_share: float = 0.0
    """Share of training objects whose occlusion mask is their filled 2D box
    minus the person, as at inference when the detector gives boxes only
    (NanoDet); the rest keep the true amodal mask minus the person."""


@dataclass
class HumanNetConfig:
    """HumanNet (docs/spec.md §7): the paper's network, with three extensions on
    by default (``floor_info``, ``positive_scale``, ``heading_bins``; False, False
    and 0 for the paper's)."""

    SAVED_DEFAULTS: ClassVar[dict] = {"positive_scale": False, "heading_bins": 0}
    """Values for settings a saved config lacks (saved before they existed):
    the behaviour those networks were trained with."""
    body_model: str = "anny"
    """Body model: "anny" (open, default), "smpl" or "smplx" (need model_path)."""
    body_model_path: str = ""
    """Folder with the licensed SMPL/SMPL-X files (unused for anny)."""
    backbone: str = "resnet50"
    """Person trunk: "resnet50" (paper's CLIFF-ResNet), "resnet18"/"resnet34", or
    "efficientnet_lite0" (ImageNet-pretrained, fine-tuned)."""
    crop_size: int = 224
    """Side of the square person crop, pixels (paper 224)."""
    crop_scale: float = 1.1
    """Square crop side = crop_scale x the longer side of the person box."""
    relation: bool = True
    """Add the RelationNet feature of the person against the frame's objects."""
    object_backbone: str = "resnet34"
    """Trunk for the objects' appearance features that RelationNet reads (paper:
    ResNet-34 features of each element)."""
    object_crop_size: int = 128
    """Side of those object crops (an economy: 128, not ObjectNet's 256)."""
    floor_info: bool = True
    """Give the regressor where the ray through the person box's bottom edge meets
    the floor, the camera height and gravity, from the camera pose when it is
    known (an extension, as ObjectNet's ``floor_info``). False is the paper's."""
    positive_scale: bool = True
    """With ``floor_info``, map the regressed crop scale through an exponential
    so it stays positive (an extension; see :mod:`humanscene.models.human_net`)."""
    heading_bins: int = 12
    """Classify the root's heading about the vertical into this many bins, the
    regressed rotation then refining within a bin (an extension, as ObjectNet's
    yaw bins); 0 regresses the root rotation alone, as the paper."""
    contact_head: bool = False
    """Predict which of the 7 contact segments touch something (a logistic
    head on the regressor's last features, docs/spec.md §7); the joint
    refinement then pulls those onto the nearest surface."""
    pose_input: bool = False
    """Read BlazePose's 33 keypoints and metric world landmarks of the person
    (an extension; see :mod:`humanscene.models.human_net`)."""
    mask_input: bool = False
    """Read BlazePose's person mask as a fourth plane of the crop (an extension)."""
    iterations: int = 3
    """Iterative-regressor steps."""
    hidden: int = 1024
    """Width of the regressor's two hidden layers."""
    dropout: float = 0.5
    """Dropout after each hidden layer."""


@dataclass
class HumanTrainConfig(NetworkTrainConfig):
    """HumanNet training (``humanscene train human``); weights from the paper."""

    model: HumanNetConfig = field(default_factory=HumanNetConfig)
    loss_scale: float = 60.0
    """The total human loss is scaled by this (paper)."""
    lr: float = 1e-4
    """Adam learning rate of HumanNet: the paper's 1e-3 throws the crop camera off
    when training from scratch (docs/results.md)."""
    augment_shift: float = 0.05
    """Person boxes move by up to this share of their size in training."""
    lambda_vertices: float = 1.0
    """Weight of the vertex term."""
    lambda_pose: float = 1.0
    """Weight of the pose (rotation matrix) term."""
    lambda_shape: float = 0.1
    """Weight of the shape term."""
    lambda_keypoints2d: float = 5.0
    """Weight of the 2D joint term (crop coordinates)."""
    lambda_joints3d: float = 5.0
    """Weight of the root-relative 3D joint term."""
    loss_frame: str = "camera"
    """Frame of the vertex and 3D joint terms: "camera" (root-relative, the
    paper) or "body" (root-relative in the root's own axes, so an error of the
    root rotation does not enter them; the pose and 2D terms still judge it)."""
    lambda_translation: float = 0.0
    """Weight of the camera-frame root-translation term (L1, m): an extension,
    0 in the paper, whose translation comes only from the 2D term."""
    lambda_heading: float = 0.1
    """Weight of the cross-entropy of the heading bins (``model.heading_bins``)."""
    lambda_contact: float = 1.0
    """Weight of the contact segments' cross-entropy (``model.contact_head``)."""
    lambda_penetration: float = 0.0
    """Weight of the predicted body's depth inside the frame's true furniture
    and floor (mean squared over spread vertices, m^2): an extension, 0 in
    the paper."""
    lambda_touch: float = 0.0
    """Weight of the gaps beyond 2 cm of the truly touching contact segments
    to the true scene (mean squared, m^2): an extension, 0 in the paper."""
    train_only: str = ""
    """"contact": train the contact head alone, the rest of the network fixed
    (its batch norm and dropout in inference mode); "": the whole network."""
    floor_dropout: float = 0.2
    """With ``model.floor_info``, this share of training people get no floor
    information (as with an unknown camera), so the network copes without."""
    pose_dropout: float = 0.2
    """With ``model.pose_input``, this share of training people get no
    BlazePose keypoints (as where it finds nobody)."""
    keypoint_dropout: float = 0.1
    """... and this share of the others' landmarks are dropped one by one."""
    mask_dropout: float = 0.2
    """With ``model.mask_input``, this share of training people get no mask."""


@dataclass
class LayoutNetConfig:
    """LayoutNet (docs/spec.md §12): the camera's pitch, roll and height and
    the room's layout box from the whole image."""

    backbone: str = "efficientnet_lite0"
    """Image trunk (ImageNet-pretrained EfficientNet-Lite0, or a ResNet)."""
    hidden: int = 256
    """Width of the head."""
    dropout: float = 0.2
    """Dropout in the head."""


@dataclass
class LayoutTrainConfig(NetworkTrainConfig):
    """LayoutNet training (``humanscene train layout``) on the synthetic
    rooms' true cameras and walls."""

    model: LayoutNetConfig = field(default_factory=LayoutNetConfig)
    epochs: int = 8
    lr: float = 3e-4
    schedule: str = "cosine"
    photometric: bool = True
    lambda_up: float = 5.0
    """Weight of the up-vector term (the camera's pitch and roll)."""
    lambda_height: float = 1.0
    """Weight of the camera-height term (metres)."""
    lambda_layout: float = 1.0
    """Weight of the layout box terms (centre, log size, yaw code)."""


LIGHT = [
    "model.backbone=resnet18",
    "model.crop_size=128",
    "model.object_backbone=resnet18",
    "model.object_crop_size=64",
]
PRESETS = {
    "paper": [],
    "light": LIGHT,
    "photo": [
        *LIGHT,
        ("human", "model.backbone=efficientnet_lite0"),
        ("human", "model.crop_size=160"),
        ("human", "model.pose_input=true"),
        ("human", "model.mask_input=true"),
        "photometric=true",
        ("object", "model.backbone=efficientnet_lite0"),
        ("object", "box_mask_share=0.5"),
    ],
}
"""Named groups of settings for ``--preset``, for ObjectNet and HumanNet alike:
the paper's networks, lighter ones for CPUs (ResNet-18 at 128 px; HumanNet's
object crops at 64 px), and "photo": light, with HumanNet on the pretrained
EfficientNet-Lite0 at 160 px reading BlazePose's keypoints and mask (the
shipped HumanNet), ObjectNet on the same trunk with half its training masks
the detector's boxes, both with photometric augmentation. Each config takes the
settings it has; a ``(kind, setting)`` pair applies only to configs whose class
name holds ``kind`` (``human``: HumanTrainConfig)."""


def apply_preset(config, name: str):
    """``config`` with the preset's settings that it has (a copy)."""
    if name not in PRESETS:
        raise InputError(f"unknown preset {name!r}; choose one of {list(PRESETS)}")
    data = to_dict(config)
    chosen = []
    for item in PRESETS[name]:
        if isinstance(item, tuple):
            kind, item = item
            if kind not in type(config).__name__.lower():
                continue
        target = data
        *groups, last = item.partition("=")[0].split(".")
        for group in groups:
            target = target.get(group, {})
        if last in target:
            chosen.append(item)
    return apply_overrides(config, chosen)


def to_dict(config) -> dict:
    return dataclasses.asdict(config)


def saved_config(cls, data: dict):
    """A config as saved with a network: settings it lacks take the class's
    ``SAVED_DEFAULTS`` (the behaviour before they were added), then defaults."""
    return from_dict(cls, {**getattr(cls, "SAVED_DEFAULTS", {}), **data})


# Allowed ranges of numeric settings, by name, in every config: (least,
# greatest, whether the least itself is allowed); None: no bound.
LIMITS: dict[str, tuple] = {
    **dict.fromkeys(("epochs", "batch_size", "crop_size", "object_crop_size",
                     "head_hidden", "hidden", "iterations", "layers", "towers",
                     "eval_copies", "devices", "num_nodes"), (1, None, True)),
    **dict.fromkeys(("lr", "disc_lr", "loss_scale", "crop_scale"), (0, None, False)),
    **dict.fromkeys(("minutes", "warmup_steps", "weight_decay", "augment_shift",
                     "residual_ratio", "heading_bins", "pre_layers", "post_layers"),
                    (0, None, True)),
    **dict.fromkeys(("floor_dropout", "pose_dropout", "keypoint_dropout",
                     "mask_dropout", "box_mask_share", "augment_scale"), (0, 1, True)),
    "dropout": (0, 0.99, True),
    "max_steps": (-1, None, True),
}  # fmt: skip


def _checked(name: str, kind, value):
    """``value`` for setting ``name`` of type ``kind``, or an error naming both."""
    if kind is bool and not isinstance(value, bool):
        raise InputError(f"setting {name} must be true or false; got {value!r}")
    if kind in (int, float):
        whole = isinstance(value, int) and not isinstance(value, bool)
        if not (whole or (kind is float and isinstance(value, float))):
            raise InputError(f"setting {name} must be a number ({kind.__name__}); "
                             f"got {value!r}")  # fmt: skip
        if not math.isfinite(value):
            raise InputError(f"setting {name} must be finite; got {value!r}")
        low, high, closed = LIMITS.get(name, (None, None, True))
        if low is not None and (value < low or (value == low and not closed)):
            bound = "at least" if closed else "more than"
            raise InputError(f"setting {name} must be {bound} {low}; got {value!r}")
        if high is not None and value > high:
            raise InputError(f"setting {name} must be at most {high}; got {value!r}")
        return kind(value)
    if kind is str:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return str(value)  # "--set precision=32" reads as a number
        if not isinstance(value, str):
            raise InputError(f"setting {name} must be text; got {value!r}")
    return value


def from_dict(cls, data: dict):
    """A config from a dict, nested configs included; unknown keys, values of
    the wrong type and numbers out of range (``LIMITS``) are errors."""
    renamed = getattr(cls, "RENAMED", {})
    data = {renamed.get(key, key): value for key, value in data.items()}
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise InputError(f"{cls.__name__}: unknown settings {sorted(unknown)}")
    values = {}
    for name, value in data.items():
        kind = hints[name]
        if dataclasses.is_dataclass(kind):
            if not isinstance(value, dict):
                raise InputError(
                    f"setting {name} is a group of settings; got {value!r}"
                )
            values[name] = from_dict(kind, value)
        elif typing.get_origin(kind) is tuple:
            if not isinstance(value, list | tuple):
                raise InputError(f"setting {name} must be a list; got {value!r}")
            values[name] = tuple(value)
        else:
            values[name] = _checked(name, kind, value)
    return cls(**values)


def apply_overrides(config, overrides: list[str]):
    """``["epochs=10", "graph.node_type=true"]`` applied to a config (a copy)."""
    data = to_dict(config)
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep:
            raise InputError(f"--set takes key=value; got {item!r}")
        target, parts = data, key.split(".")
        for part in parts[:-1]:
            if not isinstance(target.get(part), dict):
                raise InputError(f"--set {key}: {part!r} is not a group of settings")
            target = target[part]
        if parts[-1] not in target:
            raise InputError(f"--set {key}: no such setting; see the config's fields")
        try:
            target[parts[-1]] = json.loads(text)
        except json.JSONDecodeError:
            target[parts[-1]] = text  # a bare string
    return from_dict(type(config), data)


def save_config(config, path) -> None:
    """Write a config as JSON, with its type (read back by :func:`load_config`)."""
    write_atomic(
        path, json.dumps({"type": type(config).__name__, **to_dict(config)}, indent=1)
    )


def load_config(cls, path):
    """Read a config saved by :func:`save_config`, checking its type."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such config file") from None
    except json.JSONDecodeError as error:
        raise InputError(f"{path}: not valid JSON ({error.msg})") from None
    kind = data.pop("type", None)
    if kind != cls.__name__:
        raise InputError(f"{path}: holds a {kind} config, expected {cls.__name__}")
    return from_dict(cls, data)
