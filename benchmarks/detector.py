"""The photo detector's time per image: NanoDet-m alone (letterboxed to 416 px;
its TF.js graph op by op in torch and compiled by OpenVINO, where installed,
the calls alternating) and the whole search of ``reconstruct``
without a detections file (NanoDet, then BlazePose in each person's box), on
matplotlib's Grace Hopper photo (512 x 600) and on a 640 x 480 blank frame;
then BlazePose in 2 and 4 boxes around her, one box at a time
(``PoseFinder.in_box``) and in parallel (``PoseFinder.in_boxes``, one graph
per thread).

    python benchmarks/detector.py [--repeats 10]
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import time
from pathlib import Path

import matplotlib
import numpy as np
import torch
from PIL import Image

from humanscene.data.detect import PoseFinder, find_in_photo
from humanscene.data.nanodet import NanoDet


def timed(fn, repeats: int) -> tuple[float, float]:
    """Median and spread (min-max) of ``repeats`` calls after one warm-up, ms."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(1000 * (time.perf_counter() - start))
    return statistics.median(times), max(times) - min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    path = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    photos = {
        "grace_hopper 512x600": np.asarray(Image.open(path).convert("RGB")),
        "blank 640x480": np.zeros((480, 640, 3), np.uint8),
    }
    detectors = {"torch": NanoDet(runtime="torch")}
    if importlib.util.find_spec("openvino"):
        detectors["openvino"] = NanoDet(runtime="openvino")
    with PoseFinder() as finder:
        for name, image in photos.items():
            times: dict[str, list[float]] = {runtime: [] for runtime in detectors}
            found = {runtime: d(image) for runtime, d in detectors.items()}  # warm
            for _ in range(args.repeats):
                for runtime, detector in detectors.items():
                    start = time.perf_counter()
                    detector(image)
                    times[runtime].append(1000 * (time.perf_counter() - start))
            for runtime in detectors:
                print(f"NanoDet, {runtime:8s} {name:22s} "
                      f"{statistics.median(times[runtime]):7.1f} ms  "
                      f"{len(found[runtime])} found")  # fmt: skip
            median, spread = timed(
                lambda image=image: find_in_photo(image, finder=finder), args.repeats
            )
            print(f"find_in_photo  {name:22s} {median:7.1f} ms (spread {spread:.1f})")
        image = photos["grace_hopper 512x600"]
        around = [[40.0, 60, 480, 600], [80, 100, 440, 600], [20, 20, 500, 590],
                  [60, 80, 460, 580]]  # fmt: skip
        for count in (2, 4):
            boxes = [torch.tensor(box) for box in around[:count]]
            alone, _ = timed(
                lambda boxes=boxes: [finder.in_box(image, box) for box in boxes],
                args.repeats,
            )
            together, _ = timed(
                lambda boxes=boxes: finder.in_boxes(image, boxes), args.repeats
            )
            print(f"BlazePose in {count} boxes: one at a time {alone:7.1f} ms, "
                  f"{finder.workers} threads {together:7.1f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
