"""``humanscene reconstruct`` on one photo, a folder of photos or a video.

A frame is reconstructed from its image, its detections (a file, or found
by NanoDet and BlazePose) and the camera when one is given. Over a folder
or a video, the networks load once; each frame's files go to
``OUT/frame_NNNNN/`` and a line to ``OUT/scenes.jsonl`` (the index), written
after the frame's files are complete, so a run that stops resumes where it
stopped. A frame that cannot be read or reconstructed is listed in the index
with its error and the run goes on; a run again tries it again.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from tqdm import tqdm

from humanscene.data.detect import find_in_photo
from humanscene.data.detections import Detections
from humanscene.data.images import read_rgb
from humanscene.errors import InputError
from humanscene.export import export_scene
from humanscene.infer import Reconstructor
from humanscene.scene import Camera, Scene

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg")
INDEX = "scenes.jsonl"


def is_sequence(source: str | os.PathLike) -> bool:
    """Whether ``source`` is a folder of images or a video (not one photo)."""
    path = Path(source)
    return path.is_dir() or path.suffix.lower() in VIDEO_SUFFIXES


def sequence_frames(source: str | os.PathLike) -> tuple[int, Iterator]:
    """The frame count and an iterator of ``(name, image or InputError)``: the
    images of a folder (sorted by name; ``name`` their stem) or the frames of
    a video (``name`` ``frame_NNNNN``), (H, W, 3) uint8 RGB."""
    path = Path(source)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise InputError(f"{path}: no images ({', '.join(IMAGE_SUFFIXES)}) in it")
        return len(files), (_read(f) for f in files)
    return _video(path)


def _read(path: Path):
    try:
        return path.stem, read_rgb(path)
    except InputError as error:
        return path.stem, error


def _video(path: Path) -> tuple[int, Iterator]:
    import cv2  # OpenCV's FFmpeg reads the video

    if not path.is_file():
        raise InputError(f"{path}: no such video file")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise InputError(f"{path}: not a readable video (OpenCV/FFmpeg cannot open it)")
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))

    def frames():
        index = 0
        try:
            while True:
                ok, bgr = capture.read()
                if not ok:
                    return
                yield f"frame_{index:05d}", np.ascontiguousarray(bgr[..., ::-1])
                index += 1
        finally:
            capture.release()

    return count, frames()


def reconstruct_frame(
    reconstructor: Reconstructor,
    image: np.ndarray,
    name: str,
    detections: Detections | str | os.PathLike | None,
    camera: Camera | None,
    intrinsics,
) -> Scene:
    """One frame: its detections (a file or loaded; ``None``: found in the
    image; without people: people found) and the camera (the Reconstructor
    checks its size against the image's)."""
    height, width = image.shape[:2]
    given, found = Detections(), None
    if isinstance(detections, Detections):
        given = detections
    elif detections is not None:
        given = Detections.load(detections, width, height)
    if not given.people:
        seen, found = find_in_photo(
            image, detections is None, reconstructor.pose_finder()
        )
        given.people = seen.people
        if detections is None:
            given.objects = seen.objects
        if not given.people and not given.objects:
            raise InputError(
                f"{name}: no person or furniture found; give boxes in "
                "--detections FILE (see the README)"
            )
    scene = reconstructor(image, given, camera, intrinsics)
    if found is not None:
        scene.meta["detections"] = found
    return scene


def frame_detections(detections: str | None, name: str) -> str | None:
    """The detections of a frame: a folder's ``NAME.json`` (None when it has
    none: found in the image), or the one file for every frame."""
    if detections is None:
        return None
    folder = Path(detections)
    if folder.is_dir():
        path = folder / f"{name}.json"
        return str(path) if path.is_file() else None
    return detections


def done_frames(out: Path) -> dict[int, dict]:
    """The frames the index lists as written (a line cut by a crash and the
    frames that failed are dropped, to be tried again, and the index
    rewritten without them)."""
    index = out / INDEX
    if not index.is_file():
        return {}
    done, kept = {}, []
    for line in index.read_text().splitlines():
        try:
            entry = json.loads(line)
            frame = int(entry["frame"])
        except (ValueError, KeyError, TypeError):
            continue
        if "error" not in entry and (out / entry["folder"] / "scene.json").is_file():
            done[frame] = entry
            kept.append(line)
    index.write_text("".join(f"{line}\n" for line in kept))
    return done


def _append(index: Path, entry: dict) -> None:
    with open(index, "a") as f:
        f.write(json.dumps(entry) + "\n")
        f.flush()
        os.fsync(f.fileno())


def reconstruct_sequence(
    reconstructor: Reconstructor,
    source: str | os.PathLike,
    out: str | os.PathLike,
    detections: str | None = None,
    camera: Camera | None = None,
    intrinsics=None,
    progress: bool | None = None,
) -> dict:
    """Every frame of a folder or video into ``out``; returns counts
    (``frames``, ``written``, ``skipped`` (done before), ``failed``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    done = done_frames(out)
    count, frames = sequence_frames(source)
    bar = tqdm(
        frames, total=count or None, unit="frame",
        disable=not sys.stderr.isatty() if progress is None else not progress,
    )  # fmt: skip
    seen = written = failed = skipped = 0
    for index, (name, image) in enumerate(bar):
        seen += 1
        if index in done:
            skipped += 1
            continue
        folder = f"frame_{index:05d}"
        entry = {"frame": index, "name": name, "folder": folder}
        try:
            if isinstance(image, InputError):
                raise image
            scene = reconstruct_frame(
                reconstructor, image, name, frame_detections(detections, name),
                camera, intrinsics,
            )  # fmt: skip
            export_scene(scene, image, out / folder, reconstructor.body)
        except InputError as error:
            failed += 1
            entry["error"] = str(error)
            bar.write(f"frame {index} ({name}): {error}", file=sys.stderr)
        else:
            written += 1
            entry.update(
                people=len(scene.humans), objects=len(scene.objects),
                consistency=scene.meta.get("consistency", []),
                seconds=scene.meta["seconds"]["total"],
            )  # fmt: skip
        _append(out / INDEX, entry)
    return {"frames": seen, "written": written, "skipped": skipped, "failed": failed}
