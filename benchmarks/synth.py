"""Synthetic data speed: frames per second at 384x216 in one process, and the
share of person placements that were rejected (by reason).

    python benchmarks/synth.py [--rooms 10] [--frames-per-room 8] [--seed 0]

Times ``run_synth`` end to end (placement, rendering, writing), with and
without the one-off start (loading the body model, the GL context).
"""

from __future__ import annotations

import argparse
import tempfile
import time

from humanscene.synth.generate import SynthConfig, run_synth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rooms", type=int, default=10)
    parser.add_argument("--frames-per-room", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    config = SynthConfig(args.rooms, args.frames_per_room, args.seed, 384, 216)
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        warm = SynthConfig(1, 1, args.seed + 1, 384, 216)
        run_synth(f"{out}/warm", warm, progress=False)  # pays the start-up
        started = time.perf_counter()
        summary = run_synth(f"{out}/data", config, progress=False)
        done = time.perf_counter()
    frames = summary["frames"]
    rejected = sum(summary["rejections"].values())
    print(f"frames: {frames} ({args.rooms} rooms x {args.frames_per_room}) at 384x216")
    print(f"start-up (body model, GL context, one frame): {started - start:.2f} s")
    print(
        f"frames per second (after start-up):           {frames / (done - started):.1f}"
    )
    print(
        f"frames per second (including start-up):       {frames / (done - start):.1f}"
    )
    share = rejected / max(summary["attempts"], 1)
    print(f"placements rejected: {rejected} of {summary['attempts']} ({share:.0%})")
    for reason, count in sorted(summary["rejections"].items(), key=lambda kv: -kv[1]):
        print(f"  {reason}: {count}")


if __name__ == "__main__":
    main()
