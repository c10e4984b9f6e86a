"""Crops on the CPU: torchvision's roi_align against humanscene's separable
resampling (``humanscene.data.crops.resample``, the same samples), on
`humanscene bench`'s frame and on a training batch.

    python benchmarks/crops.py [--repeats N]

Prints, per case, the milliseconds of each (median of N calls, 2 threads)
and the largest difference between their crops.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import timeit

import torch
from torchvision.ops import roi_align

from humanscene.bench import bench_frame
from humanscene.data.crops import image_tensor, resample
from humanscene.models.human_net import person_crop_boxes


def cases():
    """(name, images, boxes, frames, size, sampling ratio)."""
    image, detections, _ = bench_frame(640, 480)
    images = image_tensor(torch.as_tensor(image))[None]
    boxes = torch.stack([o.box2d for o in detections.objects])
    masks = torch.stack([o.mask for o in detections.objects])[:, None].float()
    zeros = torch.zeros(len(boxes), dtype=torch.long)
    person = person_crop_boxes(detections.people[0].box2d[None], 1.1)
    yield "ObjectNet, 8 crops of 128 px", images, boxes, zeros, 128, 0
    yield "ObjectNet, their 8 masks", masks, boxes, torch.arange(len(boxes)), 128, 0
    yield "HumanNet, 8 object crops of 64 px (2 x 2)", images, boxes, zeros, 64, 2
    yield (
        "HumanNet, the person crop of 160 px (2 x 2)",
        images,
        person,
        zeros[:1],
        160,
        2,
    )
    whole = torch.tensor([[0.0, 0, 640, 480]]).repeat(8, 1)
    yield "8 crops of the whole image, 128 px", images, whole, zeros, 128, 0
    generator = torch.Generator().manual_seed(0)
    batch = torch.rand(32, 3, 216, 384, generator=generator)
    corner = torch.rand(256, 2, generator=generator) * torch.tensor([384, 216]) * 0.7
    size = torch.rand(256, 2, generator=generator) * torch.tensor([384, 216]) * 0.3
    frames = torch.randint(0, 32, (256,), generator=generator)
    boxes = torch.cat([corner, corner + size + 10], 1)
    yield "training: 256 crops of 128 px in 32 frames", batch, boxes, frames, 128, 0
    yield "training: 256 crops of 64 px (2 x 2)", batch, boxes, frames, 64, 2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(2)
    print("| crops | roi_align ms | resample ms | largest difference |")
    print("|---|---|---|---|")
    for name, images, boxes, frames, size, sampling in cases():
        rois = torch.cat([frames[:, None].float(), boxes], 1)
        torchvision = functools.partial(
            roi_align, images, rois, size, sampling_ratio=sampling, aligned=True
        )
        separable = functools.partial(resample, images, boxes, frames, size, sampling)
        difference = float((torchvision() - separable()).abs().max())
        before, after = (
            statistics.median(timeit.repeat(f, number=1, repeat=args.repeats)) * 1e3
            for f in (torchvision, separable)
        )
        print(f"| {name} | {before:.1f} | {after:.1f} | {difference:.1e} |")


if __name__ == "__main__":
    main()
