"""anny body-model timings: first and cached load, forward and backward.

    python benchmarks/body_model.py [--skip-first-load] [--repeats N]

The first load builds anny's model data in a fresh temporary cache folder
(what a new machine pays once); the cached load reads the compact copy from
the cache folder. docs/results.md lists the figures.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import torch

# In a new process: seconds to import torch and humanscene, then to load anny
# (anny's own import, warp's start and reading or building the model data).
LOAD = (
    "import time; t0 = time.perf_counter(); import torch; "
    "from humanscene.body import load_body_model; t1 = time.perf_counter(); "
    "load_body_model('anny'); print(t1 - t0, time.perf_counter() - t1)"
)


def timed_load(cache: str | None) -> tuple[float, float]:
    env = dict(os.environ)
    if cache is not None:
        env["HUMANSCENE_CACHE"] = cache
    out = subprocess.run(
        [sys.executable, "-c", LOAD],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    imports, load = out.stdout.strip().splitlines()[-1].split()
    return float(imports), float(load)


def median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-first-load", action="store_true")
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")

    if not args.skip_first_load:
        with tempfile.TemporaryDirectory() as cache:
            print(f"first load (builds the cache): {timed_load(cache)[1]:8.1f} s")
    timed_load(None)  # make sure the user cache exists
    imports, load = timed_load(None)
    print(f"cached load (new process):     {load:8.2f} s", end="")
    print(f"  (+ {imports:.2f} s importing torch)")

    from humanscene.body import load_body_model

    body = load_body_model("anny")
    for batch in (1, 64):
        pose = torch.eye(3).repeat(batch, 24, 1, 1)
        shape = torch.rand(batch, 6)
        transl = torch.zeros(batch, 3)

        def forward(pose=pose, shape=shape, transl=transl):
            with torch.no_grad():
                body(pose, shape, transl)

        ms = median_ms(forward, args.repeats)
        print(f"forward, batch {batch:2d}:            {ms:8.1f} ms")

    pose = torch.eye(3).repeat(64, 24, 1, 1).requires_grad_()
    shape = torch.rand(64, 6, requires_grad=True)
    transl = torch.zeros(64, 3, requires_grad=True)

    def forward_backward():
        out = body(pose, shape, transl)
        (out.vertices.sum() + out.joints.sum()).backward()

    ms = median_ms(forward_backward, args.repeats)
    print(f"forward+backward, batch 64:    {ms:8.1f} ms")


if __name__ == "__main__":
    main()
