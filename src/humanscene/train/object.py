"""ObjectNet training and evaluation (``humanscene train object``, ``eval object``).

Training (a Lightning module with manual optimisation): the frame's objects are
cropped from jittered 2D boxes (scale and translation augmentation), encoded
targets are computed for those boxes, and the Total3D terms are weighted as
the paper does. With ``gan``, each step then also builds, per frame, a real
graph (true objects + true human) and a fake one (predicted objects + true
human), puts both in one batch through the discriminator (BatchNorm must see
them together), adds the weighted non-saturating generator term, and then
updates the discriminator on real vs detached fakes.

Run folder: ``objectnet.pt`` (weights + config; :func:`load_object_net`),
``config.json``, ``checkpoints/last.ckpt`` (resume with ``--resume``), CSV and
TensorBoard logs, ``metrics.json``/``metrics.md`` of the final evaluation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import lightning as L
import torch
from torch import Tensor

from humanscene.config import (
    ObjectNetConfig,
    ObjectTrainConfig,
    save_config,
)
from humanscene.constants import OBJECT_CATEGORIES
from humanscene.data.crops import (
    image_tensor,
    occlusion_masks,
)
from humanscene.data.synth import SynthDataset, read_masks
from humanscene.files import write_atomic
from humanscene.geometry.boxes import Box3D
from humanscene.graph.scene_graph import degree_histogram, person_segment_boxes
from humanscene.losses.object import object_loss_terms
from humanscene.metrics.boxes import box_errors, image_boxes, iou_2d, summarize_boxes
from humanscene.models.object_boxes import category_ids, decode_boxes, encode_boxes
from humanscene.models.object_net import ObjectNet, object_net_inputs
from humanscene.train.shared import (
    AdversarialModule,
    frame_graphs,
    frame_loader,
    last_checkpoint,
    load_weights,
    make_trainer,
    save_weights,
)

MODEL_FILE = "objectnet.pt"


@dataclass
class ObjectBatch:
    """The objects of several frames, ready for ObjectNet.

    ``frames`` maps each of the K objects to its frame; camera tensors are per
    object; ``human`` holds each frame's 7 contact-segment boxes (B, 7).
    """

    images: Tensor  # (B, 3, H, W) in [0, 1]
    boxes2d: Tensor  # (K, 4)
    categories: Tensor  # (K,)
    frames: Tensor  # (K,)
    occlusion: Tensor  # (K, H, W) bool
    K: Tensor  # (K, 3, 3)
    world_from_camera: Tensor  # (K, 4, 4)
    gt: Box3D  # (K,)
    human: Box3D  # (B, 7)

    def to(self, device) -> ObjectBatch:
        tensors = ("images", "boxes2d", "categories", "frames", "occlusion", "K")
        return ObjectBatch(
            *(getattr(self, name).to(device) for name in tensors),
            self.world_from_camera.to(device),
            self.gt.to(device),
            self.human.to(device),
        )


class ObjectFrames(torch.utils.data.Dataset):
    """A split of a humanscene dataset as ObjectNet inputs (one dict per frame).

    The human's contact-segment boxes come from the ground-truth body (for the
    graph discriminator) and are computed once here. ``occlusion=False`` skips
    reading the masks (an empty (K, 0, 0) tensor stands in).
    """

    def __init__(
        self,
        root,
        split: str,
        body,
        segment_method: str = "plane",
        occlusion: bool = True,
    ) -> None:
        self.occlusion = occlusion
        self.data = SynthDataset(root, split)
        scenes = [self.data.scene(i) for i in range(len(self.data))]
        keep = [i for i, s in enumerate(scenes) if s.objects and len(s.humans) == 1]
        self.indices, self.scenes = keep, [scenes[i] for i in keep]
        self.human = person_segment_boxes(self.scenes, body, segment_method)

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> dict:
        from humanscene.data.images import read_rgb

        scene = self.scenes[i]
        folder = self.data.frames[self.indices[i]]
        count = len(scene.objects)
        if self.occlusion:
            visible, amodal = read_masks(folder / "masks.npz", count + 1)
            occlusion = occlusion_masks(amodal[:-1], visible[-1])
        else:
            occlusion = torch.zeros(count, 0, 0, dtype=torch.bool)
        return {
            "image": image_tensor(
                torch.from_numpy(read_rgb(folder / "rgb.png").copy())
            ),
            "boxes2d": torch.stack([o.box2d for o in scene.objects]),
            "categories": category_ids([o.category for o in scene.objects]),
            "occlusion": occlusion,
            "K": scene.camera.K,
            "world_from_camera": scene.camera.world_from_camera,
            "gt": Box3D.stack([o.box for o in scene.objects]),
            "human": self.human[i],
        }


def collate(frames: list[dict]) -> ObjectBatch:
    counts = [len(f["boxes2d"]) for f in frames]
    return ObjectBatch(
        images=torch.stack([f["image"] for f in frames]),
        boxes2d=torch.cat([f["boxes2d"] for f in frames]),
        categories=torch.cat([f["categories"] for f in frames]),
        frames=torch.repeat_interleave(torch.arange(len(frames)), torch.tensor(counts)),
        occlusion=torch.cat([f["occlusion"] for f in frames]),
        K=torch.cat(
            [f["K"].expand(n, 3, 3) for f, n in zip(frames, counts, strict=True)]
        ),
        world_from_camera=torch.cat(
            [
                f["world_from_camera"].expand(n, 4, 4)
                for f, n in zip(frames, counts, strict=True)
            ]
        ),
        gt=Box3D.cat([f["gt"] for f in frames]),
        human=Box3D.stack([f["human"] for f in frames]),
    )


def network_inputs(net: ObjectNet, batch: ObjectBatch, boxes2d: Tensor):
    """Crops (and occlusion-mask crops) of ``boxes2d`` in the batch's images."""
    return object_net_inputs(
        net.config, batch.images, boxes2d, batch.frames, batch.occlusion
    )


