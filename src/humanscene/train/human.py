"""HumanNet training and evaluation (``humanscene train human``, ``eval human``).

Training (a Lightning module with manual optimisation, as ObjectNet's): the
person box is jittered (scale and translation), cropped square, and HumanNet
regresses pose, shape and crop camera; the body model turns both prediction
and ground truth into camera-frame vertices and joints for the paper's five
terms, and three extensions: ``loss_frame="body"`` (off by default) compares
the 3D terms in each root's own axes, ``lambda_translation`` (0 by default)
weighs an L1 term on the root position, and with ``model.heading_bins`` (on by
default) a cross-entropy term trains the heading bins, the root built from the
true bin. With ``gan``, the predicted body's 7 contact-segment boxes (world
frame, differentiable through the body model and ``segment_box``) join the
true objects in a fake graph against the real one (true body), both in one
batch through the discriminator, which is then updated on detached fakes.

Run folder: ``humannet.pt`` (weights + config; :func:`load_human_net`),
``config.json``, ``checkpoints/last.ckpt`` (``--resume``), CSV and TensorBoard
logs, ``metrics.json``/``metrics.md`` of the evaluation on the test rooms.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import lightning as L
import torch
from torch import Tensor

from humanscene.config import HumanNetConfig, HumanTrainConfig, save_config
from humanscene.constants import INTERACTION_KINDS as KINDS
from humanscene.errors import InputError
from humanscene.files import write_atomic
from humanscene.geometry.transforms import camera_to_world, project
from humanscene.graph.scene_graph import degree_histogram, segment_boxes
from humanscene.losses.human import HumanLossTerms, body_frame, human_loss_terms
from humanscene.metrics.physical import (
    contact,
    contact_tolerant,
    non_collision,
    objects_collision_scene,
)
from humanscene.metrics.pose import mpjpe, pa_mpjpe, pa_v2v, v2v
from humanscene.models.human_net import (
    CAMERA_FROM_BODY,
    HumanNet,
    HumanParams,
    camera_frame_body,
    heading_targets,
    human_net_inputs,
    level_frames,
    pose_in_camera,
)
from humanscene.train.object import ObjectBatch, ObjectFrames
from humanscene.train.object import collate as collate_objects
from humanscene.train.shared import (
    AdversarialModule,
    frame_graphs,
    frame_loader,
    last_checkpoint,
    load_weights,
    make_trainer,
    save_weights,
)

MODEL_FILE = "humannet.pt"
POSE_COLUMNS = ("mpjpe", "v2v", "pa_mpjpe", "pa_v2v")
PHYSICAL_COLUMNS = ("non_collision", "contact", "contact_tolerant")
MIN_DEPTH = 0.1  # metres, for the 2D joint term


@dataclass
class HumanBatch:
    """B frames with one person each, and the frames' objects."""

    objects: ObjectBatch
    person_boxes: Tensor  # (B, 4)
    K: Tensor  # (B, 3, 3)
    world_from_camera: Tensor  # (B, 4, 4)
    pose: Tensor  # (B, J, 3, 3) world frame
    shape: Tensor  # (B, S)
    transl: Tensor  # (B, 3) world root
    kinds: list[str]

    def to(self, device) -> HumanBatch:
        names = ("person_boxes", "K", "world_from_camera", "pose", "shape", "transl")
        return HumanBatch(
            self.objects.to(device),
            *(getattr(self, n).to(device) for n in names),
            self.kinds,
        )


class HumanFrames(ObjectFrames):
    """A split as HumanNet inputs: ObjectNet's frame dict (without occlusion
    masks) plus the person's box, body parameters and interaction kind."""

    def __init__(self, root, split: str, body, segment_method: str = "plane") -> None:
        super().__init__(root, split, body, segment_method, occlusion=False)

    def __getitem__(self, i: int) -> dict:
        from humanscene.synth.people import INTERACTIONS

        item = super().__getitem__(i)
        person = self.scenes[i].humans[0]
        item.update(
            person_box=person.box2d,
            pose=person.pose,
            shape=person.shape,
            transl=person.transl,
            kind=INTERACTIONS.get(person.interaction or "", "other"),
        )
        return item


def collate(frames: list[dict]) -> HumanBatch:
    return HumanBatch(
        objects=collate_objects(frames),
        person_boxes=torch.stack([f["person_box"] for f in frames]),
        K=torch.stack([f["K"] for f in frames]),
        world_from_camera=torch.stack([f["world_from_camera"] for f in frames]),
        pose=torch.stack([f["pose"] for f in frames]),
        shape=torch.stack([f["shape"] for f in frames]),
        transl=torch.stack([f["transl"] for f in frames]),
        kinds=[f["kind"] for f in frames],
    )


