"""HumanNet inference time for one person in a frame with 8 objects: crops,
network (person trunk, object trunk for RelationNet, iterative regressor) and
the anny body model, at the paper configuration (ResNet-50 at 224 px, objects
ResNet-34 at 128 px) and the light one (ResNet-18 at 128 px, objects ResNet-18
at 64 px) and the photo one (the light one with the pretrained
EfficientNet-Lite0 at 160 px reading BlazePose's keypoints and mask), float32
and bf16 autocast; then BlazePose itself (mediapipe, in the person's box) on
matplotlib's Grace Hopper photo, the photo configuration's extra input.

    python benchmarks/human_net.py [--repeats 20]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from humanscene.body import load_body_model
from humanscene.config import HumanTrainConfig, apply_preset
from humanscene.models.human_net import (
    build_human_net,
    camera_frame_body,
    human_net_inputs,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    g = torch.Generator().manual_seed(0)
    image = torch.rand(1, 3, 216, 384, generator=g)
    person = torch.tensor([[160.0, 40, 210, 200]])
    boxes = torch.rand(8, 4, generator=g) * torch.tensor([300.0, 150, 60, 50])
    boxes[:, 2:] += boxes[:, :2] + 20
    frames = torch.zeros(8, dtype=torch.long)
    K = torch.tensor([[[212.0, 0, 192], [0, 212, 108], [0, 0, 1]]])
    body = load_body_model("anny")
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    keypoints = torch.rand(1, 33, 3, generator=g) * torch.tensor([384.0, 216, 1])
    seen = {"keypoints": keypoints, "world": torch.rand(1, 33, 3, generator=g),
            "masks": torch.rand(1, 216, 384, generator=g) > 0.5}  # fmt: skip
    for name in ("paper", "light", "photo"):
        config = apply_preset(HumanTrainConfig(), name).model
        net = build_human_net(config, body).eval().to(memory_format=torch.channels_last)
        for precision in ("float32", "bf16"):

            def person_forward(config=config, net=net, precision=precision):
                with (
                    torch.no_grad(),
                    torch.autocast("cpu", torch.bfloat16, enabled=precision == "bf16"),
                ):
                    inputs = human_net_inputs(
                        net, image, person, K, boxes, frames, **seen
                    )
                    pred = net(**inputs)
                camera_frame_body(body, pred)

            person_forward()
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                person_forward()
                times.append(time.perf_counter() - start)
            print(
                f"{name:5s} {config.backbone} {config.crop_size}px "
                f"(objects {config.object_backbone} {config.object_crop_size}px) "
                f"{precision:7s}: median {1000 * statistics.median(times):.1f} ms, "
                f"min {1000 * min(times):.1f} ms"
            )
    blazepose(args.repeats)


def blazepose(repeats: int) -> None:
    """BlazePose in a person's box on a real photo, milliseconds."""
    from pathlib import Path

    import matplotlib
    import numpy as np
    from PIL import Image

    from humanscene.data.detect import PoseFinder

    path = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    photo = np.asarray(Image.open(path).convert("RGB"))
    box = torch.tensor([10.0, 24, 512, 600])
    with PoseFinder() as finder:
        finder.in_box(photo, box)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            finder.in_box(photo, box)
            times.append(time.perf_counter() - start)
    print(
        f"BlazePose in the box (512x600 photo): median "
        f"{1000 * statistics.median(times):.1f} ms, min {1000 * min(times):.1f} ms"
    )


if __name__ == "__main__":
    main()
