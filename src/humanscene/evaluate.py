"""``humanscene eval``: the whole reconstruction (objects and human together) on
a dataset split, the paper's way, with a report of tables, plots and renders;
and the evaluation of one network (``eval object``, ``eval human``, and the
trainers' validation and test).

Every test frame is reconstructed by the :class:`~humanscene.infer.Reconstructor`
from its image, the true camera and the true 2D detections (boxes; the
objects' amodal masks and the person's visible mask where the data has them),
the paper's Table 1 protocol, and scored by
:class:`~humanscene.metrics.evaluator.Evaluator`. A humanscene dataset folder
or a PROX root (``recordings/`` inside; needs an SMPL-X HumanNet) is read.

Written to ``--out``: ``metrics.json``, ``report.md`` (tables laid out like the
paper's Tables 1, 3, 4 and 6, then per category and per interaction),
``per_category.png``, ``errors.png``, ``time_vs_iou.png`` (the paper's Fig. 4)
and ``qualitative.png`` (image, overlay, top and side views of prediction and
truth, as Fig. 3).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import torch
from torch import Tensor
from tqdm import tqdm

from humanscene.constants import OBJECT_CATEGORIES
from humanscene.data.crops import box_occlusion
from humanscene.data.detections import Detections
from humanscene.data.frames import (
    HumanBatch,
    HumanFrames,
    LayoutFrames,
    ObjectBatch,
    ObjectFrames,
    frame_loader,
)
from humanscene.data.prox import ProxDataset
from humanscene.data.synth import SynthDataset
from humanscene.errors import InputError
from humanscene.export import png_bytes
from humanscene.files import check_writable, write_all_atomic
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.iou import iou_3d
from humanscene.infer import Reconstructor
from humanscene.metrics.evaluator import Evaluator
from humanscene.metrics.plots import evaluation_plots
from humanscene.metrics.report import report_markdown
from humanscene.models.human_net import (
    HumanNet,
    HumanParams,
    camera_frame_body,
    human_net_inputs,
    params_in_camera,
)
from humanscene.models.layout_net import (
    LayoutNet,
    LayoutParams,
    layout_inputs,
    true_layout,
)
from humanscene.models.object_boxes import decode_boxes
from humanscene.models.object_net import ObjectNet, object_net_inputs
from humanscene.physics.refine import RefineConfig
from humanscene.render.views import comparison_row
from humanscene.scene import Camera
from humanscene.synth.calibration import calibration_frames

SHEET_FRAMES = 6  # rows of the qualitative sheet


# ---------------------------------------------------------------- one network


MASKS = ("true", "box")
"""Occlusion masks an evaluation gives ObjectNet: the true amodal ones minus
the person (the paper's protocol), or the filled 2D boxes minus the person
(what a real detector's boxes give)."""


def check_masks(masks: str) -> None:
    if masks not in MASKS:
        raise InputError(f"masks must be one of {list(MASKS)}; got {masks!r}")


@torch.no_grad()
def predict_boxes(net: ObjectNet, batch: ObjectBatch, masks: str = "true") -> Box3D:
    """World boxes (K,) of a batch's objects from their given 2D boxes and
    ``masks`` (see ``MASKS``)."""
    occlusion = batch.occlusion
    if masks == "box":
        height, width = batch.images.shape[-2:]
        occlusion = box_occlusion(
            batch.boxes2d, batch.frames, batch.person_masks, height, width
        )
    crops, mask_crops = object_net_inputs(
        net, batch.images, batch.boxes2d, batch.frames, occlusion
    )
    pred = net(
        crops, mask_crops, batch.boxes2d, batch.categories, batch.frames, batch.K,
        batch.world_from_camera,
    )  # fmt: skip
    return decode_boxes(
        pred, batch.boxes2d, batch.categories, batch.K, batch.world_from_camera
    )


@torch.no_grad()
def predict_people(net: HumanNet, body, batch: HumanBatch):
    """Camera-frame vertices (B, V, 3) and joints (B, 24, 3) of the batch's
    people from their boxes, and HumanNet's output."""
    objects = batch.objects
    inputs = human_net_inputs(
        net, objects.images, batch.person_boxes, batch.K, objects.boxes2d,
        objects.frames, batch.world_from_camera, **batch.seen(),
    )  # fmt: skip
    params = net(**inputs)
    return *camera_frame_body(body, params), params


def add_object_batch(
    evaluator: Evaluator, net: ObjectNet, batch: ObjectBatch, masks: str = "true"
) -> None:
    """Score ObjectNet's boxes for a batch of frames, frame by frame."""
    pred = predict_boxes(net, batch, masks).to(torch.float32)
    height, width = batch.images.shape[-2:]
    for frame in range(len(batch.images)):
        chosen = batch.frames == frame
        if not chosen.any():
            continue
        first = int(chosen.nonzero()[0, 0])
        camera = Camera(
            batch.K[first].cpu(), width, height, batch.world_from_camera[first].cpu()
        )
        names = [OBJECT_CATEGORIES[c] for c in batch.categories[chosen].tolist()]
        evaluator.add_objects(
            pred[chosen].to("cpu"), batch.gt[chosen].to("cpu"), names, camera
        )


def true_params(batch: HumanBatch) -> HumanParams:
    """The batch's true bodies in HumanNet's frames (its loss's and metrics'
    ground truth)."""
    return params_in_camera(
        batch.pose, batch.shape, batch.transl, batch.world_from_camera
    )


def add_person_batch(
    evaluator: Evaluator, net: HumanNet, body, batch: HumanBatch, scenes=None
) -> None:
    """Score HumanNet's bodies for a batch of people; with the frames'
    ``scenes``, also against their objects and floor."""
    vertices, joints, params = predict_people(net, body, batch)
    true_vertices, true_joints = camera_frame_body(body, true_params(batch))
    if params.contact_logits is not None:
        evaluator.add_contact_predictions(
            params.contact_logits.cpu(), batch.contact.cpu()
        )
    evaluator.add_people(
        vertices.float().cpu(), joints.float().cpu(), true_vertices.float().cpu(),
        true_joints.float().cpu(), batch.kinds, batch.world_from_camera.float().cpu(),
        None if scenes is None else [s.objects for s in scenes],
    )  # fmt: skip


def evaluate_object_net(
    net: ObjectNet, frames: ObjectFrames, batch: int = 8, masks: str = "true"
) -> dict:
    """Box metrics of ObjectNet over a split, from the true 2D boxes and the
    true occlusion masks (the paper's Table 1 protocol) or box ones
    (``masks``, see ``MASKS``)."""
    check_masks(masks)
    net.eval()
    evaluator = Evaluator(physical=False)
    for b in frame_loader(frames, batch):
        add_object_batch(evaluator, net, b, masks)
    summary = evaluator.summary()
    summary["masks"] = masks
    return summary


def evaluate_human_net(net: HumanNet, body, frames: HumanFrames, batch: int = 16):
    """Pose errors (mm, camera frame) of HumanNet over a split, and the physical
    scores of its bodies against the true furniture and floor, overall and
    per interaction kind."""
    net.eval()
    if net.reads_blazepose:
        frames.require_blazepose()
    evaluator = Evaluator(body)
    for i, b in enumerate(frame_loader(frames, batch)):
        scenes = frames.scenes[i * batch : (i + 1) * batch]
        add_person_batch(evaluator, net, body, b, scenes)
    return evaluator.summary()


def layout_errors(pred: LayoutParams, true: LayoutParams) -> dict[str, Tensor]:
    """Per image (B,): pitch, roll and up-direction errors (degrees), the
    camera height's error (m) and the layout boxes' 3D IoU, each in its own
    level frame (so the IoU leaves pitch and roll out, as they are reported
    apart)."""
    pitch, roll = pred.pitch_roll()
    true_pitch, true_roll = true.pitch_roll()
    cosine = (pred.up * true.up).sum(1).clamp(-1, 1)
    return {
        "pitch_error": torch.rad2deg((pitch - true_pitch).abs()),
        "roll_error": torch.rad2deg((roll - true_roll).abs()),
        "up_error": torch.rad2deg(torch.acos(cosine)),
        "height_error": (pred.height - true.height).abs(),
        "layout_iou": iou_3d(
            pred.box().to(torch.float64), true.box().to(torch.float64)
        ),
    }


def evaluate_layout_net(net: LayoutNet, frames: LayoutFrames, batch: int = 16) -> dict:
    """LayoutNet over a split: the mean and median of each of
    :func:`layout_errors` over its frames."""
    net.eval()
    errors: dict[str, list] = {}
    for b in frame_loader(frames, batch):
        with torch.no_grad():
            pred = net(*layout_inputs(b.images, b.K))
        for name, value in layout_errors(
            pred, true_layout(b.world_from_camera, b.rooms)
        ).items():
            errors.setdefault(name, []).append(value.float())
    out: dict = {"frames": len(frames)}
    for name, values in errors.items():
        value = torch.cat(values)
        out[name] = float(value.mean())
        out[f"{name}_median"] = float(value.median())
    return out


def layout_metrics_markdown(metrics: dict) -> str:
    """One LayoutNet's evaluation as a table: means (medians)."""
    names = ("pitch_error", "roll_error", "up_error", "height_error", "layout_iou")
    header = ("pitch (°)", "roll (°)", "up (°)", "height (m)", "layout IoU3D")
    cells = [f"{metrics[n]:.3f} ({metrics[n + '_median']:.3f})" for n in names]
    return (
        f"| frames | {' | '.join(header)} |\n|{'---|' * (len(names) + 1)}\n"
        f"| {metrics['frames']} | {' | '.join(cells)} |\n"
        "\nMeans, medians in brackets.\n"
    )


# ---------------------------------------------------------------- whole scenes


def dataset_frames(data: str | Path, split: str, body):
    """The dataset at ``data``: a humanscene folder, or a PROX root."""
    root = Path(data)
    if not root.is_dir():
        raise InputError(f"{root}: no such dataset folder")
    if (root / "recordings").is_dir():
        if body.name != "smplx":
            raise InputError(
                f"{root} is PROX, whose people are SMPL-X; pass --human-ckpt of a "
                f"HumanNet trained with body_model=smplx (this one uses {body.name})"
            )
        return ProxDataset(root, body, split)
    return SynthDataset(root, split)


def evaluated_runs(metrics: dict) -> dict[str, dict]:
    """The report's rows of one ``run_eval``: name -> metrics."""
    name = "humanscene, refined" if metrics["refine"] else "humanscene, networks alone"
    runs = {name: metrics}
    if "networks_alone" in metrics:
        runs["humanscene, networks alone"] = metrics["networks_alone"]
    return runs


def run_eval(
    data: str | Path,
    out: str | Path,
    split: str = "test",
    object_ckpt=None,
    human_ckpt=None,
    precision: str = "auto",
    limit: int | None = None,
    sheet_frames: int = SHEET_FRAMES,
    progress: bool = True,
    refine: bool | RefineConfig = True,
    masks: str = "true",
    compare: bool = False,
    runtime: str | None = None,
) -> dict:
    """Evaluate the Reconstructor on a split (with the joint refinement unless
    ``refine`` is False; its trunks on ``runtime``, the default where None);
    write the report; return metrics. ``masks="box"``
    gives it the true 2D boxes alone, as a real detector would: objects get
    their filled boxes, people BlazePose's masks. ``compare``: the networks
    alone too, on the same frames (``metrics["networks_alone"]``, beside the
    refined in ``report.md``)."""
    check_masks(masks)
    if compare and not refine:
        raise InputError("--compare sets the refined beside --no-refine; drop one")
    if limit is not None and limit < 1:
        raise InputError(f"--limit must be at least 1; got {limit}")
    if not Path(data).is_dir():
        raise InputError(f"{data}: no such dataset folder")
    out = check_writable(out)
    reconstructor = Reconstructor.from_checkpoint(
        object_ckpt,
        human_ckpt,
        precision,
        refine=refine,
        runtime=runtime,
        calibration=calibration_frames,
    )
    frames = dataset_frames(data, split, reconstructor.body)
    count = len(frames) if limit is None else min(limit, len(frames))
    shown = set(np.linspace(0, count - 1, min(sheet_frames, count)).round().astype(int))
    evaluator, sheet = Evaluator(reconstructor.body), []
    plain = None
    if compare:  # the same networks, without the refinement
        plain, alone = copy.copy(reconstructor), Evaluator(reconstructor.body)
        plain.refine = None
    for i in tqdm(range(count), "frames", disable=not progress):
        sample = frames[i]
        truth = sample.scene
        image = sample.image.numpy()
        if masks == "true":
            detections = Detections.from_scene(truth, sample.amodal, sample.visible)
        else:
            detections = Detections.from_scene(truth)
        pred = reconstructor(image, detections, truth.camera)
        evaluator.add(pred, truth, pred.meta["seconds"]["total"])
        if plain is not None:
            unrefined = plain(image, detections, truth.camera)
            alone.add(unrefined, truth, unrefined.meta["seconds"]["total"])
        if i in shown:
            sheet.append(comparison_row(image, pred, truth, reconstructor.body))
    metrics = evaluator.summary()
    metrics["split"], metrics["precision"] = split, reconstructor.precision
    metrics["runtime"] = reconstructor.runtime
    metrics["refine"], metrics["masks"] = bool(refine), masks
    if plain is not None:
        metrics["networks_alone"] = alone.summary() | {"refine": False}
    runs = evaluated_runs(metrics)
    write_all_atomic(out, {
        "metrics.json": json.dumps(metrics, indent=1),
        "report.md": report_markdown(runs, str(data)),
        **evaluation_plots(evaluator, runs),
        "qualitative.png": png_bytes(np.concatenate(sheet, axis=0)),
    })  # fmt: skip
    return metrics
