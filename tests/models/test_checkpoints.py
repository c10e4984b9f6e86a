import pytest
import torch

from humanscene.config import ObjectNetConfig
from humanscene.errors import InputError
from humanscene.models.checkpoints import (
    load_human_net,
    load_layout_net,
    load_object_net,
    load_weights_into,
    random_init_skipped,
    save_network,
)
from humanscene.models.object_net import build_object_net
from humanscene.weights import HUMAN_WEIGHTS, LAYOUT_WEIGHTS, OBJECT_WEIGHTS


def test_shipped_weights_load_within_the_size_limit():
    files = (OBJECT_WEIGHTS, HUMAN_WEIGHTS, LAYOUT_WEIGHTS)
    assert sum(f.stat().st_size for f in files) < 60e6
    assert load_object_net().config.mask
    assert load_human_net().config.relation
    assert load_layout_net().config.backbone == "efficientnet_lite0"


def test_a_saved_network_loads_with_its_config_and_weights(tmp_path):
    torch.manual_seed(0)
    config = ObjectNetConfig(backbone="resnet18", crop_size=64, mask=True)
    net = build_object_net(config)
    save_network(net, config, tmp_path / "objectnet.pt")
    loaded = load_object_net(tmp_path / "objectnet.pt")
    assert loaded.config == config and not loaded.training
    for name, value in net.state_dict().items():
        assert torch.equal(loaded.state_dict()[name], value), name
    # built without random initialisation, nothing is left as allocated
    built = dict(net.named_buffers()) | dict(net.named_parameters())
    for name, value in (
        dict(loaded.named_buffers()) | dict(loaded.named_parameters())
    ).items():
        assert torch.equal(built[name], value), name


def test_random_init_is_skipped_only_inside_and_restored_after():
    before = torch.nn.init.kaiming_uniform_
    weight = torch.zeros(3, 3)
    with random_init_skipped():
        torch.nn.init.normal_(weight)
        torch.nn.init.kaiming_uniform_(weight)
        assert torch.equal(weight, torch.zeros(3, 3))
    assert torch.nn.init.kaiming_uniform_ is before
    torch.nn.init.normal_(weight)
    assert weight.abs().sum() > 0


def test_wrong_files_name_the_file_and_the_network(tmp_path):
    config = ObjectNetConfig(backbone="resnet18", crop_size=64)
    save_network(build_object_net(config), config, tmp_path / "objectnet.pt")
    with pytest.raises(InputError, match="not a HumanNet checkpoint"):
        load_human_net(tmp_path / "objectnet.pt")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(InputError, match="junk.pt: not a readable checkpoint"):
        load_object_net(tmp_path / "junk.pt")
    with pytest.raises(InputError, match="no such checkpoint"):
        load_object_net(tmp_path / "missing.pt")
    broken = build_object_net(config)
    with torch.no_grad():
        next(broken.parameters()).fill_(float("nan"))
    save_network(broken, config, tmp_path / "diverged.pt")
    with pytest.raises(InputError, match="diverged.pt: its weights hold NaN"):
        load_object_net(tmp_path / "diverged.pt")


def test_fine_tuning_starts_from_the_weights_of_a_file(tmp_path):
    config = ObjectNetConfig(backbone="resnet18", crop_size=64)
    torch.manual_seed(0)
    trained = build_object_net(config)
    save_network(trained, config, tmp_path / "objectnet.pt")
    torch.manual_seed(1)
    fresh = load_weights_into(build_object_net(config), tmp_path / "objectnet.pt")
    for name, value in trained.state_dict().items():
        assert torch.equal(fresh.state_dict()[name], value), name
    other = build_object_net(ObjectNetConfig(backbone="resnet34", crop_size=64))
    with pytest.raises(InputError, match="objectnet.pt: its weights do not fit"):
        load_weights_into(other, tmp_path / "objectnet.pt")


def test_a_new_contact_head_keeps_its_start_and_the_rest_loads(tmp_path, anny_body):
    from humanscene.config import HumanNetConfig
    from humanscene.models.human_net import build_human_net

    config = HumanNetConfig(backbone="resnet18", crop_size=64, relation=False)
    torch.manual_seed(0)
    trained = build_human_net(config, anny_body)
    save_network(trained, config, tmp_path / "humannet.pt")
    torch.manual_seed(1)
    headed = build_human_net(HumanNetConfig(**{**vars(config), "contact_head": True}))
    start = headed.contact.weight.clone()
    load_weights_into(headed, tmp_path / "humannet.pt")
    assert torch.equal(headed.contact.weight, start)
    assert torch.equal(headed.regressor[0].weight, trained.regressor[0].weight)
    save_network(headed, headed.config, tmp_path / "headed.pt")
    with pytest.raises(InputError, match="headed.pt: its weights do not fit"):
        load_weights_into(trained, tmp_path / "headed.pt")  # a head it lacks
