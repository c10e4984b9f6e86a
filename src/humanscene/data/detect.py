"""People in a photo, found with mediapipe's BlazePose (and NanoDet).

mediapipe 0.10.21 is the last release whose wheel ships its pose models (no
download at run time); ``make`` installs it (``requirements-nodeps.txt``).
Its single-person pose model gives 33 landmarks with visibility, the same 33
as metric 3D "world" landmarks (metres, origin between the hips, camera-aligned
axes) and a person mask. :class:`PoseFinder` runs its models compiled by
OpenVINO (:mod:`humanscene.data.blazepose`) or in mediapipe's own graph, on
a whole photo (the
most prominent person) or inside a person's box (:meth:`PoseFinder.in_box`,
on a square crop around it: how each person of a detections file, and each
synthetic person when a dataset is made, gets their keypoints).
:func:`find_in_photo` finds every person and piece of furniture with NanoDet
(:mod:`humanscene.data.nanodet`), each person's box then made BlazePose's.
"""

from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import cv2
import numpy as np
import torch
from torch import Tensor

from humanscene.compiled import check_runtime_name, default_runtime
from humanscene.constants import BLAZEPOSE_LANDMARKS as LANDMARKS
from humanscene.data.blazepose import BlazePose
from humanscene.data.detections import Detection, Detections, clip_box
from humanscene.data.nanodet import SCORE_THRESHOLD, NanoDet, detections_from
from humanscene.errors import InputError
from humanscene.geometry.iou import iou_2d
from humanscene.quiet import native_stderr_silenced

MASK_THRESHOLD = 0.5
BOX_CROP_SCALE = 1.2  # square crop side over the person box's longer side
BOX_CROP_PX = 256  # BlazePose's detector and landmark model read 224-256 px
# the photo is kept this share of the box around it, blacked out beyond
BOX_MARGIN = 0.1
SAME_PERSON_IOU = 0.7  # found people whose boxes overlap more are one
INSTALL = (
    "pip install --no-deps mediapipe==0.10.21 (requirements-nodeps.txt; `make "
    "install` does it), with protobuf 6.33 and absl-py, attrs, flatbuffers"
)


@dataclass
class PoseEstimate:
    """BlazePose's view of one person.

    Attributes:
        keypoints: (33, 3) image pixels ``x, y`` and visibility in [0, 1];
            landmarks outside the photo are placed too, with low visibility.
        world: (33, 3) metric landmarks (metres, origin between the hips).
        mask: (H, W) bool person mask, or None.
    """

    keypoints: Tensor
    world: Tensor
    mask: Tensor | None

    def box(self, width: int, height: int) -> Tensor | None:
        """The box (4,) of the mask and of every landmark: a person cut off by
        the frame gets a box of their whole body (it may reach past the image,
        as CLIFF's boxes do); None when it lies outside the photo."""
        boxes = [
            torch.cat([self.keypoints[:, :2].amin(0), self.keypoints[:, :2].amax(0)])
        ]
        if self.mask is not None and self.mask.any():
            ys, xs = torch.nonzero(self.mask, as_tuple=True)
            boxes.append(torch.stack([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]))
        boxes = torch.stack(boxes).float()
        box = torch.cat([boxes[:, :2].amin(0), boxes[:, 2:].amax(0)])
        inside = box[2] > 0 and box[3] > 0 and box[0] < width and box[1] < height
        return box if inside and (box[2:] > box[:2]).all() else None


def box_crop(image: np.ndarray, box: Tensor) -> tuple[np.ndarray, np.ndarray]:
    """The square crop (``BOX_CROP_PX`` a side) BlazePose reads for a person's
    ``box`` (4,), and its 2 x 3 warp from the photo's pixels: the square is
    ``BOX_CROP_SCALE`` x the box's longer side, black beyond the box grown by
    ``BOX_MARGIN`` (and beyond the photo), so a neighbour in the crop is not
    taken for the person (BlazePose follows the most prominent)."""
    height, width = image.shape[:2]
    x0, y0, x1, y1 = (float(v) for v in box)
    grow_x, grow_y = BOX_MARGIN * (x1 - x0), BOX_MARGIN * (y1 - y0)
    kept = np.zeros_like(image)
    left_px, right_px = max(int(x0 - grow_x), 0), min(int(np.ceil(x1 + grow_x)), width)
    top_px, bottom_px = max(int(y0 - grow_y), 0), min(int(np.ceil(y1 + grow_y)), height)
    kept[top_px:bottom_px, left_px:right_px] = image[top_px:bottom_px, left_px:right_px]
    side = max(x1 - x0, y1 - y0, 1.0) * BOX_CROP_SCALE
    left, top = (x0 + x1 - side) / 2, (y0 + y1 - side) / 2
    scale = BOX_CROP_PX / side
    # pixel centres: crop pixel c samples image point left + (c + 0.5) / scale
    warp = np.array([[scale, 0, -left * scale], [0, scale, -top * scale]])
    crop = cv2.warpAffine(
        kept, warp, (BOX_CROP_PX, BOX_CROP_PX),
        flags=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0),
    )  # fmt: skip
    return crop, warp


