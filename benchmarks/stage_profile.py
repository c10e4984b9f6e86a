"""Where a frame's time goes: the whole Reconstructor under torch.profiler,
its steps labelled (image conversion, BlazePose, crops, each trunk,
RelationNet, regressors, box decoding, body model, refinement, template
meshes, consistency, Scene building), on `humanscene bench`'s frame.

    python benchmarks/stage_profile.py [--config shipped|paper] [--frames N]
        [--no-refine] [--runtime torch|openvino] [--precision auto|bf16|32|int8]
        [--timers]

Prints, per label, the milliseconds per frame (a label's time includes the
labels inside it) and its share of the frame, and the busiest torch
operators. The profiler adds a few microseconds to every operator, so steps
made of many small ones (the refinement's torch parts) read slower here
than in ``humanscene bench``; compare shares within one run. ``--timers``
times the same labels by the clock alone (the median over the frames of
each label's time in a frame; no operator table): what they take without
the profiler.
"""

from __future__ import annotations

import argparse
import collections
import functools
import statistics
import time

import torch
from torch.profiler import ProfilerActivity, profile, record_function

import humanscene.infer as infer
import humanscene.physics.refine as refine
import humanscene.physics.rigid_energy as rigid_energy
from humanscene.bench import bench_frame, reconstructor_for
from humanscene.body import load_body_model
from humanscene.compiled import RUNTIMES
from humanscene.models.runtime import AUTO, PRECISIONS

# functions the Reconstructor calls by their names in humanscene.infer
FUNCTIONS = {
    "image_tensor": "image conversion",
    "human_net_inputs": "person crops and inputs",
    "object_net_inputs": "object crops and masks",
    "camera_frame_body": "body model",
    "decode_boxes": "box decoding",
    "furnished": "template furniture",
    "refine_scene": "refinement",
    "Scene": "Scene building",
}
# the refinement's parts, by their names in their modules
REFINE_PARTS = {
    (refine, "_lifted"): "the lift",
    (refine, "_snapped"): "the snap",
    (refine, "separating_moves"): "the separation",
    (rigid_energy, "adam_steps"): "Adam steps",
}
METHODS = {
    "see_people": "BlazePose",
    "_consistency": "consistency",
    "_people": "HumanNet stage",
    "_objects": "ObjectNet stage",
}


def labelled(function, label: str):
    @functools.wraps(function)
    def call(*args, **kwargs):
        with record_function(label):
            return function(*args, **kwargs)

    return call


class Timers:
    """Wall-clock time per label in the current frame (the sum over a
    label's calls in it; no label runs inside itself)."""

    def __init__(self) -> None:
        self.frame: collections.Counter = collections.Counter()
        self.frames: list[collections.Counter] = []

    def labelled(self, function, label: str):
        @functools.wraps(function)
        def call(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.frame[label] += time.perf_counter() - start

        return call

    def next_frame(self) -> None:
        self.frames.append(self.frame)
        self.frame = collections.Counter()

    def medians(self) -> dict[str, float]:
        """Milliseconds per frame, the median over the frames, by label."""
        labels = {k for frame in self.frames for k in frame}
        return {
            k: 1e3 * statistics.median(frame[k] for frame in self.frames)
            for k in labels
        }


def label_modules(reconstructor, label=labelled) -> None:
    """Wrap the networks' parts in labels (instance attributes, this run only)."""
    human, objects = reconstructor.human_net, reconstructor.object_net
    parts = {
        "HumanNet trunk": human.trunk,
        "HumanNet object trunk": human.object_trunk,
        "HumanNet RelationNet": human.relation,
        "HumanNet regressor": human.regressor,
        "ObjectNet trunk": objects.trunk,
        "ObjectNet RelationNet": objects.relation,
        "ObjectNet mask encoder": objects.mask_encoder,
    }
    for name, module in parts.items():
        if module is not None:
            module.forward = label(module.forward, name)


def print_rows(ms: dict[str, float]) -> None:
    """The labels' milliseconds per frame as a table, largest first."""
    print("| step | ms per frame | share |\n|---|---|---|")
    for label, value in sorted(ms.items(), key=lambda kv: -kv[1]):
        print(f"| {label} | {value:.1f} | {100 * value / ms['frame']:.0f}% |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", choices=["shipped", "paper"], default="shipped")
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--no-refine", action="store_true")
    parser.add_argument("--runtime", choices=RUNTIMES, default=None)
    parser.add_argument("--precision", choices=[AUTO, *PRECISIONS], default=AUTO)
    parser.add_argument("--timers", action="store_true")
    args = parser.parse_args()
    timers = Timers() if args.timers else None
    label = labelled if timers is None else timers.labelled
    for name, text in FUNCTIONS.items():
        setattr(infer, name, label(getattr(infer, name), text))
    for name, text in METHODS.items():
        method = getattr(infer.Reconstructor, name)
        setattr(infer.Reconstructor, name, label(method, text))
    for (module, name), text in REFINE_PARTS.items():
        setattr(module, name, label(getattr(module, name), text))
    body = load_body_model("anny")
    reconstructor = reconstructor_for(
        args.config, args.precision, body, not args.no_refine, args.runtime
    )
    label_modules(reconstructor, label)
    image, detections, camera = bench_frame(640, 480)
    for _ in range(3):  # warm-up
        reconstructor(image, detections, camera)
    heading = (
        f"{args.config}, 640x480, {reconstructor.precision}, refine "
        f"{not args.no_refine}, trunks on {reconstructor.runtime}, "
        f"{args.frames} frames, torch {torch.__version__}"
    )
    if timers is not None:
        timers.frames.clear()
        timers.frame.clear()
        for _ in range(args.frames):
            start = time.perf_counter()
            reconstructor(image, detections, camera)
            timers.frame["frame"] = time.perf_counter() - start
            timers.next_frame()
        print(f"{heading}, timed by the clock")
        print_rows(timers.medians())
        return
    with profile(activities=[ProfilerActivity.CPU]) as run:
        for _ in range(args.frames):
            with record_function("frame"):
                reconstructor(image, detections, camera)
    events = {e.key: e for e in run.key_averages()}
    labels = ["frame", *METHODS.values(), *FUNCTIONS.values(), *REFINE_PARTS.values()]
    labels += [k for k in events if k.startswith(("HumanNet ", "ObjectNet "))]
    print(heading)
    print_rows({
        k: events[k].cpu_time_total / args.frames / 1e3
        for k in dict.fromkeys(labels) if k in events
    })  # fmt: skip
    print("\nbusiest operators (self time, ms per frame):")
    operators = sorted(
        (e for e in run.key_averages() if e.key.startswith("aten::")),
        key=lambda e: e.self_cpu_time_total, reverse=True,
    )  # fmt: skip
    for e in operators[:12]:
        print(f"  {e.key:40s} {e.self_cpu_time_total / args.frames / 1e3:7.1f}"
              f"  ({e.count // args.frames} calls)")  # fmt: skip


if __name__ == "__main__":
    main()
