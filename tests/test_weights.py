import pytest
import torch

from humanscene.config import ObjectNetConfig, to_dict
from humanscene.errors import InputError
from humanscene.models.object_net import ObjectNet
from humanscene.train.object import load_object_net
from humanscene.train.shared import save_weights
from humanscene.weights import (
    HUMAN_WEIGHTS,
    OBJECT_WEIGHTS,
    load_compact,
    pack,
    save_compact,
    unpack,
)


def test_pack_keeps_weights_within_half_a_step_per_channel():
    torch.manual_seed(0)
    state = {
        "conv": torch.randn(8, 3, 3, 3) * torch.logspace(-3, 0, 8)[:, None, None, None],
        "bias": torch.randn(8),
        "count": torch.tensor(7),
    }
    packed = pack(state)
    assert packed["conv"].dtype == torch.int8 and packed["bias"].dtype == torch.float16
    back = unpack(packed)
    assert set(back) == set(state) and back["count"] == 7
    step = state["conv"].abs().amax(dim=(1, 2, 3), keepdim=True) / 127
    # half a quantisation step (its float16 rounding moves it by < 0.1%)
    assert ((back["conv"] - state["conv"]).abs() <= 0.501 * step).all()
    assert not torch.equal(back["conv"], state["conv"])
    assert torch.allclose(back["bias"], state["bias"], rtol=1e-3)


def test_compact_file_gives_the_same_network(tmp_path):
    torch.manual_seed(0)
    config = ObjectNetConfig(backbone="resnet18", crop_size=64)
    net = ObjectNet(config).eval()
    save_weights(net, config, tmp_path / "objectnet.pt")
    path = save_compact(net.state_dict(), to_dict(config), tmp_path / "o.safetensors")
    assert path.stat().st_size < (tmp_path / "objectnet.pt").stat().st_size / 3.5
    loaded = load_object_net(path)
    assert loaded.config == config
    for name, value in net.state_dict().items():
        other = loaded.state_dict()[name]
        assert other.shape == value.shape and other.dtype == value.dtype, name


def test_foreign_safetensors_is_named(tmp_path):
    from safetensors.torch import save_file

    save_file({"x": torch.zeros(2)}, tmp_path / "other.safetensors")
    with pytest.raises(InputError, match="not a humanscene weights file"):
        load_compact(tmp_path / "other.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"junk")
    with pytest.raises(InputError, match="not a readable weights file"):
        load_compact(tmp_path / "junk.safetensors")


def test_shipped_weights_load_within_the_size_limit():
    from humanscene.train.human import load_human_net

    assert OBJECT_WEIGHTS.stat().st_size + HUMAN_WEIGHTS.stat().st_size < 50e6
    assert load_object_net().config.mask
    assert load_human_net().config.relation


def test_pack_command(tmp_path, capsys):
    from humanscene.cli import main

    config = ObjectNetConfig(backbone="resnet18", crop_size=64)
    save_weights(ObjectNet(config), config, tmp_path / "objectnet.pt")
    out = tmp_path / "packed.safetensors"
    assert main(["pack", str(tmp_path / "objectnet.pt"), "--out", str(out)]) == 0
    assert load_object_net(out).config == config
    capsys.readouterr()
    torch.save({"other": 1}, tmp_path / "other.pt")
    cases = [
        ([str(tmp_path / "none.pt"), "--out", str(out)], "no such checkpoint"),
        ([str(tmp_path / "other.pt"), "--out", str(out)], "not an objectnet.pt"),
        ([str(tmp_path / "objectnet.pt"), "--out", str(tmp_path / "x.pt")], "NAME"),
    ]
    for args, message in cases:
        assert main(["pack", *args]) == 2
        assert message in capsys.readouterr().err
