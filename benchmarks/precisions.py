"""Each precision side by side: `humanscene bench`'s frame through the
shipped and the paper configurations at every precision asked for, their
frames interleaved with the ResNet-34 reference's passes in one process (a
shared machine's speed changes from minute to minute; this way every
configuration sees the same moments).

    python benchmarks/precisions.py [--precisions bf16,int8] [--frames 20]
        [--no-refine] [--json]

Prints a table (seconds per frame and the ratio to the reference) or the
JSON of :func:`humanscene.bench.interleaved`. int8 calibrates each
configuration's trunks once per machine (the paper configuration's seeded
networks have the same weights every launch).
"""

from __future__ import annotations

import argparse
import json

from humanscene.bench import (
    CONFIGURATIONS,
    Reference,
    bench_frame,
    interleaved,
    reconstructor_for,
)
from humanscene.body import load_body_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--precisions", default="bf16,int8")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--refine", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    body = load_body_model("anny")
    reconstructors = {
        f"{name} {precision}": reconstructor_for(name, precision, body, args.refine)
        for precision in args.precisions.split(",")
        for name in CONFIGURATIONS
    }
    result = interleaved(
        reconstructors, Reference("bf16"), bench_frame(640, 480), args.frames,
        args.warmup,
    )  # fmt: skip
    if args.json:
        print(json.dumps(result, indent=1))
        return
    print(f"reference {result.pop('reference')['median_s']:.3f} s")
    print("| configuration | median s | p90 s | x reference | stages (ms) |")
    print("|---|---|---|---|---|")
    for name, row in result.items():
        stages = ", ".join(f"{k} {v * 1000:.0f}" for k, v in row["stages"].items())
        print(f"| {name} | {row['median_s']:.3f} | {row['p90_s']:.3f} | "
              f"{row['ratio']:.2f} | {stages} |")  # fmt: skip


if __name__ == "__main__":
    main()