def body_model_for(config: HumanNetConfig):
    """The body model a HumanNet config names (with its model files, if any)."""
    from humanscene.body import load_body_model

    kwargs = {"model_path": config.body_model_path} if config.body_model_path else {}
    return load_body_model(config.body_model, **kwargs)


def build_human_net(config: HumanNetConfig, body=None) -> HumanNet:
    """A HumanNet sized for its body model (loaded from the config if not given)."""
    body = body_model_for(config) if body is None else body
    shape_range = (0.0, 1.0) if body.name == "anny" else None
    return HumanNet(config, len(body.pose_joints), body.shape_dim, shape_range)


def human_inputs(net: HumanNet, batch: HumanBatch, person_boxes: Tensor) -> dict:
    """HumanNet's inputs for the batch's people in ``person_boxes``."""
    objects = batch.objects
    return human_net_inputs(
        net.config,
        objects.images,
        person_boxes,
        batch.K,
        objects.boxes2d,
        objects.frames,
        batch.world_from_camera,
    )


def crop_keypoints(joints_cam: Tensor, K: Tensor, crop_boxes: Tensor) -> Tensor:
    """Joints (B, N, 3) projected into the full image, then into the crop's
    [-1, 1] coordinates. Depths are clamped at 10 cm, so a wild early camera
    guess cannot blow the loss up."""
    depth = joints_cam[..., 2:].clamp_min(MIN_DEPTH)
    pixels = project(torch.cat([joints_cam[..., :2], depth], dim=-1), K)
    centre = (crop_boxes[:, None, :2] + crop_boxes[:, None, 2:]) / 2
    half = (crop_boxes[:, 2] - crop_boxes[:, 0])[:, None, None] / 2
    return (pixels - centre) / half


def true_params(batch: HumanBatch) -> HumanParams:
    """The ground truth in HumanNet's frames (camera-aligned root, camera root)."""
    pose, transl = pose_in_camera(batch.pose, batch.transl, batch.world_from_camera)
    return HumanParams(pose, batch.shape, torch.zeros_like(transl), transl)


def world_points(points_cam: Tensor, world_from_camera: Tensor) -> Tensor:
    return camera_to_world(points_cam, world_from_camera)


class HumanModule(AdversarialModule):
    """HumanNet, and with ``gan`` the graph discriminator, trained together."""

    def __init__(
        self, config: HumanTrainConfig, body, deg: Tensor | None = None
    ) -> None:
        if config.loss_frame not in ("camera", "body"):
            raise InputError(
                f"loss_frame must be 'camera' or 'body'; got {config.loss_frame!r}"
            )
        super().__init__(config, build_human_net(config.model, body), deg)
        self.body = body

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
        )

    def human_loss(self, batch: HumanBatch, person_boxes: Tensor):
        """The weighted loss for crops around ``person_boxes``; also the
        prediction, its camera-frame vertices and the unweighted terms."""
        inputs = human_inputs(self.net, batch, person_boxes)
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
                    truth.pose[:, 0].float(), level, self.net.config.heading_bins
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
        )
        return self.weighted_loss(terms), vertices, terms

    def adversarial_graphs(self, vertices_cam: Tensor, batch: HumanBatch):
        """Per frame, the real graph (true body) and the fake one (predicted)."""
        objects, graph = batch.objects, self.config.graph
        segments = segment_boxes(
            world_points(vertices_cam, batch.world_from_camera),
            self.body.segments,
            graph.segment_box,
        )
        args = (objects.gt, objects.frames, objects.categories)
        real = frame_graphs(*args, objects.human, graph)
        fake = frame_graphs(*args, segments, graph)
        return real, fake

    def training_step(self, batch: HumanBatch, _):
        boxes = self.jittered(batch.person_boxes, batch.objects.images)
        loss, vertices, terms = self.human_loss(batch, boxes)
        self.optimise(
            loss, terms, lambda: self.adversarial_graphs(vertices, batch), len(boxes)
        )

    def validation_step(self, batch: HumanBatch, _):
        vertices, joints = predict_people(self.net, self.body, batch)
        _, gt_joints = camera_frame_body(self.body, true_params(batch))
        n = len(joints)
        self.log("val/mpjpe", mpjpe(joints, gt_joints).mean(), batch_size=n)
        self.log("val/pa_mpjpe", pa_mpjpe(joints, gt_joints).mean(), batch_size=n)


@torch.no_grad()
def predict_people(net: HumanNet, body, batch: HumanBatch):
    """Camera-frame vertices and joints of the batch's people from their boxes."""
    pred = net(**human_inputs(net, batch, batch.person_boxes))
    return camera_frame_body(body, pred)


def _loader(frames: HumanFrames, batch: int, shuffle: bool, seed: int):
    return frame_loader(frames, collate, batch, shuffle, seed)


