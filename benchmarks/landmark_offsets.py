"""Where BlazePose puts the keypoint fit's landmarks on a body: BlazePose in
each true person box of a dataset's frames, against the true bodies'
joints; per landmark (shoulders, hips, the ears' midpoint) the offset in the
torso's frame (``humanscene.physics.keypoint_fit.torso_frame``) that best
carries the joint onto it in the image (smooth L1 over the box's longer
side, L-BFGS), left and right made mirror images.

    python benchmarks/landmark_offsets.py --data DATA [--split train] [--seated]

Prints each landmark's offset (cm: towards the left hip, up, forward) and
its mean image error (over the box's side) at the joint and at the offset
point; the last line is ``LANDMARK_OFFSETS`` (metres) for
``humanscene.physics.keypoint_fit``; with ``--seated``, over the people
whose gluteus touches something alone: ``SEATED_OFFSETS``.
"""

from __future__ import annotations

import argparse

import torch

from humanscene.data.detections import Detections
from humanscene.evaluate import dataset_frames
from humanscene.geometry.transforms import project
from humanscene.infer import Reconstructor
from humanscene.metrics.evaluator import camera_bodies
from humanscene.physics.keypoint_fit import (
    EARS,
    MIN_VISIBILITY,
    TORSO,
    landmark_points,
    torso_targets,
)

NAMES = ["left shoulder", "right shoulder", "left hip", "right hip", "ears"]
MIRROR = torch.tensor([-1.0, 1.0, 1.0])  # left <-> right in the torso's frame


def observations(data: str, split: str, seated: bool = False):
    """True joints (N, J, 3) in the camera frame, BlazePose's targets (N, T,
    2) and whether seen (N, T), box sides (N,) and intrinsics (N, 3, 3) of
    every person BlazePose finds (with ``seated``, whose gluteus touches)."""
    reconstructor = Reconstructor.from_checkpoint(refine=False)
    frames = dataset_frames(data, split, reconstructor.body)
    joints, targets, seen, sides, intrinsics = [], [], [], [], []
    for i in range(len(frames)):
        sample = frames[i]
        detections = Detections.from_scene(sample.scene, sample.amodal, sample.visible)
        people = detections.people
        found = reconstructor.see_people(sample.image.numpy(), people)
        _, true = camera_bodies(sample.scene, reconstructor.body)
        for p, person in enumerate(people):
            touching = sample.scene.humans[p].contact or {}
            if found[p] is None or (seated and not touching.get("gluteus")):
                continue
            target, visible = torso_targets(found[p].keypoints[None].float())
            joints.append(true[p].float())
            targets.append(target[0])
            seen.append(visible[0])
            sides.append(float((person.box2d[2:] - person.box2d[:2]).amax()))
            intrinsics.append(sample.scene.camera.K.float())
    return (torch.stack(joints), torch.stack(targets), torch.stack(seen),
            torch.tensor(sides), torch.stack(intrinsics))  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="train")
    parser.add_argument("--seated", action="store_true")
    args = parser.parse_args()
    joints, targets, seen, sides, intrinsics = observations(
        args.data, args.split, args.seated
    )

    def errors(offsets: torch.Tensor) -> torch.Tensor:  # (N, T)
        points = landmark_points(joints, offsets)
        uv = torch.stack(
            [project(p, k) for p, k in zip(points, intrinsics, strict=True)]
        )
        return (uv - targets).norm(dim=-1) / sides[:, None]

    def mirrored(free: torch.Tensor) -> torch.Tensor:  # (3, 3) -> (5, 3)
        ears = free[2] * torch.tensor([0.0, 1, 1])
        return torch.stack([free[0], free[0] * MIRROR, free[1], free[1] * MIRROR, ears])

    free = torch.zeros(3, 3, requires_grad=True)
    optimiser = torch.optim.LBFGS([free], max_iter=200, line_search_fn="strong_wolfe")

    def closure():
        optimiser.zero_grad()
        loss = torch.nn.functional.smooth_l1_loss(
            errors(mirrored(free))[seen], torch.zeros(int(seen.sum())), beta=0.02
        )
        loss.backward()
        return loss

    optimiser.step(closure)
    offsets = mirrored(free.detach())
    before, after = errors(torch.zeros(5, 3)), errors(offsets)
    kind = "seated people" if args.seated else "people"
    print(f"{len(joints)} {kind} of {args.data} ({args.split}); landmarks "
          f"{[*TORSO, EARS]}, visibility >= {MIN_VISIBILITY}")  # fmt: skip
    for t, name in enumerate(NAMES):
        kept = seen[:, t]
        print(
            f"{name:15s} offset {[round(float(v) * 100, 1) for v in offsets[t]]} cm"
            f"  error {float(before[kept, t].mean()):.4f} -> "
            f"{float(after[kept, t].mean()):.4f} ({int(kept.sum())} seen)"
        )
    print([[round(float(v), 3) for v in row] for row in offsets])


if __name__ == "__main__":
    main()
