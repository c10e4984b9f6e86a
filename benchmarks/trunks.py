"""Each image trunk alone on OpenVINO: float32, bf16 and int8, milliseconds
per batch (median of 30 passes after 5), with the thread count of the run.

    python benchmarks/trunks.py [--threads 2]

The shipped networks' trunks at their crops' sizes and batches (one person,
8 objects), and the paper configuration's ObjectNet trunk (ResNet-34, 8 crops
of 256 px). int8 is calibrated here on random crops (its speed does not
depend on them), in a temporary cache folder, so that nothing of it reaches
the cache the Reconstructor reads.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import torch

from humanscene.cache import CACHE_ENV
from humanscene.models.backbones import ResNetTrunk
from humanscene.models.checkpoints import load_human_net, load_object_net
from humanscene.models.runtime import compile_trunk


def median_ms(forward, batch: torch.Tensor, passes: int = 30) -> float:
    times = []
    for i in range(passes + 5):
        start = time.perf_counter()
        forward(batch)
        if i >= 5:
            times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    objects, human = load_object_net(), load_human_net()
    (trunk, shape), (masks, mask_shape) = objects.trunk_inputs()
    (person, person_shape), (others, others_shape) = human.trunk_inputs()
    torch.manual_seed(0)
    rows = [
        ("ObjectNet trunk (EfficientNet-Lite0)", trunk, shape, 8),
        ("ObjectNet mask encoder", masks, mask_shape, 8),
        ("HumanNet trunk (EfficientNet-Lite0)", person, person_shape, 1),
        ("HumanNet object trunk (ResNet-18)", others, others_shape, 8),
        ("paper ObjectNet trunk (ResNet-34)", ResNetTrunk("resnet34").eval(),
         (3, 256, 256), 8),
    ]  # fmt: skip
    print(f"{args.threads} threads")
    print("| trunk | input | float32 ms | bf16 ms | int8 ms |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as cache:
        os.environ[CACHE_ENV] = cache
        for name, module, shape, batch in rows:
            crops = torch.rand(batch, *shape)

            def samples(_, shape=shape, batch=batch):
                return [torch.rand(batch, *shape).numpy() for _ in range(8)]

            times = [
                median_ms(compile_trunk(module, shape, precision, samples), crops)
                for precision in ("32", "bf16", "int8")
            ]
            size = f"{batch} x {' x '.join(map(str, shape))}"
            print(
                f"| {name} | {size} | " + " | ".join(f"{t:.1f}" for t in times) + " |"
            )


if __name__ == "__main__":
    main()
