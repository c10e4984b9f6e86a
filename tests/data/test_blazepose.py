"""BlazePose's models on OpenVINO against mediapipe's own graph."""

import builtins
import importlib.util

import cv2
import numpy as np
import pytest
import torch

pytest.importorskip("mediapipe")
pytest.importorskip("openvino")

from humanscene.data.blazepose import (  # noqa: E402
    HEATMAP_KERNEL,
    MIN_REFINE,
    BlazePose,
    refined,
    ssd_anchors,
)
from humanscene.errors import InputError  # noqa: E402


@pytest.fixture(scope="module")
def blazepose():
    return BlazePose()


@pytest.fixture(scope="module")
def mediapipe_graph():
    """mediapipe's static-image pose graph, its first detection and region
    given out too."""
    from mediapipe.python.solution_base import SolutionBase
    from mediapipe.python.solutions import pose

    graph = SolutionBase(
        binary_graph_path=pose._BINARYPB_FILE_PATH,
        side_inputs={
            "model_complexity": 1,
            "smooth_landmarks": False,
            "enable_segmentation": True,
            "smooth_segmentation": False,
            "use_prev_landmarks": False,
        },
        calculator_params={
            "posedetectioncpu__TensorsToDetectionsCalculator.min_score_thresh": 0.5,
        },
        outputs=["pose_landmarks", "pose_world_landmarks", "segmentation_mask",
                 "pose_detection"],
    )  # fmt: skip
    yield graph
    graph.close()


def test_the_anchors_are_mediapipes_layout():
    anchors = ssd_anchors()
    assert anchors.shape == (2254, 2)
    # 28 x 28 cells of stride 8, two anchors each, row by row
    assert np.allclose(
        anchors[:4], [[0.5 / 28, 0.5 / 28]] * 2 + [[1.5 / 28, 0.5 / 28]] * 2
    )
    assert np.allclose(anchors[2 * 28 * 28], [0.5 / 14, 0.5 / 14])
    # the last three layers (stride 32) share 7 x 7 cells, six anchors each
    assert np.allclose(anchors[-6:], [[6.5 / 7, 6.5 / 7]] * 6)


def _refined_by_loops(points, heatmap):
    """mediapipe's RefineLandmarksFromHeatmap, one landmark and cell at a time."""
    size = heatmap.shape[0]
    out = points.copy()
    offset = (HEATMAP_KERNEL - 1) // 2
    for k, (x, y) in enumerate(points):
        col, row = int(x * size), int(y * size)
        if not (0 <= col < size and 0 <= row < size):
            continue
        total = best = wx = wy = 0.0
        for r in range(max(0, row - offset), min(size, row + offset + 1)):
            for c in range(max(0, col - offset), min(size, col + offset + 1)):
                confidence = 1 / (1 + np.exp(-heatmap[r, c, k]))
                total, best = total + confidence, max(best, confidence)
                wx, wy = wx + c * confidence, wy + r * confidence
        if best >= MIN_REFINE and total > 0:
            out[k] = wx / size / total, wy / size / total
    return out


def test_the_heatmap_refinement_matches_its_loops():
    rng = np.random.default_rng(0)
    heatmap = rng.normal(-1, 2, (64, 64, 12))
    # inside, at every edge, just off it (truncated to 0), well off it
    points = np.array([
        [0.5, 0.5], [0.01, 0.3], [0.99, 0.99], [-0.005, 0.4], [0.3, -0.2],
        [1.2, 0.5], [0.2, 0.8], [0.7, 0.02], [0.45, 0.999], [0.6, 0.6],
        [0.0, 0.0], [0.25, 0.75],
    ])  # fmt: skip
    heatmap[..., 9] = -10  # nowhere confident: stays
    out = refined(points, heatmap)
    assert np.allclose(out, _refined_by_loops(points, heatmap), atol=1e-9)
    assert np.allclose(out[[4, 5, 9]], points[[4, 5, 9]])
    assert not np.allclose(out[0], points[0])


