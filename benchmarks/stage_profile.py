"""Where a frame's time goes: the whole Reconstructor under torch.profiler,
its steps labelled (image conversion, BlazePose, crops, each trunk,
RelationNet, regressors, box decoding, body model, refinement, template
meshes, consistency, Scene building), on `humanscene bench`'s frame.

    python benchmarks/stage_profile.py [--config shipped|paper] [--frames N]
        [--no-refine] [--runtime torch|openvino] [--precision auto|bf16|32|int8]

Prints, per label, the milliseconds per frame (a label's time includes the
labels inside it) and its share of the frame, and the busiest torch
operators. The profiler adds a few microseconds to every operator, so steps
made of many small ones (the refinement: about 1,100 per Adam step) read
slower here than in ``humanscene bench``; compare shares within one run.
"""

from __future__ import annotations

import argparse
import functools

import torch
from torch.profiler import ProfilerActivity, profile, record_function

import humanscene.infer as infer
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


def label_modules(reconstructor) -> None:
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
    for label, module in parts.items():
        if module is not None:
            module.forward = labelled(module.forward, label)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", choices=["shipped", "paper"], default="shipped")
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--no-refine", action="store_true")
    parser.add_argument("--runtime", choices=RUNTIMES, default=None)
    parser.add_argument("--precision", choices=[AUTO, *PRECISIONS], default=AUTO)
    args = parser.parse_args()
    for name, label in FUNCTIONS.items():
        setattr(infer, name, labelled(getattr(infer, name), label))
    for name, label in METHODS.items():
        method = getattr(infer.Reconstructor, name)
        setattr(infer.Reconstructor, name, labelled(method, label))
    body = load_body_model("anny")
    reconstructor = reconstructor_for(
        args.config, args.precision, body, not args.no_refine, args.runtime
    )
    label_modules(reconstructor)
    image, detections, camera = bench_frame(640, 480)
    for _ in range(3):  # warm-up
        reconstructor(image, detections, camera)
    with profile(activities=[ProfilerActivity.CPU]) as run:
        for _ in range(args.frames):
            with record_function("frame"):
                reconstructor(image, detections, camera)
    events = {e.key: e for e in run.key_averages()}
    frame = events["frame"].cpu_time_total / args.frames / 1e3
    labels = ["frame", *METHODS.values(), *FUNCTIONS.values()]
    labels += [k for k in events if k.startswith(("HumanNet ", "ObjectNet "))]
    rows = []
    for label in dict.fromkeys(labels):
        if label in events:
            ms = events[label].cpu_time_total / args.frames / 1e3
            rows.append((ms, label))
    print(f"{args.config}, 640x480, {reconstructor.precision}, refine "
          f"{not args.no_refine}, trunks "
          f"on {reconstructor.runtime}, {args.frames} frames, "
          f"torch {torch.__version__}")  # fmt: skip
    print("| step | ms per frame | share |\n|---|---|---|")
    for ms, label in sorted(rows, reverse=True):
        print(f"| {label} | {ms:.1f} | {100 * ms / frame:.0f}% |")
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
