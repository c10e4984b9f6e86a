"""ObjectNet training (``humanscene train object``).

Each step crops the frame's objects from jittered 2D boxes (scale and
translation augmentation), encodes the targets for those boxes and weights the
Total3D terms as the paper does. With ``gan`` it then also builds, per frame,
a real graph (true objects + true human) and a fake one (predicted objects +
true human), puts both in one batch through the discriminator (BatchNorm must
see them together), adds the weighted non-saturating generator term, and
updates the discriminator on real vs detached fakes. With ``lambda_overlap``
or ``lambda_floor``, the decoded world boxes are kept apart and on the floor
(:mod:`humanscene.losses.physical`). The run itself is the
shared recipe (:mod:`humanscene.train.recipe`).
"""

from __future__ import annotations

from dataclasses import replace

import torch
from torch import Tensor

from humanscene.body import load_body_model
from humanscene.config import ObjectTrainConfig
from humanscene.data.augment import photometric
from humanscene.data.crops import box_occlusion
from humanscene.data.frames import ObjectBatch, ObjectFrames
from humanscene.evaluate import add_object_batch, evaluate_object_net
from humanscene.losses.object import ObjectLossTerms, object_loss_terms
from humanscene.losses.physical import box_scene_terms
from humanscene.metrics.report import object_metrics_markdown
from humanscene.models.object_boxes import decode_boxes, encode_boxes
from humanscene.models.object_net import build_object_net, object_net_inputs
from humanscene.train.adversarial import AdversarialModule
from humanscene.train.recipe import run_training


class ObjectModule(AdversarialModule):
    """ObjectNet, and with ``gan`` the graph discriminator, trained together."""

    FRAMES = ObjectFrames
    MODEL_FILE = "objectnet.pt"
    VALIDATION = ("iou3d",)

    def __init__(
        self, config: ObjectTrainConfig, body=None, deg: Tensor | None = None
    ) -> None:
        super().__init__(config, build_object_net(config.model), body, deg)

    @staticmethod
    def body_model(config: ObjectTrainConfig):
        """The body of the data's people (their contact segments make graphs)."""
        return load_body_model("anny")

    @staticmethod
    def evaluate(net, body, frames: ObjectFrames) -> dict:
        """The test evaluation (true 2D boxes and masks)."""
        return evaluate_object_net(net, frames)

    @staticmethod
    def markdown(metrics: dict) -> str:
        return object_metrics_markdown(metrics)

    def weighted_loss(self, terms: ObjectLossTerms) -> Tensor:
        c = self.config
        ratio = c.residual_ratio
        return c.loss_scale * (
            c.lambda_size * terms.size
            + c.lambda_ori * (terms.yaw_bin + ratio * terms.yaw_residual)
            + c.lambda_centroid
            * (terms.distance_bin + ratio * terms.distance_residual + terms.offset)
            + c.lambda_overlap * terms.overlap
            + c.lambda_floor * terms.floor
        )

    def object_loss(self, batch: ObjectBatch, boxes2d: Tensor, occlusion=None):
        """The weighted Total3D loss for crops of ``boxes2d`` (and occlusion
        masks, the batch's by default); also the predictions and the
        unweighted terms."""
        occlusion = batch.occlusion if occlusion is None else occlusion
        crops, masks = object_net_inputs(
            self.net, batch.images, boxes2d, batch.frames, occlusion
        )
        pred = self.net(
            crops, masks, boxes2d, batch.categories, batch.frames, batch.K,
            batch.world_from_camera,
        )  # fmt: skip
        target = encode_boxes(
            batch.gt, boxes2d, batch.categories, batch.K, batch.world_from_camera
        )
        terms = object_loss_terms(pred, target)
        if self.config.lambda_overlap > 0 or self.config.lambda_floor > 0:
            boxes = decode_boxes(
                pred, boxes2d, batch.categories, batch.K, batch.world_from_camera
            )
            terms = replace(terms, **vars(box_scene_terms(boxes, batch.frames)))
        return self.weighted_loss(terms), pred, terms

    def adversarial_graphs(self, pred, batch: ObjectBatch, boxes2d: Tensor):
        """Per frame, the real graph and the fake one (predicted objects)."""
        fake_boxes = decode_boxes(
            pred, boxes2d, batch.categories, batch.K, batch.world_from_camera
        )
        args = (batch.frames, batch.categories, batch.human)
        real = self.frame_graphs(batch.gt, *args)
        fake = self.frame_graphs(fake_boxes.to(torch.float32), *args)
        return real, fake

    def training_occlusion(self, batch: ObjectBatch, boxes2d: Tensor) -> Tensor:
        """The batch's occlusion masks with a ``box_mask_share`` of them made
        the filled box minus the person (what inference uses without masks)."""
        share = self.config.box_mask_share
        if share <= 0 or self.net.mask_encoder is None:
            return batch.occlusion
        height, width = batch.occlusion.shape[-2:]
        boxed = box_occlusion(boxes2d, batch.frames, batch.person_masks, height, width)
        drawn = torch.rand(len(boxes2d), generator=self.generator) < share
        return torch.where(
            drawn.to(boxed.device)[:, None, None], boxed, batch.occlusion
        )

    def training_step(self, batch: ObjectBatch, _):
        boxes2d = self.jittered(batch.boxes2d, batch.images)
        occlusion = self.training_occlusion(batch, boxes2d)
        if self.config.photometric:
            batch = replace(batch, images=photometric(batch.images, self.generator))
        loss, pred, terms = self.object_loss(batch, boxes2d, occlusion)
        self.optimise(
            loss,
            terms,
            lambda: self.adversarial_graphs(pred, batch, boxes2d),
            len(boxes2d),
        )

    def validation_step(self, batch: ObjectBatch, _):
        add_object_batch(self.validation, self.net, batch)


def run_train_object(data, out, config: ObjectTrainConfig, **options) -> dict:
    """Train ObjectNet on the training rooms and evaluate it on the test rooms
    (``options``: ``resume``, ``progress``, ``overwrite`` of ``run_training``)."""
    return run_training(ObjectModule, data, out, config, **options)
