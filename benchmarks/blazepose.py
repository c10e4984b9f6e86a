"""BlazePose compiled by OpenVINO against mediapipe's own graph, on photos:
how often the two find a person in the same crops, how far apart their
keypoints and masks are, beside how far mediapipe's own move when one pixel
in ten of the crop is one level brighter, and the time of a call.

    python benchmarks/blazepose.py [PHOTO ...] [--repeats 5]

The crops (matplotlib's Grace Hopper photo where none is given): each photo
whole and, for each person NanoDet finds in it, :func:`box_crop`'s square
at NanoDet's box, at the box grown and shrunk by a tenth and at the box moved
by a twentieth of its size each way (what the photo search and the
Reconstructor give BlazePose). Keypoint distances are over the landmarks
mediapipe sees (visibility > 0.5), in pixels of the 256 px crop (of the photo
for a whole photo), the median of the crops' means.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import matplotlib
import numpy as np
import torch
from PIL import Image

from humanscene.data.detect import PoseFinder, box_crop
from humanscene.data.nanodet import NanoDet, detections_from

BRIGHTER = "mediapipe, a pixel in ten brighter"
CHANGES = [(1.0, 0, 0), (1.1, 0, 0), (0.9, 0, 0), (1.0, 0.05, 0), (1.0, -0.05, 0),
           (1.0, 0, 0.05), (1.0, 0, -0.05)]  # fmt: skip


def crops_of(image: np.ndarray, detector: NanoDet) -> list[np.ndarray]:
    height, width = image.shape[:2]
    crops = [image]
    for person in detections_from(detector(image), width, height).people:
        x0, y0, x1, y1 = person.box2d.tolist()
        size = np.array([x1 - x0, y1 - y0])
        centre = np.array([x0 + x1, y0 + y1]) / 2
        for grow, right, down in CHANGES:
            moved = centre + size * [right, down]
            box = torch.tensor([*(moved - size * grow / 2), *(moved + size * grow / 2)])
            crops.append(box_crop(image, box)[0])
    return crops


def apart(ours, theirs) -> tuple[float, float]:
    """Mean keypoint distance over the landmarks ``theirs`` sees, mask IoU."""
    seen = theirs.keypoints[:, 2] > 0.5
    if not seen.any():
        seen[:] = True
    distance = (ours.keypoints[seen, :2] - theirs.keypoints[seen, :2]).norm(dim=1)
    union = (ours.mask | theirs.mask).sum()
    overlap = float((ours.mask & theirs.mask).sum() / union) if union else 1.0
    return float(distance.mean()), overlap


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("photos", nargs="*", type=Path)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    paths = args.photos or [
        Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    ]
    detector = NanoDet()
    crops = [
        crop
        for path in paths
        for crop in crops_of(np.asarray(Image.open(path).convert("RGB")), detector)
    ]
    rng = np.random.default_rng(0)
    brighter = [  # one level more in one pixel value of ten
        np.minimum(c.astype(np.int16) + (rng.random(c.shape) < 0.1), 255).astype(
            np.uint8
        )
        for c in crops
    ]
    with PoseFinder(runtime="torch") as graph, PoseFinder(runtime="openvino") as ours:
        rows = {"OpenVINO": [], BRIGHTER: []}
        agree = {name: 0 for name in rows}
        found = 0
        times = {"mediapipe": [], "OpenVINO": []}
        for crop, bright in zip(crops, brighter, strict=True):
            theirs = graph(crop)
            found += theirs is not None
            others = {"OpenVINO": ours(crop), BRIGHTER: graph(bright)}
            for name, other in others.items():
                agree[name] += (other is None) == (theirs is None)
                if other is not None and theirs is not None:
                    rows[name].append(apart(other, theirs))
            for _ in range(args.repeats):
                for name, finder in (("mediapipe", graph), ("OpenVINO", ours)):
                    start = time.perf_counter()
                    finder(crop)
                    times[name].append(1000 * (time.perf_counter() - start))
    print(f"{len(crops)} crops of {len(paths)} photos, mediapipe finds a person "
          f"in {found}")  # fmt: skip
    print("| against mediapipe's graph | same found or not | keypoints apart, px "
          "| mask IoU |\n|---|---|---|---|")  # fmt: skip
    for name, pairs in rows.items():
        distances, overlaps = zip(*pairs, strict=True) if pairs else ((), ())
        print(f"| {name} | {agree[name]} of {len(crops)} | "
              f"{statistics.median(distances):.2f} "
              f"(worst {max(distances):.2f}) | {statistics.median(overlaps):.3f} "
              f"(worst {min(overlaps):.3f}) |")  # fmt: skip
    for name, values in times.items():
        print(f"{name}: {statistics.median(values):.1f} ms a call (median)")


if __name__ == "__main__":
    main()
