import json

import pytest
import torch
from torch_geometric.data import Batch

from humanscene.cli import main
from humanscene.config import DiscriminatorTrainConfig, apply_overrides
from humanscene.errors import InputError
from humanscene.geometry import Box3D
from humanscene.graph import build_scene_graph
from humanscene.models.discriminator import load_discriminator
from humanscene.train.corruptions import CORRUPTIONS
from humanscene.train.discriminator import roc_auc, run_train_discriminator


def test_roc_auc_hand_computed():
    assert float(roc_auc(torch.tensor([3.0, 4.0]), torch.tensor([1.0, 2.0]))) == 1.0
    assert float(roc_auc(torch.tensor([1.0, 4.0]), torch.tensor([2.0, 3.0]))) == 0.5
    assert float(roc_auc(torch.tensor([1.0]), torch.tensor([1.0]))) == 0.5


@pytest.mark.parametrize(
    "settings",
    [
        pytest.param(["epochs=1", "compile=false"], id="tiny"),
        pytest.param(["epochs=2"], marks=pytest.mark.slow, id="compiled"),
    ],
)
def test_a_short_run_writes_its_outputs_and_reloads(synth_root, tmp_path, settings):
    config = apply_overrides(
        DiscriminatorTrainConfig(), [*settings, "batch_size=4", "eval_copies=1"]
    )
    metrics = run_train_discriminator(synth_root, tmp_path, config, progress=False)
    assert set(metrics["auc"]) == set(CORRUPTIONS)
    assert all(
        0.0 <= auc <= 1.0 for row in metrics["auc"].values() for auc in row.values()
    )
    for name in ("discriminator.pt", "config.json", "metrics.json", "auc.md"):
        assert (tmp_path / name).exists(), name
    assert json.loads((tmp_path / "metrics.json").read_text()) == metrics
    assert list((tmp_path / "logs").rglob("metrics.csv"))
    model, loaded = load_discriminator(tmp_path / "discriminator.pt")
    assert loaded == config
    graph = build_scene_graph(
        Box3D.from_yaw(torch.zeros(9, 3), torch.ones(9, 3), torch.zeros(9))
    )
    assert model(Batch.from_data_list([graph])).shape == (1,)


def test_bad_checkpoints_and_cli_errors(tmp_path, capsys):
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(InputError, match="not a readable checkpoint"):
        load_discriminator(tmp_path / "junk.pt")
    torch.save({"state_dict": {}}, tmp_path / "other.pt")
    with pytest.raises(InputError, match="not a discriminator checkpoint"):
        load_discriminator(tmp_path / "other.pt")
    command = [
        "train",
        "discriminator",
        "--data",
        str(tmp_path),
        "--out",
        str(tmp_path / "r"),
    ]
    assert main(command) == 2
    assert main([*command, "--set", "bogus=1"]) == 2
    err = capsys.readouterr().err
    assert (
        "no splits.json" in err and "no such setting" in err and "Traceback" not in err
    )
