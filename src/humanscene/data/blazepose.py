"""BlazePose's pose graph with its two models compiled by OpenVINO.

mediapipe 0.10.21's wheel ships BlazePose's models as TFLite files; its Python
solution runs them in mediapipe's graph, one image at a time. OpenVINO reads
TFLite files, and here runs the same two models in about half the graph's
time (docs/results.md). :class:`BlazePose` takes the steps of
mediapipe's static-image pose graph (``pose_landmark_cpu`` with segmentation,
no smoothing) in numpy and OpenCV:

1. the image letterboxed to 224 x 224 in [-1, 1] (zero border) for the
   detector; its 2,254 SSD anchors' scores through a sigmoid and kept from
   ``MIN_DETECTION``; the best one's overlapping detections (IoU >
   ``NMS_IOU``) averaged by score (weighted non-maximum suppression: the graph
   uses its first detection alone);
2. the region of interest from that detection's first two keypoints (the
   hips' centre, and a point giving the body's size and rotation): a square of
   twice their distance, turned so the body stands upright, grown
   ``ROI_SCALE`` times;
3. that square resampled to 256 x 256 in [0, 1] (edges replicated) for the
   landmark model; a presence score under ``MIN_PRESENCE`` means nobody;
4. 39 landmarks (33 and 6 auxiliary ones) in the crop, their visibility
   through a sigmoid, each moved to the heatmap's weighted mean over the
   7 x 7 cells around it where the heatmap is confident there, then turned
   back into the image; the world landmarks turned by the region's rotation;
   the segmentation through a sigmoid, warped back into the image.

Both crops are OpenCV's ``warpPerspective`` of the region's corners, as
mediapipe's CPU converter takes them. Its bundled OpenCV rounds some pixels
differently, and BlazePose is sensitive to that: on real photos the results
differ from mediapipe's graph about as much as the graph's own differ when
one pixel in ten of its input is one level brighter (docs/results.md).
"""

from __future__ import annotations

import functools
import importlib.util
import math
from pathlib import Path

import cv2
import numpy as np

from humanscene.compiled import compiled_for_cpu
from humanscene.errors import InputError

DETECTOR = "pose_detection/pose_detection.tflite"
LANDMARK_MODELS = {
    0: "pose_landmark/pose_landmark_lite.tflite",
    1: "pose_landmark/pose_landmark_full.tflite",
    2: "pose_landmark/pose_landmark_heavy.tflite",
}
DETECTOR_PX = 224
LANDMARK_PX = 256
MIN_DETECTION = 0.5  # mediapipe's min_detection_confidence, its default
MIN_PRESENCE = 0.5  # min_tracking_confidence, which also gates static images
NMS_IOU = 0.3
ROI_SCALE = 1.25
HEATMAP_KERNEL = 7
MIN_REFINE = 0.5  # the heatmap's least confidence that moves a landmark
LANDMARKS = 33  # of the model's 39; the other 6 only track a video's region
STRIDES = (8, 16, 32, 32, 32)  # the detector's SSD layers


def models_folder() -> Path:
    """mediapipe's ``modules`` folder (found without importing mediapipe)."""
    spec = importlib.util.find_spec("mediapipe")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("mediapipe")
    return Path(next(iter(spec.submodule_search_locations))) / "modules"


def model_path(name: str) -> Path:
    path = models_folder() / name
    if not path.is_file():
        raise InputError(
            f"BlazePose's model {path} is missing: mediapipe 0.10.21's wheel "
            "ships pose_landmark_full.tflite; copy the lite or heavy model "
            "there to use complexity 0 or 2"
        )
    return path


@functools.cache
def _compiled(path: str, threads: int):
    """One compiled model per file and thread count for the process (each
    :class:`BlazePose` makes its own requests from it)."""
    config = {
        "INFERENCE_PRECISION_HINT": "f32",
        "INFERENCE_NUM_THREADS": threads,
        "PERFORMANCE_HINT": "LATENCY",
    }
    return compiled_for_cpu(path, config)


