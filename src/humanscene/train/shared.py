"""What the ObjectNet and HumanNet trainers share: the per-frame scene graphs,
the Lightning module that trains a network with the graph discriminator, the
learning-rate schedule and time budget, the loaders and the trainer with its
logs and checkpoints, and weights files that carry their config."""

from __future__ import annotations

import io
import json
import math
import time
from pathlib import Path

import lightning as L
import torch
from torch import Tensor
from torch_geometric.data import Batch

from humanscene.config import saved_config, to_dict
from humanscene.constants import CONTACT_SEGMENTS, OBJECT_CATEGORIES
from humanscene.data.crops import jitter_boxes
from humanscene.errors import InputError
from humanscene.files import read_torch_file, write_atomic
from humanscene.geometry.boxes import Box3D
from humanscene.graph.scene_graph import build_scene_graph, node_type_ids
from humanscene.losses.adversarial import discriminator_loss, generator_loss
from humanscene.models.discriminator import GraphDiscriminator
from humanscene.train.discriminator import node_dim


def frame_graphs(
    objects: Box3D, frames: Tensor, categories: Tensor, human: Box3D, graph
) -> list:
    """One scene graph per frame: its objects and its person's 7 segments.

    Args:
        objects: (K,) boxes of all frames' objects.
        frames: (K,) frame index of each object.
        categories: (K,) category indices of the objects.
        human: (B, 7) each frame's contact-segment boxes.
        graph: a :class:`~humanscene.config.GraphConfig`.
    """
    out = []
    segment_names = list(CONTACT_SEGMENTS)
    for b in range(len(human)):
        chosen = frames == b
        boxes = Box3D.cat([objects[chosen], human[b]])
        names = [
            OBJECT_CATEGORIES[c] for c in categories[chosen].tolist()
        ] + segment_names
        types = node_type_ids(names) if graph.node_type else None
        out.append(build_scene_graph(boxes, types, graph.center))
    return out


def generator_term(discriminator, real: list, fake: list) -> Tensor:
    """Non-saturating generator loss of the fake graphs. Real and fake go
    through the discriminator in one batch, so its BatchNorm sees both."""
    logits = discriminator(Batch.from_data_list(real + fake))
    return generator_loss(logits[len(real) :])


def discriminator_step(
    module: L.LightningModule, optimizer, real: list, fake: list, weight: float
) -> Tensor:
    """One update of ``module.discriminator`` on real against detached fakes."""
    detached = [g.detach() for g in fake]
    logits = module.discriminator(Batch.from_data_list(real + detached))
    loss = discriminator_loss(logits[: len(real)], logits[len(real) :])
    optimizer.zero_grad()
    module.manual_backward(weight * loss)
    optimizer.step()
    return loss.detach()


def network_schedule(optimizer, schedule: str, total_steps: int, warmup: int = 0):
    """The learning-rate schedule of a network's optimizer: ``"constant"`` or
    ``"cosine"`` (from the set rate down to 0 over ``total_steps``), after a
    linear warm-up over the first ``warmup`` steps; None when constant with no
    warm-up."""
    if schedule not in ("constant", "cosine"):
        raise InputError(f"schedule must be 'constant' or 'cosine'; got {schedule!r}")
    if schedule == "constant" and warmup <= 0:
        return None
    total = max(1, total_steps)

    def factor(step: int) -> float:
        ramp = min(1.0, (step + 1) / warmup) if warmup > 0 else 1.0
        if schedule == "constant":
            return ramp
        return ramp * 0.5 * (1 + math.cos(math.pi * min(step, total) / total))

    return torch.optim.lr_scheduler.LambdaLR(optimizer, factor)


def step_schedule(module: L.LightningModule) -> None:
    """Advance the network's schedule by one step (manual optimisation)."""
    schedulers = module.lr_schedulers()
    if schedulers is not None:
        (schedulers[0] if isinstance(schedulers, list) else schedulers).step()


