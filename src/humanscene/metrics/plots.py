"""The evaluation's plots: IoU per category, error distributions, and time
against IoU3D (the paper's Fig. 4), as PNG bytes."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.figure import Figure

from humanscene.metrics.evaluator import Evaluator


def figure_png(figure: Figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    return buffer.getvalue()


def evaluation_plots(evaluator: Evaluator, runs: dict[str, dict]) -> dict[str, bytes]:
    """``per_category.png``, ``errors.png`` and ``time_vs_iou.png`` of an
    evaluation (``runs``: name -> summary; the first gives the bars)."""
    summary = next(iter(runs.values()))
    out = {}
    categories = list(summary["per_category"])
    figure = Figure(figsize=(7, 3.2))
    axis = figure.subplots()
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
    out["per_category.png"] = figure_png(figure)

    figure = Figure(figsize=(11, 3))
    axes = figure.subplots(1, 3)
    panels = [
        ([o["iou3d"] for o in evaluator.objects], "IoU3D per object"),
        ([p["mpjpe"] for p in evaluator.people], "MPJPE per person (mm)"),
        ([p["pa_mpjpe"] for p in evaluator.people], "PA-MPJPE per person (mm)"),
    ]
    for axis, (values, title) in zip(axes, panels, strict=True):
        axis.hist(values, bins=30, color="tab:blue")
        axis.set_title(title)
    out["errors.png"] = figure_png(figure)

    figure = Figure(figsize=(5, 3.5))
    axis = figure.subplots()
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
    out["time_vs_iou.png"] = figure_png(figure)
    return out
