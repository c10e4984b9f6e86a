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

import contextlib
import json
import os
import queue
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from humanscene.data.detect import PoseFinder, find_in_photo
from humanscene.data.detections import Detections
from humanscene.data.images import read_rgb
from humanscene.errors import InputError
from humanscene.export import export_scene
from humanscene.infer import Reconstructor
from humanscene.render import release_gl_context, scene_meshes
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
    given, found = detect_frame(
        image, name, detections, reconstructor.pose_finder(), reconstructor.runtime
    )
    return reconstructed(reconstructor, image, given, found, camera, intrinsics)


def detect_frame(
    image: np.ndarray,
    name: str,
    detections: Detections | str | os.PathLike | None,
    finder,
    runtime: str | None,
) -> tuple[Detections, str | None]:
    """A frame's detections (see :func:`reconstruct_frame`) and, where some
    were found in the image, the line saying what (NanoDet on ``runtime``,
    BlazePose by ``finder``)."""
    height, width = image.shape[:2]
    given, found = Detections(), None
    if isinstance(detections, Detections):
        given = detections
    elif detections is not None:
        given = Detections.load(detections, width, height)
    if not given.people:
        seen, found = find_in_photo(image, detections is None, finder, runtime)
        given.people = seen.people
        if detections is None:
            given.objects = seen.objects
        if not given.people and not given.objects:
            raise InputError(
                f"{name}: no person or furniture found; give boxes in "
                "--detections FILE (see the README)"
            )
    return given, found


def reconstructed(
    reconstructor: Reconstructor,
    image: np.ndarray,
    given: Detections,
    found: str | None,
    camera: Camera | None,
    intrinsics,
) -> Scene:
    """The frame's scene from its detections (``found``: what was found in
    the image, kept in its ``meta``)."""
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


class _Exporter:
    """Writes each frame's files (:func:`export_scene`: drawing, PNG and glTF
    encoding) and then its index line, in the frames' order, on a thread of
    its own while the next frame is reconstructed; at most one frame waits.
    It draws with its own OpenGL context; the meshes are made by the caller
    (the body model stays in one thread). An error other than a frame's
    InputError stops it and is raised in the caller's next call."""

    def __init__(self, out: Path, bar) -> None:
        self.out, self.bar = out, bar
        self.jobs: queue.Queue = queue.Queue(maxsize=1)
        self.written = self.failed = 0
        self.failure: BaseException | None = None  # it writes nothing after
        self.raised = False
        self.thread = threading.Thread(target=self._run, name="export", daemon=True)
        self.thread.start()

    def put(self, entry: dict, scene=None, image=None, meshes=None) -> None:
        """A frame's index entry, with its scene to export (none: its entry,
        an error, is written as it is)."""
        self._raise()
        self.jobs.put((entry, scene, image, meshes))

    def close(self, abandon: bool = False) -> None:
        """Wait for the frames given (``abandon``: only the one being written;
        the waiting one is left to the next run), then raise its error if
        one stopped it."""
        if abandon:
            with contextlib.suppress(queue.Empty):
                self.jobs.get_nowait()
        self.jobs.put(None)
        self.thread.join()
        self._raise()

    def _raise(self) -> None:
        if self.failure is not None and not self.raised:
            self.raised = True
            raise self.failure

    def _run(self) -> None:
        try:
            while (job := self.jobs.get()) is not None:
                if self.failure is None:
                    self._write(*job)
        finally:
            release_gl_context()

    def _write(self, entry: dict, scene, image, meshes) -> None:
        try:
            if scene is not None:
                try:
                    export_scene(
                        scene, image, self.out / entry["folder"], meshes=meshes
                    )
                except InputError as error:
                    entry = {k: entry[k] for k in ("frame", "name", "folder")}
                    entry["error"] = str(error)
                    self.bar.write(
                        f"frame {entry['frame']} ({entry['name']}): {error}",
                        file=sys.stderr,
                    )
            self.failed += "error" in entry
            self.written += "error" not in entry
            _append(self.out / INDEX, entry)
        except BaseException as error:  # a full disk: the caller raises it
            self.failure = error


class _DetectingAhead:
    """Each frame's detections (:func:`detect_frame`) found on a thread of its
    own, a frame ahead of the Reconstructor, with a BlazePose of its own
    (NanoDet's compiled graph and BlazePose release the GIL: they run beside
    the networks). A frame's InputError is its result."""

    def __init__(self, detections: str | None, runtime: str) -> None:
        self.detections, self.runtime = detections, runtime
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="detect")
        self.finder: PoseFinder | None = None
        self.tried = False

    def frames(self, frames, done: dict) -> Iterator[tuple]:
        """``(index, name, image, (detections, found) or InputError)`` of
        each frame of ``frames``, the last None for those ``done``."""
        pending = None
        for index, (name, image) in enumerate(frames):
            work = (
                None if index in done else self.pool.submit(self._detect, name, image)
            )
            if pending is not None:
                yield self._result(*pending)
            pending = (index, name, image, work)
        if pending is not None:
            yield self._result(*pending)

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)
        if self.finder is not None:
            self.finder.close()

    @staticmethod
    def _result(index, name, image, work):
        return index, name, image, None if work is None else work.result()

    def _detect(self, name: str, image):
        if isinstance(image, InputError):
            return image
        if not self.tried:  # mediapipe missing: find_in_photo says so per frame
            self.tried = True
            with contextlib.suppress(InputError):
                self.finder = PoseFinder(runtime=self.runtime)
        try:
            return detect_frame(
                image, name, frame_detections(self.detections, name), self.finder,
                self.runtime,
            )  # fmt: skip
        except InputError as error:
            return error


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
    (``frames``, ``written``, ``skipped`` (done before), ``failed``). A
    frame's detections are found (:class:`_DetectingAhead`) and its files
    written (:class:`_Exporter`) while the one before, and the one after, is
    reconstructed."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    done = done_frames(out)
    count, frames = sequence_frames(source)
    bar = tqdm(
        frames, total=count or None, unit="frame",
        disable=not sys.stderr.isatty() if progress is None else not progress,
    )  # fmt: skip
    seen = skipped = 0
    detector = _DetectingAhead(detections, reconstructor.runtime)
    exporter = _Exporter(out, bar)
    try:
        for index, name, image, detected in detector.frames(bar, done):
            seen += 1
            if detected is None:
                skipped += 1
                continue
            entry = {"frame": index, "name": name, "folder": f"frame_{index:05d}"}
            try:
                if isinstance(detected, InputError):
                    raise detected
                scene = reconstructed(
                    reconstructor, image, *detected, camera, intrinsics
                )
            except InputError as error:
                entry["error"] = str(error)
                bar.write(f"frame {index} ({name}): {error}", file=sys.stderr)
                exporter.put(entry)
                continue
            entry.update(
                people=len(scene.humans), objects=len(scene.objects),
                consistency=scene.meta.get("consistency", []),
                seconds=scene.meta["seconds"]["total"],
            )  # fmt: skip
            meshes = scene_meshes(scene, reconstructor.body)
            exporter.put(entry, scene, image, meshes)
    except BaseException:
        detector.close()
        exporter.close(abandon=True)
        raise
    detector.close()
    exporter.close()
    return {
        "frames": seen, "written": exporter.written, "skipped": skipped,
        "failed": exporter.failed,
    }  # fmt: skip