class AdversarialModule(L.LightningModule):
    """A network trained on its weighted loss and, with ``config.gan``, against
    the graph discriminator, alternately (manual optimisation). Subclasses
    compute the loss and say how to build the real and fake graphs."""

    def __init__(self, config, net: torch.nn.Module, deg: Tensor | None) -> None:
        super().__init__()
        self.config = config
        self.automatic_optimization = False
        self.net = net.to(memory_format=torch.channels_last)
        self.discriminator = None
        if config.gan:
            self.discriminator = GraphDiscriminator(
                deg, node_dim(config.graph), config=config.discriminator
            )
        self.generator = torch.Generator().manual_seed(config.seed)

    def transfer_batch_to_device(self, batch, device, dataloader_idx: int):
        return batch.to(device)

    def configure_optimizers(self):
        optimizers = [torch.optim.Adam(self.net.parameters(), lr=self.config.lr)]
        if self.discriminator is not None:
            optimizers.append(
                torch.optim.Adam(
                    self.discriminator.parameters(), lr=self.config.disc_lr
                )
            )
        total = self.trainer.estimated_stepping_batches
        schedule = network_schedule(
            optimizers[0], self.config.schedule, total, self.config.warmup_steps
        )
        return optimizers if schedule is None else (optimizers, [schedule])

    def jittered(self, boxes: Tensor, images: Tensor) -> Tensor:
        """Training boxes: ``boxes`` rescaled and moved at random (augmentation)."""
        height, width = images.shape[-2:]
        c = self.config
        return jitter_boxes(
            boxes.cpu(), width, height, c.augment_scale, c.augment_shift,
            self.generator,
        ).to(boxes)  # fmt: skip

    def optimise(self, loss: Tensor, terms, graphs, batch_size: int) -> None:
        """One training step from the weighted loss and its unweighted terms:
        with ``gan``, add the generator term on ``graphs()`` (real, fake), update
        the network, then the discriminator; log it all."""
        c = self.config
        optimizers = self.optimizers()
        opt_net = optimizers[0] if isinstance(optimizers, list) else optimizers
        logs = {f"train/{k}": v for k, v in vars(terms).items()}
        if self.discriminator is not None:
            real, fake = graphs()
            gen = generator_term(self.discriminator, real, fake)
            loss = loss + c.loss_scale * c.lambda_gen * gen
            logs["train/generator"] = gen
        opt_net.zero_grad()
        self.manual_backward(loss)
        opt_net.step()
        step_schedule(self)
        if self.discriminator is not None:
            logs["train/discriminator"] = discriminator_step(
                self, optimizers[1], real, fake, c.lambda_disc
            )
        logs["train/loss"] = loss.detach()
        self.log_dict(logs, batch_size=batch_size)
        self.log("loss", loss.detach(), prog_bar=True, batch_size=batch_size)


def frame_loader(frames, collate, batch: int, shuffle: bool, seed: int):
    """A DataLoader over frames with a seeded order."""
    return torch.utils.data.DataLoader(
        frames, batch_size=batch, shuffle=shuffle, collate_fn=collate,
        generator=torch.Generator().manual_seed(seed),
    )  # fmt: skip


class TimeBudget(L.Callback):
    """Stop training once ``minutes`` of training have passed (0: no limit)."""

    def __init__(self, minutes: float) -> None:
        self.minutes = minutes
        self.started: float | None = None

    def on_train_batch_end(self, trainer, *_) -> None:
        if self.started is None:
            self.started = time.monotonic()
        if self.minutes and time.monotonic() - self.started > 60 * self.minutes:
            trainer.should_stop = True


def make_trainer(out: Path, config, steps_per_epoch: int, progress: bool) -> L.Trainer:
    """A CPU/GPU Lightning trainer: CSV and TensorBoard logs under ``out``,
    ``checkpoints/last.ckpt`` for resuming, and the config's time budget."""
    from lightning.pytorch.callbacks import ModelCheckpoint
    from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger

    return L.Trainer(
        max_epochs=config.epochs,
        accelerator="auto",
        devices=1,
        precision=config.precision,
        logger=[
            CSVLogger(out, name="logs"),
            TensorBoardLogger(out, name="tensorboard"),
        ],
        callbacks=[
            ModelCheckpoint(dirpath=out / "checkpoints", save_last=True, save_top_k=0),
            TimeBudget(config.minutes),
        ],
        enable_progress_bar=progress,
        enable_model_summary=False,
        log_every_n_steps=min(10, max(1, steps_per_epoch)),
    )


def last_checkpoint(out: Path, resume: bool) -> Path | None:
    """``out/checkpoints/last.ckpt`` when resuming (an error if there is none)."""
    last = out / "checkpoints" / "last.ckpt"
    if resume and not last.exists():
        raise InputError(f"{out}: nothing to resume (no checkpoints/last.ckpt)")
    return last if resume else None


def save_weights(net: torch.nn.Module, config, path: Path) -> None:
    """Weights and the network's config in one file, loadable with ``weights_only``."""
    buffer = io.BytesIO()
    torch.save(
        {"state_dict": net.state_dict(), "config": json.dumps(to_dict(config))}, buffer
    )
    write_atomic(path, buffer.getvalue())


def load_weights(path: str | Path, config_cls, build, what: str):
    """A network saved by :func:`save_weights` (or packed compactly, a
    ``.safetensors`` file, see :mod:`humanscene.weights`): ``build(config)``
    makes it, then the weights are loaded (no code runs on load). Errors name
    the file."""
    path = Path(path)
    if path.suffix == ".safetensors":
        from humanscene.weights import load_compact

        data = load_compact(path)
    else:
        data = read_torch_file(path)
    try:
        net = build(saved_config(config_cls, json.loads(data["config"])))
        net.load_state_dict(data["state_dict"])
    except (
        KeyError,
        TypeError,
        RuntimeError,
        ValueError,
        InputError,
        json.JSONDecodeError,
    ) as error:
        raise InputError(
            f"{path}: not a {what} checkpoint of this humanscene ({error})"
        ) from None
    return net.eval()