class ObjectModule(AdversarialModule):
    """ObjectNet, and with ``gan`` the graph discriminator, trained together."""

    def __init__(self, config: ObjectTrainConfig, deg: Tensor | None = None) -> None:
        super().__init__(config, ObjectNet(config.model), deg)

    def weighted_loss(self, terms) -> Tensor:
        c = self.config
        ratio = c.residual_ratio
        return c.loss_scale * (
            c.lambda_size * terms.size
            + c.lambda_ori * (terms.yaw_bin + ratio * terms.yaw_residual)
            + c.lambda_centroid
            * (terms.distance_bin + ratio * terms.distance_residual + terms.offset)
        )

    def object_loss(self, batch: ObjectBatch, boxes2d: Tensor):
        """The weighted Total3D loss for crops of ``boxes2d``; also the
        predictions and the unweighted terms."""
        crops, masks = network_inputs(self.net, batch, boxes2d)
        pred = self.net(
            crops,
            masks,
            boxes2d,
            batch.categories,
            batch.frames,
            batch.K,
            batch.world_from_camera,
        )
        target = encode_boxes(
            batch.gt, boxes2d, batch.categories, batch.K, batch.world_from_camera
        )
        terms = object_loss_terms(pred, target)
        return self.weighted_loss(terms), pred, terms

    def adversarial_graphs(self, pred, batch: ObjectBatch, boxes2d: Tensor):
        """Per frame, the real graph and the fake one (predicted objects)."""
        fake_boxes = decode_boxes(
            pred, boxes2d, batch.categories, batch.K, batch.world_from_camera
        )
        args = (batch.frames, batch.categories, batch.human, self.config.graph)
        real = frame_graphs(batch.gt, *args)
        fake = frame_graphs(fake_boxes.to(torch.float32), *args)
        return real, fake

    def training_step(self, batch: ObjectBatch, _):
        boxes2d = self.jittered(batch.boxes2d, batch.images)
        loss, pred, terms = self.object_loss(batch, boxes2d)
        self.optimise(
            loss,
            terms,
            lambda: self.adversarial_graphs(pred, batch, boxes2d),
            len(boxes2d),
        )

    def validation_step(self, batch: ObjectBatch, _):
        boxes = predict_boxes(self.net, batch)
        iou = box_errors(boxes.to(torch.float32), batch.gt)["iou3d"]
        self.log("val/iou3d", iou.mean(), prog_bar=True, batch_size=len(iou))


