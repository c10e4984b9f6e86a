"""How much of the people's joint error is their distance from the camera:
the Reconstructor on a dataset's test frames (true 2D boxes, masks and
camera, as ``humanscene eval``), each predicted body compared with the true
one in the camera frame.

    python benchmarks/depth_bias.py --data DATA [--no-refine] [--limit N]

Prints per interaction kind: MPJPE; MPJPE once each body is scaled about the
camera's centre by its best factor (what a body the right size at the right
distance would score: the scale and depth that one photo cannot tell
apart), and that factor's mean; MPJPE with every body scaled by 0.97; the
bodies' size (mean joint distance from their centroid) and depth (mean
joint depth), predicted over true.
"""

from __future__ import annotations

import argparse
import collections
import statistics

import torch

from humanscene.constants import interaction_kind
from humanscene.data.detections import Detections
from humanscene.evaluate import dataset_frames
from humanscene.infer import Reconstructor
from humanscene.metrics.evaluator import camera_bodies
from humanscene.synth.calibration import calibration_frames


def scores(pred: torch.Tensor, true: torch.Tensor) -> dict[str, float]:
    """One person's figures, joints (24, 3) in the camera frame."""

    def error(points):
        return float((points - true).norm(dim=-1).mean() * 1000)

    def size(points):
        return (points - points.mean(0)).norm(dim=-1).mean()

    best = float((pred * true).sum() / pred.square().sum())
    return {
        "mpjpe": error(pred),
        "scaled best": error(best * pred),
        "best factor": best,
        "scaled 0.97": error(0.97 * pred),
        "size ratio": float(size(pred) / size(true)),
        "depth ratio": float(pred[:, 2].mean() / true[:, 2].mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--limit", type=int)
    parser.add_argument("--no-refine", action="store_true")
    args = parser.parse_args()
    reconstructor = Reconstructor.from_checkpoint(
        refine=not args.no_refine, calibration=calibration_frames
    )
    frames = dataset_frames(args.data, args.split, reconstructor.body)
    count = len(frames) if args.limit is None else min(args.limit, len(frames))
    rows = collections.defaultdict(list)
    for i in range(count):
        sample = frames[i]
        detections = Detections.from_scene(sample.scene, sample.amodal, sample.visible)
        pred = reconstructor(sample.image.numpy(), detections, sample.scene.camera)
        if not pred.humans:
            continue
        _, joints = camera_bodies(pred, reconstructor.body)
        _, true = camera_bodies(sample.scene, reconstructor.body)
        for p, human in enumerate(sample.scene.humans):
            row = scores(joints[p], true[p])
            rows[interaction_kind(human.interaction)].append(row)
            rows["all"].append(row)
    print(
        f"{count} frames of {args.data} ({args.split}), refined: {not args.no_refine}"
    )
    for kind, people in rows.items():
        means = {k: statistics.fmean(r[k] for r in people) for k in people[0]}
        print(f"{kind:6s} {len(people):4d} people  " + "  ".join(
            f"{k} {v:.3f}" if "ratio" in k or "factor" in k else f"{k} {v:.1f}"
            for k, v in means.items()
        ))  # fmt: skip


if __name__ == "__main__":
    main()
