"""LayoutNet training (``humanscene train layout``): the camera's up direction
and height and the room's layout box, L1 against the synthetic rooms' true
cameras and walls (:func:`humanscene.models.layout_net.layout_loss`), with
photometric augmentation; the training recipe of the other networks
(:mod:`humanscene.train.recipe`), without a discriminator."""

from __future__ import annotations

from dataclasses import replace

import torch

from humanscene.config import LayoutTrainConfig
from humanscene.data.augment import photometric
from humanscene.data.frames import LayoutBatch, LayoutFrames
from humanscene.errors import InputError
from humanscene.evaluate import (
    evaluate_layout_net,
    layout_errors,
    layout_metrics_markdown,
)
from humanscene.models.layout_net import (
    build_layout_net,
    layout_inputs,
    layout_loss,
    true_layout,
)
from humanscene.train.adversarial import AdversarialModule
from humanscene.train.recipe import run_training


class LayoutModule(AdversarialModule):
    """LayoutNet and its weighted L1 loss."""

    FRAMES = LayoutFrames
    MODEL_FILE = "layoutnet.pt"
    VALIDATION = ("up_error", "height_error", "layout_iou")

    def __init__(self, config: LayoutTrainConfig, body=None, deg=None) -> None:
        if config.gan:
            raise InputError("LayoutNet trains without the graph discriminator")
        super().__init__(config, build_layout_net(config.model), body, deg)

    @staticmethod
    def body_model(config: LayoutTrainConfig):
        return None

    @staticmethod
    def evaluate(net, body, frames: LayoutFrames) -> dict:
        return evaluate_layout_net(net, frames)

    @staticmethod
    def markdown(metrics: dict) -> str:
        return layout_metrics_markdown(metrics)

    def layout_loss(self, batch: LayoutBatch):
        """The weighted loss, the predictions and the unweighted terms."""
        pred = self.net(*layout_inputs(batch.images, batch.K))
        terms = layout_loss(pred, true_layout(batch.world_from_camera, batch.rooms))
        c = self.config
        layout = terms["center"] + terms["size"] + terms["yaw"]
        loss = (
            c.lambda_up * terms["up"]
            + c.lambda_height * terms["height"]
            + c.lambda_layout * layout
        )
        return loss, pred, terms

    def training_step(self, batch: LayoutBatch, _):
        if self.config.photometric:
            batch = replace(batch, images=photometric(batch.images, self.generator))
        loss, _, terms = self.layout_loss(batch)
        self.optimise(loss, _Terms(terms), None, len(batch.images))

    def on_validation_epoch_start(self) -> None:
        self.validation_errors: dict[str, list] = {}

    def validation_step(self, batch: LayoutBatch, _):
        _, pred, _ = self.layout_loss(batch)
        true = true_layout(batch.world_from_camera, batch.rooms)
        for name, value in layout_errors(pred, true).items():
            self.validation_errors.setdefault(name, []).append(value.float().cpu())

    def on_validation_epoch_end(self) -> None:
        for i, key in enumerate(self.VALIDATION):
            values = self.validation_errors.get(key)
            if values:
                self.log(f"val/{key}", float(torch.cat(values).mean()), prog_bar=i == 0)


class _Terms:
    """The loss terms as attributes (what the shared step logs)."""

    def __init__(self, terms: dict) -> None:
        self.__dict__.update(terms)


def run_train_layout(data, out, config: LayoutTrainConfig, **options) -> dict:
    """Train LayoutNet on the training rooms and evaluate it on the test rooms
    (``options``: ``resume``, ``progress``, ``overwrite`` of ``run_training``)."""
    return run_training(LayoutModule, data, out, config, **options)
