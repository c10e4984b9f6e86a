"""Graph discriminator speed: building graphs from boxes and body vertices, and
forward+backward, for a batch of 256 scenes of 6 objects + 7 contact segments,
in graphs per second.

    python benchmarks/discriminator.py [--batch 256] [--repeats 10] [--no-compile]

Training compiles the discriminator (``torch.compile``, dynamic shapes; about
40 s once), so forward+backward is timed eager and compiled.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from humanscene.body import load_body_model
from humanscene.geometry import Box3D
from humanscene.graph import build_scene_graphs, degree_histogram, scene_boxes
from humanscene.losses import discriminator_loss
from humanscene.models.discriminator import GraphDiscriminator


def median_seconds(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--no-compile", action="store_true", help="eager timings only")
    args = parser.parse_args()
    b = args.batch
    body = load_body_model("anny")
    generator = torch.Generator().manual_seed(0)
    with torch.no_grad():
        vertices = body(
            torch.eye(3).repeat(b, 24, 1, 1),
            torch.rand(b, 6, generator=generator),
            torch.randn(b, 3, generator=generator),
        ).vertices
    objects = Box3D.from_yaw(
        torch.randn(b, 6, 3, generator=generator),
        torch.rand(b, 6, 3, generator=generator) + 0.3,
        torch.randn(b, 6, generator=generator),
    )

    def build():
        return build_scene_graphs(scene_boxes(objects, vertices, body.segments))

    batch = build()
    model = GraphDiscriminator(degree_histogram(batch))
    model.train()

    def forward_backward(net):
        def step():
            net.zero_grad()
            logits = net(batch)
            discriminator_loss(logits[: b // 2], logits[b // 2 :]).backward()

        return step

    build_s = median_seconds(build, args.repeats)
    train_s = median_seconds(forward_backward(model), args.repeats)
    with torch.no_grad():
        forward_s = median_seconds(lambda: model(batch), args.repeats)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, batch {b}")
    for name, seconds in (
        ("build graphs from boxes + vertices", build_s),
        ("forward + backward", train_s),
        ("forward only", forward_s),
    ):
        print(f"{name + ':':36s}{b / seconds:8.0f} graphs/s ({seconds * 1000:.1f} ms)")
    if not args.no_compile:
        compiled = torch.compile(model, dynamic=True)
        start = time.perf_counter()
        forward_backward(compiled)()
        compile_s = time.perf_counter() - start
        step_s = median_seconds(forward_backward(compiled), args.repeats)
        print(
            f"{'forward + backward, compiled:':36s}{b / step_s:8.0f} graphs/s "
            f"({step_s * 1000:.1f} ms; compiling took {compile_s:.0f} s)"
        )


if __name__ == "__main__":
    main()
