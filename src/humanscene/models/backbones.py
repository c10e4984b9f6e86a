"""Image backbones: torchvision ResNets without their classifier, built with
``weights=None`` (nothing is downloaded); a local weights file may be given."""

from __future__ import annotations

from pathlib import Path

import torch
import torchvision
from torch import nn

from humanscene.errors import InputError
from humanscene.files import read_torch_file

RESNETS = ("resnet18", "resnet34", "resnet50")


class ResNetTrunk(nn.Module):
    """A ResNet up to its last residual stage: (B, 3, S, S) -> (B, C, S/32, S/32).

    Attributes:
        out_channels: C (512 for resnet18/34, 2048 for resnet50).
    """

    def __init__(
        self, name: str = "resnet34", weights: str | Path | None = None
    ) -> None:
        super().__init__()
        if name not in RESNETS:
            raise InputError(f"backbone must be one of {RESNETS}; got {name!r}")
        net = getattr(torchvision.models, name)(weights=None)
        if weights is not None:
            load_backbone_weights(net, weights)
        self.stem = nn.Sequential(net.conv1, net.bn1, net.relu, net.maxpool)
        self.stages = nn.Sequential(net.layer1, net.layer2, net.layer3, net.layer4)
        self.out_channels = net.fc.in_features

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.stages(self.stem(images))


def load_backbone_weights(net: nn.Module, path: str | Path) -> None:
    """Load a torchvision state dict (e.g. ImageNet weights the user has) into
    ``net``; the classifier may be missing or differ."""
    path = Path(path)
    state = read_torch_file(path, "weights file")
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    state = {k: v for k, v in state.items() if not k.startswith("fc.")}
    missing, unexpected = net.load_state_dict(state, strict=False)
    missing = [k for k in missing if not k.startswith("fc.")]
    if missing or unexpected:
        raise InputError(
            f"{path}: does not fit a torchvision {type(net).__name__} "
            f"(missing {missing[:3]}, unexpected {list(unexpected)[:3]})"
        )
