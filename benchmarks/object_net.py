"""ObjectNet inference time for one frame with 8 objects: crops, network and
decoding to world boxes, at the paper configuration (ResNet-34, 256 px) and
the light one (ResNet-18, 128 px), float32 and bf16 autocast.

    python benchmarks/object_net.py [--repeats 20]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from humanscene.config import ObjectTrainConfig, apply_overrides, apply_preset
from humanscene.models.object_boxes import decode_boxes
from humanscene.models.object_net import build_object_net, object_net_inputs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    g = torch.Generator().manual_seed(0)
    k = 8
    image = torch.rand(1, 3, 216, 384, generator=g)
    boxes = torch.rand(k, 4, generator=g) * torch.tensor([300.0, 150, 60, 50])
    boxes[:, 2:] += boxes[:, :2] + 20
    masks = torch.rand(k, 216, 384, generator=g) > 0.5
    categories = torch.arange(k) % 7
    frames = torch.zeros(k, dtype=torch.long)
    camera_k = torch.tensor([[212.0, 0, 192], [0, 212, 108], [0, 0, 1]]).expand(k, 3, 3)
    pose = torch.eye(4).expand(k, 4, 4)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, {k} objects")
    for name in ("paper", "light"):
        config = apply_overrides(
            apply_preset(ObjectTrainConfig(), name), ["model.mask=true"]
        ).model
        net = build_object_net(config).eval().to(memory_format=torch.channels_last)
        for precision in ("float32", "bf16"):

            def frame(net=net, precision=precision):
                with (
                    torch.no_grad(),
                    torch.autocast("cpu", torch.bfloat16, enabled=precision == "bf16"),
                ):
                    crops, occlusion = object_net_inputs(
                        net, image, boxes, frames, masks
                    )
                    out = net(
                        crops, occlusion, boxes, categories, frames, camera_k, pose
                    )
                    decode_boxes(out, boxes, categories, camera_k, pose)

            frame()
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                frame()
                times.append(time.perf_counter() - start)
            times.sort()
            median, p90 = statistics.median(times), times[int(0.9 * (len(times) - 1))]
            label = f"{name} ({config.backbone}, {config.crop_size} px), {precision}:"
            print(
                f"{label:40s} median {median * 1000:6.1f} ms, p90 {p90 * 1000:6.1f} ms"
            )


if __name__ == "__main__":
    main()
