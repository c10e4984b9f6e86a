"""Start-up time of the command line and of the inference module.

    python benchmarks/startup.py [--repeats N]

Each figure is the median over N fresh processes: ``humanscene --help``,
``humanscene train`` with a missing argument (argparse's error),
``import humanscene.infer`` (with the modules it loads), and
``Reconstructor.from_checkpoint`` of the shipped networks after that import
(their trunks' IR cached by an earlier launch), then how long the process
takes to end.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

INFER = (
    "import sys, time; t = time.perf_counter(); import humanscene.infer; "
    "print(time.perf_counter() - t, len(sys.modules), "
    "*(m for m in ('lightning', 'torch_geometric', 'humanscene.train', "
    "'humanscene.synth') if m in sys.modules))"
)

LOAD = (
    "import time; from humanscene.infer import Reconstructor; "
    "from humanscene.synth.calibration import calibration_frames; "
    "t = time.perf_counter(); "
    "Reconstructor.from_checkpoint(calibration=calibration_frames); "
    "print(time.perf_counter() - t, time.time(), flush=True)"
)


def seconds(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, capture_output=True, check=False)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    cli = [sys.executable, "-m", "humanscene.cli"]
    for label, command in (
        ("humanscene --help", [*cli, "--help"]),
        ("humanscene train (argument error)", [*cli, "train"]),
        ("python -c pass", [sys.executable, "-c", "pass"]),
    ):
        times = [seconds(command) for _ in range(args.repeats)]
        print(f"{label:36s} median {statistics.median(times):.3f} s")
    runs = [
        subprocess.run(
            [sys.executable, "-c", INFER], capture_output=True, text=True, check=True
        ).stdout.split()
        for _ in range(args.repeats)
    ]
    median = statistics.median(float(r[0]) for r in runs)
    heavy = ", ".join(runs[0][2:]) or "none of lightning, torch_geometric, train, synth"
    print(f"{'import humanscene.infer':36s} median {median:.3f} s, "
          f"{runs[0][1]} modules loaded; loads {heavy}")  # fmt: skip
    subprocess.run([sys.executable, "-c", LOAD], capture_output=True, check=True)
    loads, ends = [], []
    for _ in range(args.repeats):
        out = subprocess.run(
            [sys.executable, "-c", LOAD], capture_output=True, text=True, check=True
        ).stdout.split()
        ends.append(time.time() - float(out[1]))
        loads.append(float(out[0]))
    print(f"{'Reconstructor.from_checkpoint':36s} median "
          f"{statistics.median(loads):.3f} s; the process ends "
          f"{statistics.median(ends):.3f} s after")  # fmt: skip


if __name__ == "__main__":
    main()
