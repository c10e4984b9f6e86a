"""``humanscene bench``: time per frame of the whole Reconstructor, and of its
stages, at the paper configuration and with the shipped weights.

A frame is one person and 8 objects in a ``width`` x ``height`` image, with a
known camera (the estimated-camera path adds no network work). "shipped"
runs the shipped weights (both of the photo configuration); the paper
configuration (not shipped: its networks are over the size limit) runs
freshly initialised networks, which take the same time (seeded, so that
their compiled trunks are converted, or calibrated, once per machine).
Stages are those the Reconstructor records in ``Scene.meta["seconds"]``:
``blazepose`` (BlazePose in the person's box), ``human`` (crop, HumanNet,
body model), ``keypoint_fit`` (the body onto BlazePose's torso keypoints, unless the
refinement is off), ``consistency`` (the body rendered against BlazePose's
view), ``objects`` (crops, ObjectNet, box decoding), ``refine`` (the
joint refinement, unless turned off), ``furniture`` (each final box's
template piece) and ``total``. The result names the CPU and the bf16 and
int8 matrix instructions it has (:func:`cpu_description`): ratios to the
reference compare between machines that share them.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from torchvision.models import resnet34

from humanscene.body import load_body_model
from humanscene.config import HumanNetConfig, ObjectNetConfig, apply_preset
from humanscene.constants import OBJECT_CATEGORIES
from humanscene.data.crops import box_masks
from humanscene.data.detections import Detection, Detections
from humanscene.infer import Reconstructor, default_intrinsics
from humanscene.models.checkpoints import load_human_net, load_object_net
from humanscene.models.human_net import build_human_net
from humanscene.models.object_net import build_object_net
from humanscene.models.runtime import cpu_flags
from humanscene.physics.refine import RefineConfig, refine_config
from humanscene.scene import Camera
from humanscene.synth.calibration import calibration_frames

CONFIGURATIONS = ("paper", "shipped")
# the instructions bf16 and int8 matrix products run on, by their /proc/cpuinfo names
MATRIX_FEATURES = ("amx_bf16", "amx_int8", "avx512_bf16", "avx512_vnni", "avx_vnni")


def cpu_description(cpuinfo: str | None = None) -> dict:
    """``{"name", "cores", "matrix"}``: the CPU's model name, its logical
    cores and which of ``MATRIX_FEATURES`` it has (they set what bf16 and
    int8 gain, so they tell which machines' ratios compare), from
    ``/proc/cpuinfo`` where there is one."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            cpuinfo = ""
    lines = (line.partition(":") for line in cpuinfo.splitlines())
    fields = {key.strip(): value.strip() for key, _, value in lines if value}
    flags = cpu_flags(cpuinfo)
    return {
        "name": fields.get("model name") or platform.processor() or "unknown",
        "cores": os.cpu_count(),
        "matrix": [f for f in MATRIX_FEATURES if f in flags],
    }


def bench_frame(width: int, height: int, objects: int = 8, seed: int = 0):
    """A deterministic noise image, its detections (one person, ``objects``
    furniture boxes with their masks) and a level camera 1.4 m up."""
    rng = np.random.default_rng(seed)
    image = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    corners = rng.uniform(0, 0.8, (objects, 2)) * [width, height]
    sizes = rng.uniform(0.1, 0.2, (objects, 2)) * [width, height]
    boxes = torch.tensor(np.concatenate([corners, corners + sizes], 1)).float()
    masks = box_masks(boxes, height, width)
    detections = Detections(
        [
            Detection(OBJECT_CATEGORIES[k % len(OBJECT_CATEGORIES)], boxes[k], masks[k])
            for k in range(objects)
        ],
        [Detection("person", torch.tensor([0.4, 0.2, 0.55, 0.9]) * torch.tensor(
            [width, height, width, height]))],
    )  # fmt: skip
    world_from_camera = torch.eye(4)
    world_from_camera[:3, :3] = torch.tensor([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    world_from_camera[2, 3] = 1.4
    camera = Camera(default_intrinsics(width, height), width, height, world_from_camera)
    return image, detections, camera


def reconstructor_for(
    name: str,
    precision: str,
    body,
    refine: bool | RefineConfig = True,
    runtime: str | None = None,
):
    """The Reconstructor of a configuration (see the module docstring), with
    the joint refinement unless ``refine`` is False, its trunks on ``runtime``."""
    if name == "shipped":
        object_net, human_net = load_object_net(), load_human_net()
    else:
        object_config = apply_preset(ObjectNetConfig(mask=True), name)
        human_config = apply_preset(HumanNetConfig(), name)
        with torch.random.fork_rng():  # the same weights every launch: cached once
            torch.manual_seed(0)
            object_net = build_object_net(object_config)
            human_net = build_human_net(human_config, body)
    return Reconstructor(
        object_net, human_net, body, precision,
        refine=refine_config(refine), runtime=runtime,
        calibration=calibration_frames,
    )  # fmt: skip


class Reference:
    """The machine's speed in the same run: torchvision's ResNet-34 on 8 crops
    of 256 px, channels-last, eager, under bf16 autocast (but for ``"32"``);
    a call times one pass (seconds)."""

    def __init__(self, precision: str) -> None:
        self.net = resnet34().eval().to(memory_format=torch.channels_last)
        self.crops = torch.randn(8, 3, 256, 256).to(memory_format=torch.channels_last)
        self.bf16 = precision != "32"

    @torch.no_grad()
    def __call__(self) -> float:
        with torch.autocast("cpu", torch.bfloat16, enabled=self.bf16):
            start = time.perf_counter()
            self.net(self.crops)
            return time.perf_counter() - start


def interleaved(
    reconstructors: dict[str, Reconstructor],
    reference: Reference,
    frame: tuple,
    frames: int,
    warmup: int,
) -> dict:
    """Each reconstructor on ``frame`` (image, detections, camera), a pass of
    the reference before each round, so that all share the machine's moment
    (shared machines change speed within a minute): ``{"reference":
    {"median_s"}, name: {"median_s", "p90_s", "ratio", "first_frame_s",
    "stages"}}``; ``first_frame_s`` is each one's first frame."""
    times: list[float] = []
    seconds: dict[str, dict[str, list[float]]] = {n: {} for n in reconstructors}
    first: dict[str, float] = {}
    for i in range(warmup + frames):
        passed = reference()
        if i >= warmup:
            times.append(passed)
        for name, reconstructor in reconstructors.items():
            stages = reconstructor(*frame).meta["seconds"]
            first.setdefault(name, stages["total"])
            if i >= warmup:
                for stage, value in stages.items():
                    seconds[name].setdefault(stage, []).append(value)
    median = statistics.median(times)
    out: dict = {"reference": {"median_s": median}}
    for name, stages in seconds.items():
        total = stages.pop("total")
        out[name] = {
            "median_s": statistics.median(total),
            "p90_s": float(np.percentile(total, 90)),
            "ratio": statistics.median(total) / median,
            "first_frame_s": first[name],
            "stages": {k: statistics.median(v) for k, v in stages.items()},
        }
    return out


def run_bench(
    frames: int = 20,
    warmup: int = 3,
    width: int = 640,
    height: int = 480,
    precision: str = "auto",
    refine: bool | RefineConfig = True,
    runtime: str | None = None,
) -> dict:
    """``{"reference": {"median_s"}, "runtime", "precision", "cpu", config: {"median_s",
    "p90_s", "ratio", "load_s", "first_frame_s", "stages": {stage: median_s}}}``
    (``cpu``: :func:`cpu_description`):
    the configurations' frames and the reference's passes interleaved
    (:func:`interleaved`); ``ratio`` is a median over the reference's;
    ``load_s`` building the Reconstructor (the networks made and their
    trunks compiled, the runtime's converted trunks read from the cache;
    int8's calibration on the first launch), ``first_frame_s`` the first
    frame after it (start-up)."""
    body = load_body_model("anny")
    reconstructors, load = {}, {}
    for name in CONFIGURATIONS:
        start = time.perf_counter()
        reconstructors[name] = reconstructor_for(name, precision, body, refine, runtime)
        load[name] = time.perf_counter() - start
    out = interleaved(
        reconstructors, Reference(precision), bench_frame(width, height), frames,
        warmup,
    )  # fmt: skip
    out["runtime"] = reconstructors[CONFIGURATIONS[0]].runtime
    out["precision"] = reconstructors[CONFIGURATIONS[0]].precision
    out["cpu"] = cpu_description()
    for name in CONFIGURATIONS:
        out[name]["load_s"] = load[name]
    return out
