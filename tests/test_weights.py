import pytest
import torch

from humanscene.config import ObjectNetConfig, to_dict
from humanscene.errors import InputError
from humanscene.models.checkpoints import load_object_net, save_network
from humanscene.models.object_net import build_object_net
from humanscene.weights import (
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


def test_float16_packing_keeps_matrices_as_float16():
    state = {"w": torch.randn(4, 5), "b": torch.randn(4)}
    packed = pack(state, int8=False)
    assert packed["w"].dtype == torch.float16 and set(packed) == {"w", "b"}
    assert torch.allclose(unpack(packed)["w"], state["w"], rtol=1e-3, atol=1e-4)


def test_compact_file_gives_the_same_network(tmp_path):
    torch.manual_seed(0)
    config = ObjectNetConfig(backbone="resnet18", crop_size=64)
    net = build_object_net(config).eval()
    save_network(net, config, tmp_path / "objectnet.pt")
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
