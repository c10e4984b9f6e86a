"""The joint refinement's steps with the gradient in closed form against
autograd's: the refinement calls of a dataset's test frames (the
Reconstructor's own, captured as it runs), then each call again with
``RefineConfig.closed_form`` on and off, interleaved.

    python benchmarks/refine_steps.py --data DATA [--frames 40] [--passes 3]

Prints the milliseconds a call of each (per pass) and how far apart their
results end: the people's moves, the objects' centres, sizes and yaws (m,
rad), and the largest relative difference of a term after the steps.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import humanscene.infer as infer
from humanscene.data.detections import Detections
from humanscene.evaluate import dataset_frames
from humanscene.infer import Reconstructor
from humanscene.physics.refine import RefineConfig, refine_scene
from humanscene.synth.calibration import calibration_frames


def captured_calls(data: str, frames: int) -> list:
    """``(args, kwargs)`` of the refinement calls of ``frames`` test frames
    taken evenly (bf16 networks, true 2D boxes, masks and camera)."""
    reconstructor = Reconstructor.from_checkpoint(
        precision="bf16", calibration=calibration_frames
    )
    calls, refine = [], infer.refine_scene

    def capture(*args, **kwargs):
        calls.append((args, kwargs))
        return refine(*args, **kwargs)

    infer.refine_scene = capture
    try:
        test = dataset_frames(data, "test", reconstructor.body)
        for i in range(0, len(test), max(1, len(test) // frames))[:frames]:
            sample = test[i]
            detections = Detections.from_scene(
                sample.scene, sample.amodal, sample.visible
            )
            reconstructor(sample.image.numpy(), detections, sample.scene.camera)
    finally:
        infer.refine_scene = refine
    return calls


def with_closed_form(call, closed_form: bool):
    args, kwargs = call
    args = list(args)
    args[10] = dataclasses.replace(args[10] or RefineConfig(), closed_form=closed_form)
    return refine_scene(*args, **kwargs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--passes", type=int, default=3)
    args = parser.parse_args()
    calls = captured_calls(args.data, args.frames)
    times: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(args.passes + 1):  # the first pass warms up
        for closed_form in (False, True):
            start = time.perf_counter()
            for call in calls:
                with_closed_form(call, closed_form)
            times[closed_form].append(1000 * (time.perf_counter() - start) / len(calls))
    apart = {"move": 0.0, "center": 0.0, "size": 0.0, "yaw": 0.0, "terms": 0.0}
    for call in calls:
        fast, slow = with_closed_form(call, True), with_closed_form(call, False)
        differences = {
            "move": fast.translation - slow.translation,
            **{f: getattr(fast.objects, f) - getattr(slow.objects, f)
               for f in ("center", "size", "yaw")},
        }  # fmt: skip
        for name, difference in differences.items():
            if difference.numel():
                apart[name] = max(apart[name], float(difference.abs().max()))
        for name, (_, after) in slow.energy.items():
            relative = abs(fast.energy[name][1] - after) / max(abs(after), 1e-3)
            apart["terms"] = max(apart["terms"], relative)
    print(f"{len(calls)} refinement calls of {args.data}'s test frames")
    for closed_form, label in ((False, "autograd"), (True, "closed form")):
        passes = ", ".join(f"{t:.2f}" for t in times[closed_form][1:])
        median = statistics.median(times[closed_form][1:])
        print(f"{label:12s} {median:6.2f} ms a call (passes: {passes})")
    print("apart: " + ", ".join(f"{name} {value:.1e}" for name, value in apart.items()))


if __name__ == "__main__":
    main()
