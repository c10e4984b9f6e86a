"""What each part of the joint refinement does: the Reconstructor on a
dataset's test frames with the networks alone, the default refinement and
refinements with some of its settings (``RefineConfig`` fields) changed, all
on the same frames in one process.

    python benchmarks/refine_parts.py --data DATA [--limit N] [--precision P] \
        [NAME=FIELD:VALUE[,FIELD:VALUE...] ...]

    e.g. nofit=keypoint_fit:False nolift=lift:False nosnap=snap:False \
         nosteps=steps:0 nofit_nosteps=keypoint_fit:False,steps:0 \
         "knees=articulated:('left_knee','right_knee'),bend_lr:0.03"

Prints per variant IoU3D, MPJPE (and per interaction kind), PA-MPJPE,
non-collision, contact (and per interaction kind), the overlapping object
pairs and the seconds per frame (true 2D boxes, masks and camera, as
``humanscene eval``).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import re

from humanscene.data.detections import Detections
from humanscene.evaluate import dataset_frames
from humanscene.infer import Reconstructor
from humanscene.metrics.evaluator import Evaluator
from humanscene.models.runtime import AUTO, PRECISIONS
from humanscene.physics.refine import RefineConfig
from humanscene.synth.calibration import calibration_frames


def variant(text: str) -> tuple[str, RefineConfig]:
    """``NAME=FIELD:VALUE,...`` -> (NAME, the default config so changed)."""
    name, _, changes = text.partition("=")
    fields = {f.name for f in dataclasses.fields(RefineConfig)}
    settings = {}
    for change in filter(None, re.split(r",(?=\w+:)", changes)):
        field, _, value = change.partition(":")
        if field not in fields:
            raise SystemExit(f"{text}: RefineConfig has no field {field!r}")
        settings[field] = ast.literal_eval(value)
    return name, RefineConfig(**settings)


def row(name: str, metrics: dict) -> str:
    kinds = " ".join(
        f"{kind} {values['mpjpe']:.0f}"
        for kind, values in metrics["per_interaction"].items()
    )
    physical = " ".join(
        f"{kind} {values['non_collision']:.4f}/{values['contact']:.3f}"
        for kind, values in metrics["per_interaction"].items()
        if values.get("non_collision") is not None
    )
    return (
        f"{name:16s} IoU3D {metrics['iou3d']:.4f}  MPJPE {metrics['mpjpe']:.1f} "
        f"({kinds})  PA {metrics['pa_mpjpe']:.1f}  non-collision "
        f"{metrics['non_collision']:.4f}  contact {metrics['contact']:.3f}  "
        f"overlapping {metrics['object_penetration_rate']:.2%}  "
        f"{metrics['seconds_per_frame']:.3f} s/frame\n"
        f"{'':16s} non-collision/contact by kind: {physical}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--limit", type=int)
    parser.add_argument(
        "--precision", default="bf16", choices=[AUTO, *PRECISIONS],
        help="the networks' (default bf16, as docs/results.md's tables)",
    )  # fmt: skip
    parser.add_argument("variants", nargs="*", type=variant)
    args = parser.parse_args()
    reconstructor = Reconstructor.from_checkpoint(
        precision=args.precision, refine=True, calibration=calibration_frames
    )
    configs = {"alone": None, "default": RefineConfig(), **dict(args.variants)}
    frames = dataset_frames(args.data, args.split, reconstructor.body)
    count = len(frames) if args.limit is None else min(args.limit, len(frames))
    evaluators = {name: Evaluator(reconstructor.body) for name in configs}
    for i in range(count):
        sample = frames[i]
        detections = Detections.from_scene(sample.scene, sample.amodal, sample.visible)
        image = sample.image.numpy()
        for name, config in configs.items():
            reconstructor.refine = config
            pred = reconstructor(image, detections, sample.scene.camera)
            evaluators[name].add(pred, sample.scene, pred.meta["seconds"]["total"])
    print(f"{count} frames of {args.data} ({args.split})")
    for name, evaluator in evaluators.items():
        print(row(name, evaluator.summary()))


if __name__ == "__main__":
    main()
