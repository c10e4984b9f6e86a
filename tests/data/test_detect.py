import builtins

import numpy as np
import pytest

from humanscene.data.detect import detect_person
from humanscene.errors import InputError


def test_finds_the_person_in_a_real_photo(grace_hopper):
    pytest.importorskip("mediapipe")
    image = grace_hopper  # a head-and-shoulders portrait, 512 x 600
    person = detect_person(image)
    assert person is not None and person.keypoints.shape == (33, 3)
    nose, left_shoulder, right_shoulder = person.keypoints[[0, 11, 12]]
    assert 200 < nose[0] < 340 and 150 < nose[1] < 300  # the face
    assert left_shoulder[1] > nose[1] and right_shoulder[1] > nose[1]
    assert 0.3 < person.mask.float().mean() < 0.8
    x0, y0, x1, y1 = person.box2d.tolist()
    assert x0 < 50 and y0 < 60 and y1 > 600  # her body goes on below the frame
    assert detect_person(np.zeros((120, 160, 3), np.uint8)) is None


def test_without_mediapipe_the_error_says_how_to_install(monkeypatch):
    real_import = builtins.__import__

    def no_mediapipe(name, *args, **kwargs):
        if name.startswith("mediapipe"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mediapipe)
    with pytest.raises(InputError, match=r"mediapipe==0.10.21"):
        detect_person(np.zeros((8, 8, 3), np.uint8))


def test_blazepose_in_a_box_gives_photo_coordinates(grace_hopper):
    """In a box around her, BlazePose's keypoints and mask come back in the
    photo's pixels: the nose on her face, the mask over her."""
    pytest.importorskip("mediapipe")
    import torch

    from humanscene.data.detect import PoseFinder

    image = grace_hopper
    with PoseFinder() as finder:
        found = finder.in_box(image, torch.tensor([40.0, 60, 480, 600]))
        assert (
            finder.in_box(
                np.zeros((120, 160, 3), np.uint8), torch.tensor([10.0, 10, 60, 100])
            )
            is None
        )
    assert found is not None and found.world.shape == (33, 3)
    nose = found.keypoints[0]
    assert 200 < nose[0] < 340 and 150 < nose[1] < 300
    assert found.mask.shape == image.shape[:2]
    assert 0.3 < found.mask.float().mean() < 0.8


def test_blazepose_in_several_boxes_at_once_matches_one_at_a_time(grace_hopper):
    """Two threads, each with its own graph, give each box what one graph
    gives it alone (and nothing where there is nobody), in the boxes' order;
    stderr is the process's own again after."""
    pytest.importorskip("mediapipe")
    import os

    import torch

    from humanscene.data.detect import PoseFinder

    image = np.concatenate([grace_hopper, np.zeros_like(grace_hopper[:, :100])], 1)
    boxes = [
        torch.tensor([40.0, 60, 480, 600]),
        torch.tensor([530.0, 0, 600, 100]),  # black: nobody
        torch.tensor([80.0, 100, 440, 600]),
    ]
    stderr = os.fstat(2)
    with PoseFinder(workers=2) as finder:
        alone = [finder.in_box(image, box) for box in boxes]
        together = finder.in_boxes(image, boxes)
        assert len(finder._helpers) == 1
    assert os.fstat(2).st_ino == stderr.st_ino
    assert [a is None for a in alone] == [False, True, False]
    for a, b in zip(alone, together, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert torch.equal(a.keypoints, b.keypoints)
            assert torch.equal(a.world, b.world) and torch.equal(a.mask, b.mask)
    assert not torch.equal(together[0].keypoints, together[2].keypoints)


QUIET_AFTER_START = """
import time
from humanscene.data.detect import PoseFinder
finder = PoseFinder()
time.sleep(0.5)  # its graph's threads would log meanwhile
print("made")
"""


def test_a_new_pose_finder_leaves_stderr_quiet():
    """mediapipe's graph opens its models on threads that log to stderr
    (TFLite's delegate, absl's feedback manager); the finder waits for them
    inside its silencer."""
    pytest.importorskip("mediapipe")
    import subprocess
    import sys

    run = subprocess.run(
        [sys.executable, "-c", QUIET_AFTER_START], capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert run.returncode == 0 and run.stdout.strip() == "made"
    assert "TensorFlow Lite" not in run.stderr and "Feedback manager" not in run.stderr


def test_a_box_reaching_far_past_the_photo_falls_back_to_its_part_inside(
    grace_hopper,
):
    """In a whole-body box 3.6 times the photo's height BlazePose finds
    nobody (with either runtime; it is erratic at this scale); the box's part
    inside the photo finds her."""
    pytest.importorskip("mediapipe")
    import torch

    from humanscene.data.detect import PoseFinder, box_crop

    box = torch.tensor([0.0, 30, 512, 2200])
    with PoseFinder() as finder:
        assert finder(box_crop(grace_hopper, box)[0]) is None
        found = finder.in_box(grace_hopper, box)
        assert finder.in_box(np.zeros_like(grace_hopper), box) is None
    assert found is not None
    nose = found.keypoints[0]
    assert 200 < nose[0] < 340 and 150 < nose[1] < 300