def run_train_human(
    data, out, config: HumanTrainConfig, resume: bool = False, progress: bool = True
) -> dict:
    """Train HumanNet on the training rooms and evaluate it on the test rooms."""
    out = Path(out)
    last = last_checkpoint(out, resume)
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(config.seed, verbose=False)
    body = body_model_for(config.model)
    method = config.graph.segment_box
    train = HumanFrames(data, "train", body, method)
    val = HumanFrames(data, "val", body, method)
    deg = None
    if config.gan:
        deg = degree_histogram(
            [
                g
                for b in _loader(train, 64, False, 0)
                for g in frame_graphs(
                    b.objects.gt,
                    b.objects.frames,
                    b.objects.categories,
                    b.objects.human,
                    config.graph,
                )
            ]
        )
    module = HumanModule(config, body, deg)
    save_config(config, out / "config.json")
    trainer = make_trainer(out, config, len(train) // config.batch_size, progress)
    trainer.fit(
        module,
        train_dataloaders=_loader(train, config.batch_size, True, config.seed),
        val_dataloaders=_loader(val, config.batch_size, False, 0),
        ckpt_path=last,
    )
    net = module.net.cpu().to(memory_format=torch.contiguous_format)
    save_weights(net, config.model, out / MODEL_FILE)
    metrics = evaluate_human_net(net, body, HumanFrames(data, "test", body, method))
    metrics["train_frames"], metrics["epochs_run"] = len(train), trainer.current_epoch
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=1))
    write_atomic(out / "metrics.md", metrics_markdown(metrics))
    return metrics


@torch.no_grad()
def evaluate_human_net(net: HumanNet, body, frames: HumanFrames, batch: int = 16):
    """Pose errors (mm, camera frame) and physical scores of the predicted body
    against the ground-truth furniture and floor, over a split, overall and per
    interaction kind."""
    net.eval()
    rows: dict[str, list[Tensor]] = {}
    kinds: list[str] = []
    offset = 0
    for b in _loader(frames, batch, False, 0):
        vertices, joints = predict_people(net, body, b)
        gt_vertices, gt_joints = camera_frame_body(body, true_params(b))
        values = {
            "mpjpe": mpjpe(joints, gt_joints),
            "v2v": v2v(vertices, gt_vertices),
            "pa_mpjpe": pa_mpjpe(joints, gt_joints),
            "pa_v2v": pa_v2v(vertices, gt_vertices),
        }
        world = world_points(vertices, b.world_from_camera)
        physical = {name: [] for name in PHYSICAL_COLUMNS}
        for k in range(len(world)):
            scene = objects_collision_scene(frames.scenes[offset + k].objects)
            physical["non_collision"].append(non_collision(world[k], scene))
            physical["contact"].append(contact(world[k], scene))
            physical["contact_tolerant"].append(contact_tolerant(world[k], scene))
        offset += len(world)
        values.update({k: torch.stack(v).float().view(-1) for k, v in physical.items()})
        for name, value in values.items():
            rows.setdefault(name, []).append(value.float().view(-1))
        kinds += b.kinds
    merged = {name: torch.cat(v) for name, v in rows.items()}
    return summarize_people(merged, kinds)


def summarize_people(values: dict[str, Tensor], kinds: list[str]) -> dict:
    """Means overall and per interaction kind (``KINDS``, then any other)."""
    out = {name: float(v.mean()) for name, v in values.items()}
    out["people"] = len(kinds)
    table = {}
    for kind in [*KINDS, *sorted(set(kinds) - set(KINDS))]:
        chosen = torch.tensor([k == kind for k in kinds])
        if chosen.any():
            table[kind] = {n: float(v[chosen].mean()) for n, v in values.items()}
            table[kind]["count"] = int(chosen.sum())
    out["per_interaction"] = table
    return out


def metrics_markdown(metrics: dict) -> str:
    """The evaluation as a Markdown table: overall, then per interaction kind."""
    columns = [*POSE_COLUMNS, *PHYSICAL_COLUMNS]
    digits = {c: 1 for c in POSE_COLUMNS} | {c: 3 for c in PHYSICAL_COLUMNS}
    lines = [
        "| | people | " + " | ".join(columns) + " |",
        "|---" * (len(columns) + 2) + "|",
    ]
    rows = [("all", {**metrics, "count": metrics["people"]})]
    rows += list(metrics["per_interaction"].items())
    for name, row in rows:
        cells = " | ".join(f"{row[c]:.{digits[c]}f}" for c in columns)
        lines.append(f"| {name} | {row['count']} | {cells} |")
    return "\n".join(lines) + "\n"


def load_human_net(path: str | Path | None = None) -> HumanNet:
    """A HumanNet saved with its config (no code runs on load); the shipped
    weights when ``path`` is None."""
    if path is None:
        from humanscene.weights import HUMAN_WEIGHTS, shipped

        path = shipped(HUMAN_WEIGHTS)
    return load_weights(path, HumanNetConfig, build_human_net, "HumanNet")
