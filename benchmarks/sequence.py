"""A folder of photos end to end, as ``humanscene reconstruct FOLDER`` runs it:
per frame NanoDet and BlazePose (no detections file), the Reconstructor and
the exported files (scene.json, scene.glb, views.png, overlay.png); seconds
per frame, the launch and the networks' loading left out.

    python benchmarks/sequence.py [PHOTO ...] [--copies 4] [--passes 2]

The folder holds ``--copies`` copies of each photo (default matplotlib's
Grace Hopper portrait; the other real photos named in docs/results.md, e.g.
opencv-doc's ``basketball1.png``, where installed). Each pass writes a fresh
output folder; one frame is reconstructed and exported first to warm up.
Prints each pass's seconds per frame and the stages' medians from the index.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import matplotlib

from humanscene.data.images import read_rgb
from humanscene.export import export_scene
from humanscene.infer import Reconstructor
from humanscene.sequence import INDEX, reconstruct_frame, reconstruct_sequence
from humanscene.synth.calibration import calibration_frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("photos", nargs="*", type=Path)
    parser.add_argument("--copies", type=int, default=4)
    parser.add_argument("--passes", type=int, default=2)
    args = parser.parse_args()
    photos = args.photos or [
        Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    ]
    reconstructor = Reconstructor.from_checkpoint(calibration=calibration_frames)
    print(f"{reconstructor.runtime}, {reconstructor.precision}")
    with tempfile.TemporaryDirectory() as work:
        folder = Path(work) / "frames"
        folder.mkdir()
        for copy in range(args.copies):
            for photo in photos:
                shutil.copy(photo, folder / f"{copy:02d}_{photo.name}")
        frames = len(photos) * args.copies
        image = read_rgb(photos[0])
        warm = reconstruct_frame(reconstructor, image, "warm-up", None, None, None)
        export_scene(warm, image, Path(work) / "warm", reconstructor.body)
        for done in range(args.passes):
            out = Path(work) / f"out{done}"
            start = time.perf_counter()
            counts = reconstruct_sequence(reconstructor, folder, out, progress=False)
            seconds = (time.perf_counter() - start) / frames
            lines = (out / INDEX).read_text().splitlines()
            inside = statistics.median(json.loads(line)["seconds"] for line in lines)
            print(
                f"pass {done + 1}: {frames} frames ({counts['written']} written), "
                f"{seconds:.3f} s per frame end to end; the Reconstructor's "
                f"median {inside:.3f} s"
            )


if __name__ == "__main__":
    main()