def test_the_same_detection_and_landmarks_as_mediapipe(
    blazepose, mediapipe_graph, grace_hopper
):
    """On a 224 x 224 image the detector's input is the image itself, so the
    first detection matches mediapipe's to its float rounding; the landmark
    crop is resampled by another OpenCV build (see the module doc)."""
    image = cv2.resize(grace_hopper, (224, 224), interpolation=cv2.INTER_AREA)
    theirs = mediapipe_graph.process(image)
    detection = theirs.pose_detection.location_data.relative_keypoints
    expected = np.array([[p.x, p.y] for p in detection]) * 224
    assert np.abs(blazepose.detect(image) - expected).max() < 0.01
    keypoints, world, mask = blazepose(image)
    landmarks = theirs.pose_landmarks.landmark
    their_keypoints = np.array(
        [[p.x * 224, p.y * 224, p.visibility] for p in landmarks]
    )
    apart = np.abs(keypoints[:, :2] - their_keypoints[:, :2])
    assert apart.mean() < 0.5 and apart.max() < 3
    assert np.abs(keypoints[:, 2] - their_keypoints[:, 2]).max() < 0.05
    their_world = [[p.x, p.y, p.z] for p in theirs.pose_world_landmarks.landmark]
    assert np.abs(world - np.array(their_world)).max() < 0.05
    ours, their_mask = mask > 0.5, theirs.segmentation_mask > 0.5
    assert (ours & their_mask).sum() / (ours | their_mask).sum() > 0.97


def test_a_pose_finder_on_openvino_finds_her_as_mediapipe_does(grace_hopper):
    from humanscene.data.detect import PoseFinder

    box = torch.tensor([40.0, 60, 480, 600])
    with (
        PoseFinder(runtime="openvino") as compiled,
        PoseFinder(runtime="torch") as graph,
    ):
        ours, theirs = (
            compiled.in_box(grace_hopper, box),
            graph.in_box(grace_hopper, box),
        )
        blank = np.zeros((120, 160, 3), np.uint8)
        assert compiled.in_box(blank, torch.tensor([10.0, 10, 60, 100])) is None
        assert compiled(blank) is None
    assert ours is not None and ours.mask.shape == grace_hopper.shape[:2]
    # her face and shoulders, in pixels of the 512 x 600 photo: mediapipe's
    # own move by up to 5 where one pixel in ten is a level brighter (her
    # arms, out of the photo, by up to 35)
    apart = (ours.keypoints[:13, :2] - theirs.keypoints[:13, :2]).norm(dim=1)
    assert apart.max() < 10
    assert (ours.keypoints[:13, 2] > 0.5).all()
    overlap = (ours.mask & theirs.mask).sum() / (ours.mask | theirs.mask).sum()
    assert overlap > 0.9


def test_without_mediapipe_the_compiled_finder_says_how_to_install(monkeypatch):
    from humanscene.data.detect import PoseFinder

    real_find_spec, real_import = importlib.util.find_spec, builtins.__import__

    def no_mediapipe(name, *args, **kwargs):
        return None if name == "mediapipe" else real_find_spec(name, *args, **kwargs)

    def no_import(name, *args, **kwargs):
        if name.startswith("mediapipe"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", no_mediapipe)
    monkeypatch.setattr(builtins, "__import__", no_import)
    with pytest.raises(InputError, match=r"mediapipe==0.10.21"):
        PoseFinder(runtime="openvino")


def test_a_missing_landmark_model_is_named():
    from humanscene.data.blazepose import LANDMARK_MODELS, models_folder

    if (models_folder() / LANDMARK_MODELS[2]).exists():
        pytest.skip("the heavy model is installed here")
    with pytest.raises(InputError, match=r"pose_landmark_heavy\.tflite"):
        BlazePose(complexity=2)
    with pytest.raises(InputError, match="complexity"):
        BlazePose(complexity=3)
