"""HumanNet training (``humanscene train human``).

Each step jitters the person box (scale and translation), crops it square,
and HumanNet regresses pose, shape and crop camera; the body model turns both
prediction and ground truth into camera-frame vertices and joints for the
paper's five terms, and three extensions: ``loss_frame="body"`` (off by
default) compares the 3D terms in each root's own axes, ``lambda_translation``
(0 by default) weighs an L1 term on the root position, and with
``model.heading_bins`` (on by default) a cross-entropy term trains the heading
bins, the root built from the true bin. With ``gan``, the predicted body's 7
contact-segment boxes (world frame, differentiable through the body model and
``segment_box``) join the true objects in a fake graph against the real one
(true body), both in one batch through the discriminator, which is then
updated on detached fakes. With ``lambda_penetration`` or ``lambda_touch``,
the predicted body (world frame) is scored against the frame's true
furniture and floor (:mod:`humanscene.losses.physical`). The run itself is
the shared recipe (:mod:`humanscene.train.recipe`).
"""

from __future__ import annotations

from dataclasses import replace

import torch
from torch import Tensor

from humanscene.body.segments import segment_boxes
from humanscene.config import HumanTrainConfig
from humanscene.data.augment import photometric
from humanscene.data.frames import HumanBatch, HumanFrames
from humanscene.errors import InputError
from humanscene.evaluate import add_person_batch, evaluate_human_net, true_params
from humanscene.geometry.boxes2d import box_centre, box_size
from humanscene.geometry.transforms import camera_to_world, project
from humanscene.losses.human import HumanLossTerms, body_frame, human_loss_terms
from humanscene.losses.physical import BodySamples, body_scene_terms
from humanscene.metrics.report import human_metrics_markdown
from humanscene.models.human_net import (
    CAMERA_FROM_BODY,
    body_model_for,
    build_human_net,
    camera_frame_body,
    heading_targets,
    human_net_inputs,
    level_frames,
)
from humanscene.train.adversarial import AdversarialModule
from humanscene.train.recipe import run_training

MIN_DEPTH = 0.1  # metres, for the 2D joint term


def crop_keypoints(joints_cam: Tensor, K: Tensor, crop_boxes: Tensor) -> Tensor:
    """Joints (B, N, 3) projected into the full image, then into the crop's
    [-1, 1] coordinates. Depths are clamped at 10 cm, so a wild early camera
    guess cannot blow the loss up."""
    depth = joints_cam[..., 2:].clamp_min(MIN_DEPTH)
    pixels = project(torch.cat([joints_cam[..., :2], depth], dim=-1), K)
    centre = box_centre(crop_boxes)[:, None]
    half = box_size(crop_boxes)[:, None, :1] / 2
    return (pixels - centre) / half


