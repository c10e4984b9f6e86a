"""The Lightning module every network trains in: its weighted loss, and with
``gan`` the graph discriminator against it, alternately (manual optimisation,
as 4D-Humans trains HMR 2.0 against its pose discriminator)."""

from __future__ import annotations

import math

import lightning as L
import torch
from torch import Tensor
from torch_geometric.data import Batch

from humanscene.data.crops import jitter_boxes
from humanscene.errors import InputError
from humanscene.graph.scene_graph import frame_graphs, node_dim
from humanscene.losses.adversarial import discriminator_loss, generator_loss
from humanscene.metrics.evaluator import Evaluator
from humanscene.models.discriminator import build_discriminator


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
    compute the loss, say how to build the real and fake graphs, add their
    validation predictions to ``self.validation`` (an
    :class:`~humanscene.metrics.evaluator.Evaluator`), and tell the training
    recipe (:mod:`humanscene.train.recipe`) their frames, weights file,
    evaluation and report.

    Args:
        config: a :class:`~humanscene.config.NetworkTrainConfig`.
        net: the network to train.
        body: the body model of the data's people.
        deg: the in-degree histogram of the training graphs (with ``gan``).
    """

    VALIDATION: tuple[str, ...] = ()
    """Summary keys logged as ``val/<key>`` after each validation (the first on
    the progress bar)."""

    def __init__(self, config, net: torch.nn.Module, body, deg: Tensor | None) -> None:
        super().__init__()
        self.config = config
        self.body = body
        self.automatic_optimization = False
        self.net = net.to(memory_format=torch.channels_last)
        self.discriminator = None
        if config.gan:
            self.discriminator = build_discriminator(
                config.discriminator, deg, node_dim(config.graph.node_type)
            )
        self.generator = torch.Generator().manual_seed(config.seed)

    def on_train_batch_start(self, batch, batch_idx: int) -> None:
        """Seed dropout (torch's generator) and augmentation from (seed, epoch,
        batch, rank) alone, so a run resumed at an epoch goes on exactly as an
        uninterrupted one (whatever else drew from them in between)."""
        step_seed = (self.config.seed * 1_000_003 + self.current_epoch) * 100_003
        step_seed += batch_idx + 7_919 * self.global_rank
        torch.manual_seed(step_seed)
        self.generator.manual_seed(step_seed + 50_000)

    def transfer_batch_to_device(self, batch, device, dataloader_idx: int):
        return batch.to(device)

    def frame_graphs(self, objects, frames, categories, human) -> list:
        """Per frame, the graph of its objects and person (the graph config's)."""
        graph = self.config.graph
        return frame_graphs(
            objects, frames, categories, human, graph.center, graph.node_type
        )

    def on_validation_epoch_start(self) -> None:
        self.validation = Evaluator(self.body, physical=False)

    def on_validation_epoch_end(self) -> None:
        summary = self.validation.summary()
        for i, key in enumerate(self.VALIDATION):
            if summary[key] is not None:
                # the mean over the processes' shares of the validation rooms
                self.log(f"val/{key}", summary[key], prog_bar=i == 0, sync_dist=True)

    def configure_optimizers(self):
        trained = [p for p in self.net.parameters() if p.requires_grad]
        optimizers = [torch.optim.Adam(trained, lr=self.config.lr)]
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

    def global_share(self, count: int) -> float:
        """The weight of this process's mean loss over its ``count`` items
        (objects, people) in the mean over all processes' items (1 in one
        process): DDP averages the processes' gradients, so a mean over
        unequal shares (frames with more objects) is weighted by its share."""
        world = self.trainer.world_size
        if world == 1:
            return 1.0
        counted = torch.tensor(float(count), device=self.device)
        total = self.trainer.strategy.reduce(counted, reduce_op="sum")
        return count * world / float(total)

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
        self.manual_backward(loss * self.global_share(batch_size))
        opt_net.step()
        step_schedule(self)
        if self.discriminator is not None:
            logs["train/discriminator"] = discriminator_step(
                self, optimizers[1], real, fake, c.lambda_disc
            )
        logs["train/loss"] = loss.detach()
        self.log_dict(logs, batch_size=batch_size)
        self.log("loss", loss.detach(), prog_bar=True, batch_size=batch_size)