@torch.no_grad()
def predict_boxes(net: ObjectNet, batch: ObjectBatch) -> Box3D:
    """World boxes of a batch's objects from their given 2D boxes."""
    crops, masks = network_inputs(net, batch, batch.boxes2d)
    pred = net(
        crops,
        masks,
        batch.boxes2d,
        batch.categories,
        batch.frames,
        batch.K,
        batch.world_from_camera,
    )
    return decode_boxes(
        pred, batch.boxes2d, batch.categories, batch.K, batch.world_from_camera
    )


def _loader(frames: ObjectFrames, batch: int, shuffle: bool, seed: int):
    return frame_loader(frames, collate, batch, shuffle, seed)


def run_train_object(
    data, out, config: ObjectTrainConfig, resume: bool = False, progress: bool = True
) -> dict:
    """Train ObjectNet on the training rooms and evaluate it on the test rooms."""
    from humanscene.body import load_body_model

    out = Path(out)
    last = last_checkpoint(out, resume)
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(config.seed, verbose=False)
    body = load_body_model("anny")
    train = ObjectFrames(data, "train", body, config.graph.segment_box)
    val = ObjectFrames(data, "val", body, config.graph.segment_box)
    deg = None
    if config.gan:
        real = [
            g
            for b in _loader(train, 64, False, 0)
            for g in frame_graphs(b.gt, b.frames, b.categories, b.human, config.graph)
        ]
        deg = degree_histogram(real)
    module = ObjectModule(config, deg)
    save_config(config, out / "config.json")
    trainer = make_trainer(out, config, len(train) // config.frames_per_batch, progress)
    trainer.fit(
        module,
        train_dataloaders=_loader(train, config.frames_per_batch, True, config.seed),
        val_dataloaders=_loader(val, config.frames_per_batch, False, 0),
        ckpt_path=last,
    )
    net = module.net.cpu().to(memory_format=torch.contiguous_format)
    save_weights(net, config.model, out / MODEL_FILE)
    metrics = evaluate_object_net(
        net, ObjectFrames(data, "test", body, config.graph.segment_box)
    )
    metrics["train_frames"], metrics["epochs_run"] = len(train), trainer.current_epoch
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=1))
    write_atomic(out / "metrics.md", metrics_markdown(metrics))
    return metrics


@torch.no_grad()
def evaluate_object_net(net: ObjectNet, frames: ObjectFrames, batch: int = 8) -> dict:
    """Box metrics over a split, with the ground-truth 2D boxes and occlusion
    masks (the paper's Table 1 protocol)."""
    net.eval()
    rows: dict[str, list[Tensor]] = {}
    box2d_iou, categories = [], []
    for b in _loader(frames, batch, False, 0):
        pred = predict_boxes(net, b).to(torch.float32)
        for name, values in box_errors(pred, b.gt).items():
            rows.setdefault(name, []).append(values.float())
        height, width = b.images.shape[-2:]
        for k in range(len(pred)):
            box = image_boxes(
                pred[k : k + 1], b.K[k], b.world_from_camera[k], width, height
            )[0]
            box2d_iou.append(iou_2d(box, b.boxes2d[k]))
        categories += [OBJECT_CATEGORIES[c] for c in b.categories.tolist()]
    merged = {name: torch.cat(values) for name, values in rows.items()}
    return summarize_boxes(merged, categories, torch.stack(box2d_iou))


def metrics_markdown(metrics: dict) -> str:
    """The evaluation as a Markdown table: overall, then per category."""
    columns = ["iou3d", "iou_bev", "iou_2d", "size_error", "yaw_error", "center_error"]
    lines = [
        "| | objects | " + " | ".join(columns) + " |",
        "|---" * (len(columns) + 2) + "|",
        f"| all | {metrics['objects']} | "
        + " | ".join(f"{metrics[c]:.3f}" for c in columns)
        + " |",
    ]
    for category, row in metrics["per_category"].items():
        lines.append(
            f"| {category} | {row['count']} | "
            + " | ".join(f"{row[c]:.3f}" for c in columns)
            + " |"
        )
    return "\n".join(lines) + "\n"


def load_object_net(path: str | Path | None = None) -> ObjectNet:
    """An ObjectNet saved with its config (no code runs on load); the shipped
    weights when ``path`` is None."""
    if path is None:
        from humanscene.weights import OBJECT_WEIGHTS, shipped

        path = shipped(OBJECT_WEIGHTS)
    return load_weights(path, ObjectNetConfig, ObjectNet, "ObjectNet")
