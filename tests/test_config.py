import re

import pytest

from humanscene.config import (
    DiscriminatorTrainConfig,
    HumanNetConfig,
    HumanTrainConfig,
    apply_overrides,
    load_config,
    save_config,
    saved_config,
    to_dict,
)
from humanscene.errors import InputError


def test_overrides_reach_nested_settings():
    config = apply_overrides(
        DiscriminatorTrainConfig(),
        ["epochs=3", "graph.node_type=true", "model.head=[32]"],
    )
    assert config.epochs == 3 and config.graph.node_type is True
    assert config.model.head == (32,)
    assert DiscriminatorTrainConfig().epochs == 60  # the default is untouched


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("epochs", "key=value"),
        ("nope=1", "no such setting"),
        ("epochs.x=1", "not a group"),
    ],
)
def test_bad_overrides_are_named(item, message):
    with pytest.raises(InputError, match=message):
        apply_overrides(DiscriminatorTrainConfig(), [item])


def test_save_load_round_trip(tmp_path):
    config = apply_overrides(
        DiscriminatorTrainConfig(), ["lr=0.01", "graph.center=false"]
    )
    save_config(config, tmp_path / "config.json")
    assert load_config(DiscriminatorTrainConfig, tmp_path / "config.json") == config
    (tmp_path / "bad.json").write_text('{"type": "Other"}')
    with pytest.raises(InputError, match="holds a Other config"):
        load_config(DiscriminatorTrainConfig, tmp_path / "bad.json")


def test_presets_apply_the_settings_each_config_has():
    from humanscene.config import HumanTrainConfig, ObjectTrainConfig, apply_preset

    human = apply_preset(HumanTrainConfig(), "light").model
    assert (human.backbone, human.crop_size) == ("resnet18", 128)
    assert (human.object_backbone, human.object_crop_size) == ("resnet18", 64)
    objects = apply_preset(ObjectTrainConfig(), "light").model
    assert (objects.backbone, objects.crop_size) == ("resnet18", 128)
    assert apply_preset(HumanTrainConfig(), "paper").model.backbone == "resnet50"
    with pytest.raises(InputError, match="unknown preset"):
        apply_preset(ObjectTrainConfig(), "huge")


def test_saved_configs_lacking_newer_settings_keep_their_old_behaviour():
    """A network's config saved before heading bins and the positive scale
    existed loads with both off; a full saved config keeps its values."""
    old = to_dict(HumanNetConfig())
    del old["heading_bins"], old["positive_scale"]
    loaded = saved_config(HumanNetConfig, old)
    assert loaded.heading_bins == 0 and loaded.positive_scale is False
    assert saved_config(HumanNetConfig, to_dict(HumanNetConfig())) == HumanNetConfig()


def test_trainers_share_one_base_and_one_name_per_idea(tmp_path):
    from humanscene.config import (
        HumanTrainConfig,
        NetworkTrainConfig,
        ObjectTrainConfig,
        TrainConfig,
    )

    for cls in (ObjectTrainConfig, HumanTrainConfig):
        assert issubclass(cls, NetworkTrainConfig) and issubclass(cls, TrainConfig)
    assert issubclass(DiscriminatorTrainConfig, TrainConfig)
    assert (ObjectTrainConfig().batch_size, HumanTrainConfig().batch_size) == (8, 32)
    assert (ObjectTrainConfig().loss_scale, HumanTrainConfig().loss_scale) == (100, 60)
    # a run folder's config.json from before the rename still loads
    path = tmp_path / "config.json"
    save_config(ObjectTrainConfig(), path)
    text = path.read_text().replace('"batch_size": 8', '"frames_per_batch": 5')
    path.write_text(text)
    assert load_config(ObjectTrainConfig, path).batch_size == 5


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("epochs=abc", "setting epochs must be a number"),
        ("epochs=0", "setting epochs must be at least 1; got 0"),
        ("epochs=-1", "must be at least 1"),
        ("epochs=2.5", "must be a number (int)"),
        ("lr=NaN", "setting lr must be finite"),
        ("lr=0", "setting lr must be more than 0"),
        ("batch_size=0", "setting batch_size must be at least 1"),
        ("gan=1", "setting gan must be true or false"),
        ("model.dropout=1.5", "setting dropout must be at most 0.99"),
        ("floor_dropout=-0.1", "must be at least 0"),
        ("graph=3", "setting graph is a group of settings"),
    ],
)  # fmt: skip
def test_settings_are_checked_by_type_and_range(setting, message):
    with pytest.raises(InputError, match=re.escape(message)):
        apply_overrides(HumanTrainConfig(), [setting])


def test_number_settings_of_text_fields_and_floats_from_ints():
    config = apply_overrides(HumanTrainConfig(), ["precision=32", "lr=1"])
    assert config.precision == "32" and config.lr == 1.0 and type(config.lr) is float
