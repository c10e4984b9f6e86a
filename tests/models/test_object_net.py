import math

import pytest
import torch

from humanscene.config import ObjectNetConfig
from humanscene.models.object_net import (
    ObjectNet,
    box_info,
    build_object_net,
    floor_info,
    object_net_inputs,
)


def boxes(k, rng):
    out = torch.rand(k, 4, generator=rng) * 100
    out[:, 2:] += out[:, :2] + 10
    return out


@pytest.mark.parametrize("mask", [False, True])
def test_object_net_outputs_and_switches(mask, rng):
    net = ObjectNet(backbone="resnet18", crop_size=64, mask=mask).eval()
    assert (net.mask_encoder is not None) == mask
    k = 4
    crops = torch.randn(k, 3, 64, 64, generator=rng)
    masks = torch.rand(k, 1, 64, 64, generator=rng) if mask else None
    out = net(
        crops,
        masks,
        boxes(k, rng),
        torch.tensor([0, 1, 2, 3]),
        torch.zeros(k, dtype=torch.long),
        intrinsics(k),
        poses(k),
    )
    assert out.size_delta.shape == (k, 3) and out.yaw_logits.shape == (k, 6)
    assert out.distance_residual.shape == (k, 6) and out.offset.shape == (k, 2)
    if mask:
        with pytest.raises(ValueError, match="pass masks"):
            net(
                crops,
                None,
                boxes(k, rng),
                torch.tensor([0, 1, 2, 3]),
                torch.zeros(k, dtype=torch.long),
                intrinsics(k),
                poses(k),
            )
    assert ObjectNet(backbone="resnet18", crop_size=64, relation=False).relation is None


def intrinsics(k: int) -> torch.Tensor:
    return torch.tensor([[200.0, 0, 160], [0, 200, 120], [0, 0, 1]]).expand(k, 3, 3)


def poses(k: int) -> torch.Tensor:
    """A level camera 1.5 m above the floor looking along world +y."""
    pose = torch.eye(4)
    pose[:3, :3] = torch.tensor([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    pose[2, 3] = 1.5
    return pose.expand(k, 4, 4)


def test_a_pretrained_efficientnet_trunk_is_projected_to_total3d_width(rng):
    net = ObjectNet(backbone="efficientnet_lite0", crop_size=64, mask=True).eval()
    assert net.project.in_features == 1280 * 4 and net.project.out_features == 2048
    k = 3
    out = net(
        torch.randn(k, 3, 64, 64, generator=rng), torch.rand(k, 1, 64, 64),
        boxes(k, rng), torch.tensor([0, 4, 6]), torch.zeros(k, dtype=torch.long),
        intrinsics(k), poses(k),
    )  # fmt: skip
    assert out.size_delta.shape == (k, 3) and torch.isfinite(out.offset).all()
    assert isinstance(ObjectNet(backbone="resnet18").project, torch.nn.Identity)


def test_floor_info_values():
    # bottom edge 200 px below the principal point at f = 200: 45 degrees down
    boxes = torch.tensor([[150.0, 100, 170, 320], [150.0, 20, 170, 100]])
    info = floor_info(boxes, intrinsics(2), poses(2))
    assert torch.allclose(info[0, 0], torch.tensor(1.5 * 2**0.5).log(), atol=1e-5)
    assert info[0, 1] == 1 and info[0, 2] == 1.5
    assert torch.allclose(info[0, 3], torch.tensor(-(0.5**0.5)), atol=1e-6)
    assert info[1, 0] == 0 and info[1, 1] == 0  # looks up: never meets the floor


def test_box_info_values():
    info = box_info(torch.tensor([[110.0, 20, 210, 220]]), intrinsics(1))
    expected = [0.0, 0.0, 0.5, 1.0, math.log(0.5), 0.0]
    assert torch.allclose(info, torch.tensor([expected]), atol=1e-6)


@pytest.mark.parametrize("use_info", [False, True])
def test_box_info_switch(use_info, rng):
    """With box information, where the box lies changes the output for the same
    crop; without it (and without relations) it cannot."""
    net = ObjectNet(
        backbone="resnet18", crop_size=64, relation=False, box_info=use_info
    ).eval()
    crops = torch.randn(1, 3, 64, 64, generator=rng)
    args = torch.tensor([0]), torch.zeros(1, dtype=torch.long)

    def at(box):
        return net(crops, None, torch.tensor([box]), *args, intrinsics(1), poses(1))

    near, far = at([100.0, 60, 220, 200]), at([150.0, 100, 180, 135])
    assert torch.allclose(near.distance_logits, far.distance_logits) != use_info
    if use_info:
        with pytest.raises(ValueError, match="pass K"):
            net(crops, None, torch.tensor([[100.0, 60, 220, 200]]), *args)


def test_build_object_net_and_its_inputs(rng):
    config = ObjectNetConfig(
        backbone="resnet18", crop_size=48, mask=True, floor_info=False, head_hidden=16
    )
    net = build_object_net(config)
    assert net.config is config and net.crop_size == 48 and not net.floor_info
    assert net.size_head[0].out_features == 16
    assert net.box_encoder[0].in_features == 6  # box information, no floor numbers
    images = torch.rand(2, 3, 120, 160, generator=rng)
    boxes2d = torch.tensor([[10.0, 10, 60, 80], [30.0, 40, 150, 110]])
    occlusion = torch.zeros(2, 120, 160, dtype=torch.bool)
    occlusion[0, 10:80, 10:35] = True  # the left half of the first box
    crops, masks = object_net_inputs(
        net, images, boxes2d, torch.tensor([0, 1]), occlusion
    )
    assert crops.shape == (2, 3, 48, 48) and masks.shape == (2, 1, 48, 48)
    assert masks[0, 0, :, :20].mean() > 0.9 and masks[0, 0, :, 28:].max() < 0.1
    assert masks[1].max() == 0
    with pytest.raises(ValueError, match="occlusion masks"):
        object_net_inputs(net, images, boxes2d, torch.tensor([0, 1]), None)
    plain = ObjectNet(backbone="resnet18", crop_size=48)
    assert (
        object_net_inputs(plain, images, boxes2d, torch.tensor([0, 1]), None)[1] is None
    )