@functools.cache
def ssd_anchors() -> np.ndarray:
    """The detector's (2254, 2) anchor centres in [0, 1], as mediapipe's
    ``SsdAnchorsCalculator`` makes them for its options (fixed anchor size,
    two anchors per cell per layer, layers of one stride sharing cells)."""
    centres, layer = [], 0
    while layer < len(STRIDES):
        same = 1  # the layers of this stride that follow it
        while layer + same < len(STRIDES) and STRIDES[layer + same] == STRIDES[layer]:
            same += 1
        cells = math.ceil(DETECTOR_PX / STRIDES[layer])
        ys, xs = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
        grid = (np.stack([xs, ys], -1).reshape(-1, 1, 2) + 0.5) / cells
        centres.append(np.repeat(grid, 2 * same, axis=1).reshape(-1, 2))
        layer += same
    return np.concatenate(centres).astype(np.float32)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """The logistic function of ``x`` clipped to +-100, as mediapipe clips
    scores (in float64, where exp(100) is finite)."""
    return 1.0 / (1.0 + np.exp(-np.clip(np.asarray(x, np.float64), -100.0, 100.0)))


def _rotated_crop(
    image: np.ndarray,
    centre: tuple[float, float],
    sides: tuple[float, float],
    rotation: float,
    size: int,
    border: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The rotated rectangle resampled to ``size`` x ``size`` (uint8) and the
    3 x 3 transform from the image's pixels to the crop's."""
    degrees = math.degrees(rotation)
    corners = cv2.boxPoints((centre, sides, degrees)).astype(np.float32)
    target = np.float32([[0, size], [0, 0], [size, 0], [size, size]])
    warp = cv2.getPerspectiveTransform(corners, target)
    crop = cv2.warpPerspective(
        image, warp, (size, size), flags=cv2.INTER_LINEAR,
        borderMode=border, borderValue=0,
    )  # fmt: skip
    return crop, warp


class BlazePose:
    """BlazePose's detector and landmark model on OpenVINO (float32), with
    mediapipe's static-image graph around them (see the module doc).

    Args:
        complexity: 1 (the full landmark model, in the wheel), 0 or 2 (lite,
            heavy: their files copied into mediapipe's ``modules``).
        threads: OpenVINO's threads per call.
    """

    def __init__(self, complexity: int = 1, threads: int = 2) -> None:
        if complexity not in LANDMARK_MODELS:
            raise InputError(f"BlazePose's complexity is 0, 1 or 2; got {complexity}")
        detector = _compiled(str(model_path(DETECTOR)), threads)
        landmarks = _compiled(str(model_path(LANDMARK_MODELS[complexity])), threads)
        self._detector = detector.create_infer_request()
        self._landmarks = landmarks.create_infer_request()

    def close(self) -> None:
        """Nothing to free: the compiled models are the process's."""

    def __call__(self, image: np.ndarray):
        """The most prominent person in an (H, W, 3) uint8 RGB image:
        ``(keypoints, world, mask)``, (33, 3) pixels and visibility, (33, 3)
        metres from the hips' centre, (H, W) float in [0, 1]; or None."""
        keypoints = self.detect(image)
        if keypoints is None:
            return None
        return self.landmarks(image, *self.region(keypoints))

    def detect(self, image: np.ndarray) -> np.ndarray | None:
        """The first detection's four keypoints (4, 2) in pixels (hips' centre,
        full-body scale point, shoulders' centre, upper-body scale point), or
        None where nobody scores ``MIN_DETECTION``."""
        height, width = image.shape[:2]
        side = max(width, height)  # letterboxed to a square
        crop, _ = _rotated_crop(
            image, (width / 2, height / 2), (side, side), 0.0, DETECTOR_PX,
            cv2.BORDER_CONSTANT,
        )  # fmt: skip
        tensor = crop.astype(np.float32) * np.float32(2 / 255) - np.float32(1)
        self._detector.infer([tensor[None]])
        raw = self._detector.get_output_tensor(0).data[0]  # (2254, 12)
        scores = _sigmoid(self._detector.get_output_tensor(1).data[0, :, 0])
        kept = np.flatnonzero(scores >= MIN_DETECTION)
        if len(kept) == 0:
            return None
        raw, scores, anchors = raw[kept], scores[kept], ssd_anchors()[kept]
        centres = raw[:, :2] / DETECTOR_PX + anchors
        halves = raw[:, 2:4] / DETECTOR_PX / 2
        boxes = np.concatenate([centres - halves, centres + halves], 1)
        points = raw[:, 4:12].reshape(-1, 4, 2) / DETECTOR_PX + anchors[:, None]
        best = int(np.argmax(scores))
        low = np.maximum(boxes[:, :2], boxes[best, :2])
        high = np.minimum(boxes[:, 2:], boxes[best, 2:])
        inter = np.prod(np.clip(high - low, 0, None), 1)
        areas = np.prod(boxes[:, 2:] - boxes[:, :2], 1)
        near = inter / (areas + areas[best] - inter) > NMS_IOU
        weights = scores[near][:, None, None]
        points = (points[near] * weights).sum(0) / weights.sum()
        # the letterbox off: square pixels back to the image's
        pad = (np.array([side - width, side - height]) / 2) / side
        return (points - pad) / (1 - 2 * pad) * [width, height]

    @staticmethod
    def region(keypoints: np.ndarray) -> tuple[tuple[float, float], float, float]:
        """The landmark model's square (its centre in pixels, its side and
        its rotation in radians) from the detection's keypoints."""
        (x0, y0), (x1, y1) = keypoints[0], keypoints[1]
        side = 2 * math.hypot(x1 - x0, y1 - y0) * ROI_SCALE
        rotation = math.pi / 2 - math.atan2(-(y1 - y0), x1 - x0)
        rotation -= 2 * math.pi * math.floor((rotation + math.pi) / (2 * math.pi))
        return (float(x0), float(y0)), side, rotation

    def landmarks(
        self,
        image: np.ndarray,
        centre: tuple[float, float],
        side: float,
        rotation: float,
    ):
        """:meth:`__call__`'s result for the person in the given square."""
        height, width = image.shape[:2]
        crop, warp = _rotated_crop(
            image, centre, (side, side), rotation, LANDMARK_PX, cv2.BORDER_REPLICATE
        )
        request = self._landmarks
        request.infer([crop[None].astype(np.float32) * np.float32(1 / 255)])
        presence = float(request.get_output_tensor(1).data.reshape(-1)[0])
        if presence < MIN_PRESENCE:
            return None
        raw = request.get_output_tensor(0).data.reshape(-1, 5)
        points = refined(raw[:, :2] / LANDMARK_PX, request.get_output_tensor(3).data[0])
        cos, sin = math.cos(rotation), math.sin(rotation)
        turn = np.array([[cos, -sin], [sin, cos]])
        pixels = (points - 0.5) @ turn.T * side + centre
        keypoints = np.concatenate([pixels, _sigmoid(raw[:, 3:4])], 1)[:LANDMARKS]
        world = request.get_output_tensor(4).data.reshape(-1, 3)[:LANDMARKS].copy()
        world[:, :2] = world[:, :2] @ turn.T
        segmentation = _sigmoid(request.get_output_tensor(2).data[0, :, :, 0])
        mask = cv2.warpPerspective(
            segmentation.astype(np.float32), warp, (width, height),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT, borderValue=0,
        )  # fmt: skip
        return keypoints.astype(np.float32), world.astype(np.float32), mask


def refined(points: np.ndarray, heatmap: np.ndarray) -> np.ndarray:
    """Landmarks (K, 2) in [0, 1] of the crop, each moved to the heatmap's
    mean cell over the ``HEATMAP_KERNEL`` square around it (weighted by the
    sigmoid of its (S, S, K) values, the square cut at the map's edges) where
    the square's most confident cell reaches ``MIN_REFINE``; a landmark off
    the map stays (mediapipe's ``RefineLandmarksFromHeatmapCalculator``)."""
    size, count = heatmap.shape[0], len(points)
    cells = np.trunc(points * size).astype(int)  # C++'s float to int
    inside = ((cells >= 0) & (cells < size)).all(1)
    steps = np.arange(HEATMAP_KERNEL) - (HEATMAP_KERNEL - 1) // 2
    cols = cells[:, 0, None] + steps  # (K, 7)
    rows = cells[:, 1, None] + steps
    rows_in, cols_in = (rows >= 0) & (rows < size), (cols >= 0) & (cols < size)
    valid = rows_in[:, :, None] & cols_in[:, None, :]  # (K, 7, 7)
    values = heatmap[
        rows.clip(0, size - 1)[:, :, None],
        cols.clip(0, size - 1)[:, None, :],
        np.arange(count)[:, None, None],
    ]  # (K, 7, 7)
    weights = _sigmoid(values) * valid
    total = weights.sum((1, 2))
    moved = inside & (weights.max((1, 2)) >= MIN_REFINE) & (total > 0)
    safe = np.where(total > 0, total, 1.0)
    mean = (
        np.stack(
            [
                (weights * cols[:, None, :]).sum((1, 2)) / safe,
                (weights * rows[:, :, None]).sum((1, 2)) / safe,
            ],
            1,
        )
        / size
    )
    return np.where(moved[:, None], mean, points)