class HumanModule(AdversarialModule):
    """HumanNet, and with ``gan`` the graph discriminator, trained together."""

    FRAMES = HumanFrames
    MODEL_FILE = "humannet.pt"
    VALIDATION = ("mpjpe", "pa_mpjpe")

    def __init__(
        self, config: HumanTrainConfig, body, deg: Tensor | None = None
    ) -> None:
        if config.loss_frame not in ("camera", "body"):
            raise InputError(
                f"loss_frame must be 'camera' or 'body'; got {config.loss_frame!r}"
            )
        super().__init__(config, build_human_net(config.model, body), body, deg)
        if config.train_only not in ("", "contact"):
            raise InputError(
                f"train_only must be '' or 'contact'; got {config.train_only!r}"
            )
        self.physical = config.lambda_penetration > 0 or config.lambda_touch > 0
        self.samples = None  # the body vertices the physical terms read
        if config.train_only == "contact":
            if self.net.contact is None:
                raise InputError("train_only=contact needs model.contact_head=true")
            self.net.requires_grad_(False)
            self.net.contact.requires_grad_(True)

    def on_train_batch_start(self, batch, batch_idx: int) -> None:
        super().on_train_batch_start(batch, batch_idx)
        if self.config.train_only == "contact":  # the fixed part as at inference
            self.net.eval()
            self.net.contact.train()

    def on_fit_start(self) -> None:
        if self.net.reads_blazepose:
            for loader in (self.trainer.train_dataloader, *self._val_loaders()):
                loader.dataset.require_blazepose()

    def _val_loaders(self) -> list:
        loaders = self.trainer.val_dataloaders
        if loaders is None:
            return []
        return loaders if isinstance(loaders, list) else [loaders]

    @staticmethod
    def body_model(config: HumanTrainConfig):
        """The body model the HumanNet config names."""
        return body_model_for(config.model)

    @staticmethod
    def evaluate(net, body, frames: HumanFrames) -> dict:
        """The test evaluation (true boxes; physical scores in the true scenes)."""
        return evaluate_human_net(net, body, frames)

    @staticmethod
    def markdown(metrics: dict) -> str:
        return human_metrics_markdown(metrics)

    def weighted_loss(self, terms: HumanLossTerms) -> Tensor:
        c = self.config
        return c.loss_scale * (
            c.lambda_vertices * terms.vertices
            + c.lambda_pose * terms.pose
            + c.lambda_shape * terms.shape
            + c.lambda_keypoints2d * terms.keypoints2d
            + c.lambda_joints3d * terms.joints3d
            + c.lambda_translation * terms.translation
            + c.lambda_heading * terms.heading
            + c.lambda_contact * terms.contact
            + c.lambda_penetration * terms.penetration
            + c.lambda_touch * terms.touch
        )

    def kept(self, count: int, dropout: float) -> Tensor:
        """(count,) bool: True for each of ``count`` items that dropout keeps."""
        return torch.rand(count, generator=self.generator) >= dropout

    def dropped(self, seen: dict) -> dict:
        """BlazePose's inputs with training dropout: whole people's keypoints
        (``pose_dropout``), single landmarks (``keypoint_dropout``) and masks
        (``mask_dropout``) set to nothing found."""
        c, keypoints = self.config, seen["keypoints"]
        people = len(keypoints)
        keep = self.kept(people, c.pose_dropout)[:, None]
        landmarks = keypoints.shape[1]
        keep = keep & self.kept(people * landmarks, c.keypoint_dropout).view(
            people, landmarks
        )
        keep = keep.to(keypoints.device)
        masks = (
            seen["masks"]
            & self.kept(people, c.mask_dropout).to(keypoints.device)[:, None, None]
        )
        return {
            "keypoints": keypoints * keep[..., None],
            "world": seen["world"] * keep[..., None],
            "masks": masks,
        }

    def human_loss(self, batch: HumanBatch, person_boxes: Tensor, images=None):
        """The weighted loss for crops around ``person_boxes`` (in ``images``,
        the batch's by default); also the prediction's camera-frame vertices
        and the unweighted terms."""
        objects = batch.objects
        images = objects.images if images is None else images
        seen = batch.seen()
        if self.training and self.net.reads_blazepose:
            seen = self.dropped(seen)
        inputs = human_net_inputs(
            self.net, images, person_boxes, batch.K, objects.boxes2d,
            objects.frames, batch.world_from_camera, **seen,
        )  # fmt: skip
        if self.training and "floor" in inputs and self.config.floor_dropout > 0:
            draw = torch.rand(len(person_boxes), 1, device=person_boxes.device)
            keep = draw >= self.config.floor_dropout
            inputs["floor"] = inputs["floor"] * keep.to(inputs["floor"])
        truth = true_params(batch)
        heading = None
        if self.net.heading is not None:
            with torch.autocast(batch.K.device.type, enabled=False):
                level = level_frames(inputs["crop_boxes"], batch.K, inputs.get("floor"))
                heading = heading_targets(
                    truth.pose[:, 0].float(), level, self.net.heading_bins
                )
        pred = self.net(**inputs, heading=heading)
        vertices, joints = camera_frame_body(self.body, pred)
        with torch.no_grad():
            gt_vertices, gt_joints = camera_frame_body(self.body, truth)
        crop_boxes = inputs["crop_boxes"].float()
        keypoints = crop_keypoints(joints, batch.K, crop_boxes)
        gt_keypoints = crop_keypoints(gt_joints, batch.K, crop_boxes)
        roots = joints[:, 0], gt_joints[:, 0]
        points_3d = vertices, joints, gt_vertices, gt_joints
        if self.config.loss_frame == "body":
            turn = CAMERA_FROM_BODY.to(joints)
            pred_root, true_root = turn @ pred.pose[:, 0], turn @ truth.pose[:, 0]
            points_3d = (
                body_frame(vertices, joints, pred_root),
                body_frame(joints, joints, pred_root),
                body_frame(gt_vertices, gt_joints, true_root),
                body_frame(gt_joints, gt_joints, true_root),
            )
        terms = human_loss_terms(
            points_3d[0],
            points_3d[1],
            pred.pose,
            pred.shape,
            keypoints,
            points_3d[2],
            points_3d[3],
            truth.pose,
            truth.shape,
            gt_keypoints,
            *roots,
            pred.heading_logits,
            heading,
            pred.contact_logits,
            batch.contact,
        )
        if self.physical:
            if self.samples is None:
                self.samples = BodySamples(self.body.segments, vertices.shape[1])
            world = camera_to_world(vertices, batch.world_from_camera)
            physical = body_scene_terms(
                world, batch.objects.parts, batch.contact, self.samples
            )
            terms = replace(terms, **vars(physical))
        return self.weighted_loss(terms), vertices, terms

    def adversarial_graphs(self, vertices_cam: Tensor, batch: HumanBatch):
        """Per frame, the real graph (true body) and the fake one (predicted)."""
        objects = batch.objects
        segments = segment_boxes(
            camera_to_world(vertices_cam, batch.world_from_camera),
            self.body.segments,
            self.config.graph.segment_box,
        )
        args = (objects.gt, objects.frames, objects.categories)
        real = self.frame_graphs(*args, objects.human)
        fake = self.frame_graphs(*args, segments)
        return real, fake

    def training_step(self, batch: HumanBatch, _):
        images = batch.objects.images
        boxes = self.jittered(batch.person_boxes, images)
        if self.config.photometric:
            images = photometric(images, self.generator)
        loss, vertices, terms = self.human_loss(batch, boxes, images)
        self.optimise(
            loss, terms, lambda: self.adversarial_graphs(vertices, batch), len(boxes)
        )

    def validation_step(self, batch: HumanBatch, _):
        add_person_batch(self.validation, self.net, self.body, batch)


def run_train_human(data, out, config: HumanTrainConfig, **options) -> dict:
    """Train HumanNet on the training rooms and evaluate it on the test rooms
    (``options``: ``resume``, ``progress``, ``overwrite`` of ``run_training``)."""
    return run_training(HumanModule, data, out, config, **options)
