"""One ObjectNet training step on DEVICES CPU processes (Lightning's DDP over
gloo), every rank's gradients and weights saved as OUT/rank_R.pt; run by test_ddp.py.

    python ddp_step.py DATA[,DATA2] OUT DEVICES BATCH
"""

import sys
from pathlib import Path

import lightning as L
import torch

from humanscene.config import ObjectTrainConfig, apply_overrides
from humanscene.train.object import run_train_object


class FrozenBatchNorm(L.Callback):
    """Batch norm from its running statistics: on CPUs, torch has no
    SyncBatchNorm, so batch statistics differ between 2 x B/2 and 1 x B."""

    def on_train_batch_start(self, trainer, module, *_) -> None:
        for layer in module.modules():
            if isinstance(layer, torch.nn.modules.batchnorm._BatchNorm):
                layer.eval()


class SaveRankWeights(L.Callback):
    """Each rank's gradients of the step (after DDP's averaging) and weights."""

    def __init__(self, out: Path) -> None:
        self.out, self.gradients = out, {}

    def on_before_optimizer_step(self, trainer, module, optimizer) -> None:
        for name, parameter in module.net.named_parameters():
            if parameter.grad is not None:
                self.gradients[name] = parameter.grad.detach().clone()

    def on_fit_end(self, trainer, module) -> None:
        state = {k: v.detach().cpu() for k, v in module.net.state_dict().items()}
        saved = {"weights": state, "gradients": self.gradients}
        torch.save(saved, self.out / f"rank_{trainer.global_rank}.pt")


def main(data: str, out: str, devices: int, batch: int) -> None:
    settings = [
        "model.backbone=resnet18", "model.crop_size=64", "model.dropout=0",
        "precision=32", "augment_scale=0", "augment_shift=0", "photometric=false",
        f"batch_size={batch}", "epochs=1", "trainer.max_steps=1",
        "trainer.accelerator=cpu", f"trainer.devices={devices}",
        f"trainer.strategy={'ddp' if devices > 1 else 'auto'}",
    ]  # fmt: skip
    config = apply_overrides(ObjectTrainConfig(), settings)
    out = Path(out)
    callbacks = [FrozenBatchNorm(), SaveRankWeights(out)]
    run_train_object(data.split(","), out, config, progress=False, callbacks=callbacks)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