class _MediapipeGraph:
    """mediapipe's static-image Pose graph, called as :class:`BlazePose` is:
    ``(keypoints, world, mask)`` of an image, or None."""

    def __init__(self, complexity: int) -> None:
        os.environ.setdefault("GLOG_minloglevel", "2")
        with native_stderr_silenced():
            try:
                from mediapipe.python.solutions.pose import Pose
            except ImportError:
                raise InputError(f"finding people needs mediapipe: {INSTALL}") from None
            self._pose = Pose(
                static_image_mode=True,
                model_complexity=complexity,
                enable_segmentation=True,
            )
            # its graph opens its models on threads of its own, which log as
            # they do: one blank image waits for them here, silenced
            self._pose.process(np.zeros((64, 64, 3), np.uint8))

    def __call__(self, image: np.ndarray):
        with native_stderr_silenced():  # its first calls log from threads
            result = self._pose.process(image)
        if result.pose_landmarks is None:
            return None
        height, width = image.shape[:2]
        keypoints = np.array(
            [
                [p.x * width, p.y * height, p.visibility]
                for p in result.pose_landmarks.landmark
            ],
            np.float32,
        )
        world = np.array(
            [[p.x, p.y, p.z] for p in result.pose_world_landmarks.landmark],
            np.float32,
        )
        return keypoints, world, result.segmentation_mask

    def close(self) -> None:
        self._pose.close()


def usable_cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class PoseFinder:
    """BlazePose, loaded once: its models compiled by OpenVINO with mediapipe's
    pose graph in numpy (:mod:`humanscene.data.blazepose`), or mediapipe's own
    graph, which takes about twice the time (docs/results.md).

    Args:
        complexity: 0 (lite), 1 (full, in the wheel) or 2 (heavy); lite and
            heavy need their model files copied into mediapipe (see README).
        workers: how many boxes :meth:`in_boxes` reads at once, each in its own
            thread with its own requests or graph (both release the GIL and
            take one image at a time); None: one for the compiled models
            (whose calls use every core already), else one per usable CPU,
            at most ``MAX_WORKERS``.
        runtime: ``"openvino"`` for the compiled models, ``"torch"`` for
            mediapipe's graph (which needs no OpenVINO); None: the default
            (:func:`~humanscene.compiled.default_runtime`).
    """

    MAX_WORKERS = 4

    def __init__(
        self,
        complexity: int = 1,
        workers: int | None = None,
        runtime: str | None = None,
    ) -> None:
        self.runtime = check_runtime_name(runtime) if runtime else default_runtime()
        compiled = self.runtime == "openvino"
        if compiled:
            try:
                self._graph = BlazePose(complexity, torch.get_num_threads())
            except ImportError:
                raise InputError(f"finding people needs mediapipe: {INSTALL}") from None
        else:
            self._graph = _MediapipeGraph(complexity)
        self.complexity = complexity
        # OpenVINO's requests already use every core: one box at a time
        self.workers = workers or (
            1 if compiled else min(usable_cpus(), self.MAX_WORKERS)
        )
        self._helpers: list[PoseFinder] = []  # the other threads' finders
        self._threads: ThreadPoolExecutor | None = None

    def close(self) -> None:
        if self._threads is not None:
            self._threads.shutdown()
            self._threads = None
        for helper in self._helpers:
            helper.close()
        self._helpers = []
        self._graph.close()

    def __enter__(self) -> PoseFinder:
        return self

    def __exit__(self, *_) -> None:
        self.close()

    def __call__(self, image: np.ndarray) -> PoseEstimate | None:
        """The most prominent person in an (H, W, 3) uint8 RGB image, or None."""
        found = self._graph(np.ascontiguousarray(image))
        if found is None:
            return None
        keypoints, world, mask = found
        return PoseEstimate(
            torch.from_numpy(keypoints),
            torch.from_numpy(world),
            None if mask is None else torch.from_numpy(mask > MASK_THRESHOLD),
        )

    def in_box(self, image: np.ndarray, box: Tensor) -> PoseEstimate | None:
        """BlazePose on :func:`box_crop`'s square around ``box`` (4,), its
        keypoints and mask taken back into the photo's pixels. Where it finds
        nobody there and the box reaches past the photo (a whole-body box of
        someone the frame cuts off, which leaves them small in a crop mostly
        black), it reads the box's part inside the photo."""
        height, width = image.shape[:2]
        box = box.float()
        found = self._in_square(image, box)
        inside = clip_box(box, width, height)
        cut = not torch.equal(inside, box)
        if found is None and cut and (inside[2:] - inside[:2] >= 1).all():
            found = self._in_square(image, inside)
        return found

    def _in_square(self, image: np.ndarray, box: Tensor) -> PoseEstimate | None:
        height, width = image.shape[:2]
        crop, warp = box_crop(image, box)
        found = self(crop)
        if found is None:
            return None
        keypoints = found.keypoints.clone()
        shift = torch.from_numpy(warp[:, 2]).float()
        keypoints[:, :2] = (keypoints[:, :2] - shift) / float(warp[0, 0])
        mask = None
        if found.mask is not None:
            back = cv2.warpAffine(
                found.mask.numpy().astype(np.uint8), warp, (width, height),
                flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_CONSTANT, borderValue=0,
            )  # fmt: skip
            mask = torch.from_numpy(back > 0)
        return PoseEstimate(keypoints.float(), found.world.float(), mask)

    def in_boxes(self, image: np.ndarray, boxes) -> list[PoseEstimate | None]:
        """:meth:`in_box` for each of ``boxes`` (4,), up to ``workers`` at a
        time, each thread with its own finder (the same results: a finder
        keeps nothing from one image to the next)."""
        boxes = list(boxes)
        count = min(len(boxes), self.workers)
        if count <= 1:
            return [self.in_box(image, box) for box in boxes]
        while len(self._helpers) < count - 1:
            self._helpers.append(
                PoseFinder(self.complexity, workers=1, runtime=self.runtime)
            )
        if self._threads is None:  # its threads start as they are needed
            self._threads = ThreadPoolExecutor(self.workers, "blazepose")
        finders = [self, *self._helpers[: count - 1]]

        def share(k: int) -> list[PoseEstimate | None]:  # every count-th box
            return [finders[k].in_box(image, box) for box in boxes[k::count]]

        shares = list(self._threads.map(share, range(count)))
        found: list[PoseEstimate | None] = [None] * len(boxes)
        for k, estimates in enumerate(shares):
            found[k::count] = estimates
        return found


