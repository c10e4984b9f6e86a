"""``humanscene eval``: the whole reconstruction (objects and human together) on
a dataset split, the paper's way, with a report of tables, plots and renders.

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

import json
from pathlib import Path

import numpy as np

from humanscene.data.detections import Detections
from humanscene.errors import InputError
from humanscene.export import png_bytes
from humanscene.files import write_atomic
from humanscene.metrics.evaluator import Evaluator

SHEET_ROW_HEIGHT = 160


def frames_of(data: str | Path, split: str, body):
    """The dataset at ``data``: a humanscene folder, or a PROX root."""
    root = Path(data)
    if not root.is_dir():
        raise InputError(f"{root}: no such dataset folder")
    if (root / "recordings").is_dir():
        from humanscene.data.prox import ProxDataset

        if body.name != "smplx":
            raise InputError(
                f"{root} is PROX, whose people are SMPL-X; pass --human-ckpt of a "
                f"HumanNet trained with body_model=smplx (this one uses {body.name})"
            )
        return ProxDataset(root, body, split)
    from humanscene.data.synth import SynthDataset

    return SynthDataset(root, split)


def detections_of(sample) -> Detections:
    """The frame's true detections, with its masks when the data has them."""
    scene = sample.scene
    if sample.amodal is None:
        return Detections.from_scene(scene)
    count = len(scene.objects)
    people = [sample.visible[count + i] for i in range(len(scene.humans))]
    return Detections.from_scene(scene, list(sample.amodal[:count]), people)


def run_eval(
    data: str | Path,
    out: str | Path,
    split: str = "test",
    object_ckpt=None,
    human_ckpt=None,
    precision: str = "bf16",
    limit: int | None = None,
    sheet_frames: int = 6,
    progress: bool = True,
) -> dict:
    """Evaluate the Reconstructor on a split; write the report; return metrics."""
    from tqdm import tqdm

    from humanscene.infer import Reconstructor

    if limit is not None and limit < 1:
        raise InputError(f"--limit must be at least 1; got {limit}")
    if not Path(data).is_dir():
        raise InputError(f"{data}: no such dataset folder")
    reconstructor = Reconstructor.from_checkpoint(object_ckpt, human_ckpt, precision)
    frames = frames_of(data, split, reconstructor.body)
    count = len(frames) if limit is None else min(limit, len(frames))
    shown = set(np.linspace(0, count - 1, min(sheet_frames, count)).round().astype(int))
    evaluator, sheet = Evaluator(reconstructor.body), []
    for i in tqdm(range(count), "frames", disable=not progress):
        sample = frames[i]
        truth = sample.scene
        image = sample.image.numpy()
        pred = reconstructor(image, detections_of(sample), truth.camera)
        evaluator.add(pred, truth, pred.meta["seconds"]["total"])
        if i in shown:
            sheet.append(qualitative_row(image, pred, truth, reconstructor.body))
    metrics = evaluator.summary()
    metrics["split"], metrics["precision"] = split, precision
    out = Path(out)
    name = "humanscene"
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=1))
    write_atomic(out / "report.md", report_markdown({name: metrics}, str(data)))
    for file, figure in plots(evaluator, {name: metrics}).items():
        write_atomic(out / file, figure)
    write_atomic(out / "qualitative.png", png_bytes(np.concatenate(sheet, axis=0)))
    return metrics


