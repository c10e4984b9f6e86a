import pytest
import torch
import torchvision

from humanscene.errors import InputError
from humanscene.models.backbones import ResNetTrunk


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


@pytest.mark.parametrize(("name", "channels"), [("resnet18", 512), ("resnet50", 2048)])
def test_trunk_maps_to_a_32x_smaller_grid(name, channels):
    trunk = ResNetTrunk(name).eval()
    assert trunk.out_channels == channels
    assert trunk(torch.zeros(1, 3, 64, 96)).shape == (1, channels, 2, 3)