def estimate_tensors(
    estimates: list[PoseEstimate | None], height: int, width: int
) -> dict:
    """Estimates of P people as the tensors HumanNet takes: ``keypoints`` and
    ``world`` (P, 33, 3), ``masks`` (P, H, W) bool; zeros for a person
    BlazePose found nothing in (and for a missing mask)."""
    count = len(estimates)
    keypoints = torch.zeros(count, LANDMARKS, 3)
    world = torch.zeros(count, LANDMARKS, 3)
    masks = torch.zeros(count, height, width, dtype=torch.bool)
    for p, found in enumerate(estimates):
        if found is not None:
            keypoints[p], world[p] = found.keypoints, found.world
            if found.mask is not None:
                masks[p] = found.mask
    return {"keypoints": keypoints, "world": world, "masks": masks}


def detection_from_pose(
    found: PoseEstimate, width: int, height: int
) -> Detection | None:
    """A person detection from BlazePose's estimate (box:
    :meth:`PoseEstimate.box`)."""
    box = found.box(width, height)
    if box is None:
        return None
    return Detection("person", box, found.mask, found.keypoints)


def detect_person(
    image: np.ndarray, finder: PoseFinder | None = None
) -> Detection | None:
    """The most prominent person in an (H, W, 3) uint8 RGB image, with its box,
    mask and 33 keypoints (pixels, visibility), or None when there is nobody."""
    if finder is None:
        with PoseFinder() as own:
            return detect_person(image, own)
    found = finder(image)
    height, width = image.shape[:2]
    return None if found is None else detection_from_pose(found, width, height)


@functools.cache
def _nanodet(runtime: str | None) -> NanoDet:
    """NanoDet on ``runtime`` (None: the default), its graph read once per
    process."""
    return NanoDet(runtime=runtime)


def find_in_photo(
    image: np.ndarray,
    furniture: bool = True,
    finder: PoseFinder | None = None,
    runtime: str | None = None,
) -> tuple[Detections, str]:
    """Every person (and, with ``furniture``, every chair, sofa, table and bed)
    in an (H, W, 3) uint8 RGB photo, and a line saying what was found.

    NanoDet gives the boxes; BlazePose, run in each person's box, gives the
    person's box of the whole body (as synthetic people's boxes are) and their
    keypoints; a person it finds nothing in keeps NanoDet's box. People whose
    boxes then overlap by IoU > ``SAME_PERSON_IOU`` are one. When NanoDet finds
    nobody, BlazePose's most prominent person is taken. NanoDet runs on
    ``runtime`` (:class:`~humanscene.data.nanodet.NanoDet`).
    """
    if finder is None:
        with PoseFinder(runtime=runtime) as own:
            return find_in_photo(image, furniture, own, runtime)
    height, width = image.shape[:2]
    found = detections_from(_nanodet(runtime)(image), width, height)
    people: list[Detection] = []
    estimates = finder.in_boxes(image, [person.box2d for person in found.people])
    for person, estimate in zip(found.people, estimates, strict=True):
        refined = (
            None if estimate is None else detection_from_pose(estimate, width, height)
        )
        person = person if refined is None else replace(refined, score=person.score)
        if all(iou_2d(person.box2d, p.box2d) <= SAME_PERSON_IOU for p in people):
            people.append(person)
    how = f"NanoDet (score > {SCORE_THRESHOLD})"
    if not people:
        alone = detect_person(image, finder)
        people = [] if alone is None else [alone]
        how = "BlazePose (NanoDet found nobody)"
    objects = found.objects if furniture else []
    summary = f"{len(people)} {'person' if len(people) == 1 else 'people'}"
    if furniture:
        summary += f", {len(objects)} furniture"
    return Detections(objects, people), f"found by {how}: {summary}"
