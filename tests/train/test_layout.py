import pytest
import torch

from humanscene.cli import main
from humanscene.config import LayoutTrainConfig, apply_overrides
from humanscene.data.frames import LayoutFrames, collate_layout
from humanscene.errors import InputError
from humanscene.models.checkpoints import load_layout_net
from humanscene.train.layout import LayoutModule

TINY = ["model.backbone=resnet18", "precision=32", "batch_size=4", "photometric=false"]


def tiny(*extra) -> LayoutTrainConfig:
    return apply_overrides(LayoutTrainConfig(), [*TINY, *extra])


def test_a_few_steps_lower_the_loss(synth_root):
    torch.manual_seed(0)
    frames = LayoutFrames(synth_root, "all")
    assert frames[0]["room"][2] == pytest.approx(2.6)
    batch = collate_layout([frames[i] for i in range(4)])
    module = LayoutModule(tiny("model.dropout=0"))
    optimizer = torch.optim.Adam(module.net.parameters(), lr=1e-3)
    module.net.train()
    losses = []
    for _ in range(6):
        loss, _, _ = module.layout_loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.8 * losses[0], losses
    with pytest.raises(InputError, match="without the graph discriminator"):
        LayoutModule(tiny("gan=true"))


def test_a_tiny_run_trains_saves_and_evaluates(synth_root, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "layout", "--data", str(synth_root), "--out", str(out)]
    args += [item for setting in TINY for item in ("--set", setting)]
    assert main([*args, "--set", "epochs=1"]) == 0
    assert "layout IoU3D" in capsys.readouterr().out
    net = load_layout_net(out / "layoutnet.pt")
    assert net.config.backbone == "resnet18"
    evaluated = tmp_path / "eval"
    command = ["eval", "layout", "--data", str(synth_root), "--split", "test"]
    assert (
        main([*command, "--ckpt", str(out / "layoutnet.pt"), "--out", str(evaluated)])
        == 0
    )
    import json

    metrics = json.loads((evaluated / "metrics.json").read_text())
    assert 0 <= metrics["layout_iou"] <= 1 and metrics["pitch_error"] >= 0
