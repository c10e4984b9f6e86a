import math

import pytest
import torch
import torchvision

from humanscene.config import ObjectNetConfig
from humanscene.errors import InputError
from humanscene.models.backbones import ResNetTrunk
from humanscene.models.object_net import ObjectNet, box_info, floor_info
from humanscene.models.relation import RelationNet, box_relations, sinusoid_encoding


def boxes(k, rng):
    out = torch.rand(k, 4, generator=rng) * 100
    out[:, 2:] += out[:, :2] + 10
    return out


def test_box_relations_hand_computed():
    b = torch.tensor([[0.0, 0, 10, 20], [10.0, 0, 30, 20]])
    rel = box_relations(b)
    # from box 0 to box 1: centre moves 15 px = 1.5 widths of box 0; twice as wide
    assert torch.allclose(
        rel[0, 1], torch.tensor([1.5, 0.0, torch.log(torch.tensor(2.0)), 0.0])
    )
    assert torch.allclose(rel[1, 1], torch.zeros(4))
    enc = sinusoid_encoding(torch.zeros(2, 4))
    assert enc.shape == (2, 64) and torch.allclose(
        enc.view(2, 4, 16)[..., 8:], torch.ones(2, 4, 8)
    )


def test_relations_stay_within_a_frame(rng):
    net = RelationNet(256, heads=16, key_dim=8).eval()
    features = torch.randn(5, 256, generator=rng)
    b = boxes(5, rng)
    groups = torch.tensor([0, 0, 0, 1, 1])
    out = net(features, b, groups)
    changed = features.clone()
    changed[4] += 1.0  # an object of frame 1
    again = net(changed, b, groups)
    assert torch.allclose(out[:3], again[:3], atol=1e-6) and not torch.allclose(
        out[3:], again[3:]
    )
    order = torch.tensor([2, 0, 1, 4, 3])
    assert torch.allclose(
        net(features[order], b[order], groups[order]), out[order], atol=1e-5
    )


@pytest.mark.parametrize("mask", [False, True])
def test_object_net_outputs_and_switches(mask, rng):
    config = ObjectNetConfig(backbone="resnet18", crop_size=64, mask=mask)
    net = ObjectNet(config).eval()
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
    assert (
        ObjectNet(
            ObjectNetConfig(backbone="resnet18", crop_size=64, relation=False)
        ).relation
        is None
    )


def intrinsics(k: int) -> torch.Tensor:
    return torch.tensor([[200.0, 0, 160], [0, 200, 120], [0, 0, 1]]).expand(k, 3, 3)


def poses(k: int) -> torch.Tensor:
    """A level camera 1.5 m above the floor looking along world +y."""
    pose = torch.eye(4)
    pose[:3, :3] = torch.tensor([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    pose[2, 3] = 1.5
    return pose.expand(k, 4, 4)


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
    config = ObjectNetConfig(
        backbone="resnet18", crop_size=64, relation=False, box_info=use_info
    )
    net = ObjectNet(config).eval()
    crops = torch.randn(1, 3, 64, 64, generator=rng)
    args = torch.tensor([0]), torch.zeros(1, dtype=torch.long)

    def at(box):
        return net(crops, None, torch.tensor([box]), *args, intrinsics(1), poses(1))

    near, far = at([100.0, 60, 220, 200]), at([150.0, 100, 180, 135])
    assert torch.allclose(near.distance_logits, far.distance_logits) != use_info
    if use_info:
        with pytest.raises(ValueError, match="pass K"):
            net(crops, None, torch.tensor([[100.0, 60, 220, 200]]), *args)


def test_backbone_loads_local_weights_and_names_bad_files(tmp_path):
    reference = torchvision.models.resnet18(weights=None)
    torch.save(reference.state_dict(), tmp_path / "r18.pth")
    trunk = ResNetTrunk("resnet18", tmp_path / "r18.pth")
    assert torch.equal(trunk.stem[0].weight, reference.conv1.weight)
    torch.save(
        torchvision.models.resnet34(weights=None).state_dict(), tmp_path / "r34.pth"
    )
    with pytest.raises(InputError, match="does not fit"):
        ResNetTrunk("resnet18", tmp_path / "r34.pth")
    (tmp_path / "junk.pth").write_bytes(b"junk")
    with pytest.raises(InputError, match="not a readable weights file"):
        ResNetTrunk("resnet18", tmp_path / "junk.pth")
    with pytest.raises(InputError, match="backbone must be one of"):
        ResNetTrunk("vgg16")