def _fmt(value, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def report_markdown(runs: dict[str, dict], source: str = "") -> str:
    """The paper's tables for one or more evaluated runs (name -> metrics)."""
    parts = [f"# Evaluation{f' on {source}' if source else ''}\n"]
    parts.append(
        "Protocol: true 2D boxes and masks, true camera (the paper's Table 1). "
        "IoU2D* is the bird's-eye-view IoU (the paper's IoU2D); image IoU "
        "compares the image boxes of the predicted and true 3D boxes. Physical "
        "scores: the predicted body against the predicted objects and floor.\n"
    )
    parts.append("## Table 1: scene reconstruction\n")
    parts.append(_table(
        ["Method", "Input", "IoU3D", "IoU2D*", "image IoU", "Non-collision", "Contact"],
        [[n, "Single Image", _fmt(m["iou3d"], 4), _fmt(m["iou_bev"], 4),
          _fmt(m["iou_2d"], 4), _fmt(m["non_collision"], 4), _fmt(m["contact"], 4)]
         for n, m in runs.items()],
    ))  # fmt: skip
    parts.append("## Table 3: human reconstruction (mm)\n")
    parts.append(_table(
        ["Method", "MPJPE", "V2V", "p-MPJPE", "p-V2V"],
        [[n, *(_fmt(m[c], 2) for c in ("mpjpe", "v2v", "pa_mpjpe", "pa_v2v"))]
         for n, m in runs.items()],
    ))  # fmt: skip
    parts.append("## Table 4: object reconstruction\n")
    parts.append(_table(
        ["Method", "IoU3D", "IoU2D*", "centre error (m)", "yaw error (deg)", "s/frame"],
        [[n, _fmt(m["iou3d"], 4), _fmt(m["iou_bev"], 4), _fmt(m["center_error"], 3),
          _fmt(m["yaw_error"], 1), _fmt(m["seconds_per_frame"], 3)]
         for n, m in runs.items()],
    ))  # fmt: skip
    parts.append("## Table 6: human reconstruction, physical scores\n")
    parts.append(_table(
        ["Method", "MPJPE", "V2V", "non-collision", "contact", "contact 2 cm",
         "non-collision (true scene)", "contact (true scene)"],
        [[n, _fmt(m["mpjpe"], 2), _fmt(m["v2v"], 2), _fmt(m["non_collision"], 4),
          _fmt(m["contact"], 4), _fmt(m["contact_tolerant"], 4),
          _fmt(m["against_truth"]["non_collision"], 4),
          _fmt(m["against_truth"]["contact"], 4)]
         for n, m in runs.items()],
    ))  # fmt: skip
    for name, m in runs.items():
        parts.append(_details(name, m))
    return "\n".join(parts)


def _details(name: str, m: dict) -> str:
    parts = [f"## {name}: per category\n"]
    parts.append(_table(
        ["category", "objects", "IoU3D", "IoU2D*", "image IoU", "centre error (m)"],
        [[c, str(r["count"]), _fmt(r["iou3d"], 3), _fmt(r["iou_bev"], 3),
          _fmt(r["iou_2d"], 3), _fmt(r["center_error"], 3)]
         for c, r in m["per_category"].items()],
    ))  # fmt: skip
    parts.append(f"## {name}: per interaction\n")
    parts.append(_table(
        ["kind", "people", "MPJPE", "PA-MPJPE", "non-collision", "contact",
         "penetration max (m)", "floating (m)"],
        [[k, str(r["count"]), _fmt(r["mpjpe"], 1), _fmt(r["pa_mpjpe"], 1),
          _fmt(r["non_collision"], 3), _fmt(r["contact"], 3),
          _fmt(r["penetration_max"], 3), _fmt(r["floating_height"], 3)]
         for k, r in m["per_interaction"].items()],
    ))  # fmt: skip
    parts.append(f"## {name}: physical scores, three ways\n")
    columns = ("non_collision", "contact", "contact_tolerant", "penetration_max",
               "penetration_mean", "floating_height")  # fmt: skip
    sources = [("predicted body, predicted scene", m),
               ("predicted body, true scene", m["against_truth"]),
               ("true body, true scene (the data)", m["ground_truth"])]  # fmt: skip
    parts.append(_table(
        ["", *columns], [[s, *(_fmt(v[c], 4) for c in columns)] for s, v in sources]
    ))  # fmt: skip
    rates = (m["object_penetration_rate"], m["true_object_penetration_rate"])
    parts.append(
        f"Object pairs whose boxes overlap: {_fmt(rates[0], 3)} predicted, "
        f"{_fmt(rates[1], 3)} true; {m['frames']} frames, {m['objects']} objects.\n"
    )
    return "\n".join(parts)


def _figure_png(figure) -> bytes:
    import io

    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(figure)
    return buffer.getvalue()


def plots(evaluator: Evaluator, runs: dict[str, dict]) -> dict[str, bytes]:
    """Per-category IoU bars, error distributions and time against IoU3D."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = next(iter(runs.values()))
    out = {}
    categories = list(summary["per_category"])
    figure, axis = plt.subplots(figsize=(7, 3.2))
    x = np.arange(len(categories))
    for shift, key, label in (
        (-0.2, "iou3d", "IoU3D"),
        (0.2, "iou_bev", "IoU2D (BEV)"),
    ):
        values = [summary["per_category"][c][key] for c in categories]
        axis.bar(x + shift, values, width=0.4, label=label)
    axis.set_xticks(x, categories, rotation=30)
    axis.set_ylim(0, 1)
    axis.set_ylabel("IoU")
    axis.legend()
    out["per_category.png"] = _figure_png(figure)

    figure, axes = plt.subplots(1, 3, figsize=(11, 3))
    panels = [
        ([o["iou3d"] for o in evaluator.objects], "IoU3D per object"),
        ([p["mpjpe"] for p in evaluator.people], "MPJPE per person (mm)"),
        ([p["pa_mpjpe"] for p in evaluator.people], "PA-MPJPE per person (mm)"),
    ]
    for axis, (values, title) in zip(axes, panels, strict=True):
        axis.hist(values, bins=30, color="tab:blue")
        axis.set_title(title)
    out["errors.png"] = _figure_png(figure)

    figure, axis = plt.subplots(figsize=(5, 3.5))
    per_frame = [(f["seconds"], f["iou3d"]) for f in evaluator.frames if "iou3d" in f]
    if per_frame:
        seconds, iou = zip(*per_frame, strict=True)
        axis.scatter(seconds, iou, s=6, alpha=0.3, color="gray", label="frames")
    for name, metrics in runs.items():
        axis.scatter([metrics["seconds_per_frame"]], [metrics["iou3d"]], s=60,
                     label=name)  # fmt: skip
    axis.set_xlabel("seconds per frame")
    axis.set_ylabel("IoU3D")
    axis.legend()
    out["time_vs_iou.png"] = _figure_png(figure)
    return out


def qualitative_row(image: np.ndarray, pred, truth, body) -> np.ndarray:
    """One row of the qualitative sheet: image, prediction overlay, prediction
    top and side views, truth top and side views."""
    from PIL import Image

    from humanscene.render import Renderer, View
    from humanscene.render.views import overlay, scene_meshes, top_side_views

    meshes = scene_meshes(pred, body)
    view = View.from_camera(pred.camera)
    renderer = Renderer(pred.camera.width, pred.camera.height)
    tiles = [
        image,
        overlay(image, meshes, view, renderer=renderer),
        top_side_views(pred, meshes),
        top_side_views(truth, scene_meshes(truth, body)),
    ]
    resized = []
    for tile in tiles:
        width = round(tile.shape[1] * SHEET_ROW_HEIGHT / tile.shape[0])
        picture = Image.fromarray(tile).resize((width, SHEET_ROW_HEIGHT))
        resized.append(np.asarray(picture))
    return np.concatenate(resized, axis=1)


__all__ = ["report_markdown", "run_eval"]
