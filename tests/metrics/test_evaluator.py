import copy

import pytest
import torch

from humanscene.data.synth import SynthDataset
from humanscene.geometry import Box3D
from humanscene.metrics.evaluator import (
    Evaluator,
    contact_head_scores,
    overlapping_pairs,
)
from humanscene.scene import Camera, Scene, SceneObject


def level_camera() -> Camera:
    """Level, 1.5 m up, looking along world +y."""
    pose = torch.eye(4)
    pose[:3, :3] = torch.tensor([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    pose[2, 3] = 1.5
    K = torch.tensor([[200.0, 0, 160], [0, 200, 120], [0, 0, 1]])
    return Camera(K, 320, 240, pose)


def cube(x: float, y: float) -> SceneObject:
    box = Box3D.from_yaw(torch.tensor([x, y, 0.5]), torch.ones(3), torch.tensor(0.0))
    return SceneObject("table", box, torch.tensor([10.0, 10, 50, 50]))


def test_ground_truth_against_itself(synth_root, anny_body):
    data = SynthDataset(synth_root, "all")
    evaluator = Evaluator(anny_body)
    for i in range(len(data)):
        scene = data.scene(i)
        evaluator.add(copy.deepcopy(scene), scene, seconds=0.5)
    out = evaluator.summary()
    assert out["frames"] == len(data) and out["people"] == len(data)
    for name in ("iou3d", "iou_bev", "iou_2d"):
        assert out[name] == pytest.approx(1.0, abs=1e-4)
    for name in ("size_error", "yaw_error", "center_error", "mpjpe", "v2v"):
        assert out[name] == pytest.approx(0.0, abs=1e-3)
    assert out["pa_mpjpe"] == pytest.approx(0.0, abs=0.1)
    for name in ("non_collision", "contact", "contact_tolerant", "penetration_max"):
        assert out[name] == pytest.approx(out["ground_truth"][name])
        assert out[name] == pytest.approx(out["against_truth"][name])
    assert out["non_collision"] >= 0.99  # the generator's rule
    assert out["object_penetration_rate"] == out["true_object_penetration_rate"]
    assert out["seconds_per_frame"] == 0.5
    assert sum(row["count"] for row in out["per_interaction"].values()) == len(data)
    assert sum(row["count"] for row in out["per_category"].values()) == out["objects"]


def test_one_shifted_object_gives_the_hand_computed_iou():
    """Two unit cubes; the prediction moves one by 0.5 m along x: its IoU3D is
    0.5 / 1.5, its BEV IoU the same; the other's is 1."""
    camera = level_camera()
    truth = Scene(camera, [cube(0.0, 4.0), cube(2.0, 4.0)])
    pred = Scene(camera, [cube(0.5, 4.0), cube(2.0, 4.0)])
    evaluator = Evaluator(body=None)
    evaluator.add(pred, truth)
    out = evaluator.summary()
    assert out["iou3d"] == pytest.approx((1 / 3 + 1) / 2)
    assert out["iou_bev"] == pytest.approx((1 / 3 + 1) / 2)
    assert out["center_error"] == pytest.approx(0.25)
    assert 0 < out["iou_2d"] < 1
    assert out["per_category"]["table"]["count"] == 2
    assert out["people"] == 0 and out["mpjpe"] is None
    with pytest.raises(ValueError, match="matched by detection"):
        evaluator.add(Scene(camera, [cube(0.0, 4.0)]), truth)


def test_overlapping_pairs():
    boxes = Box3D.cat([cube(x, 4.0).box[None] for x in (0.0, 0.5, 3.0)])
    assert overlapping_pairs(boxes) == (1, 3)
    assert overlapping_pairs(Box3D.cat([cube(0.0, 4.0).box[None]])) == (0, 0)


def test_people_alone_and_without_physical_scores(synth_root, anny_body):
    """One network's bodies go in camera-frame; physical scores need the scene
    and are skipped when off (their columns stay None)."""
    scene = SynthDataset(synth_root, "all").scene(0)
    human, pose = scene.humans[0], scene.camera.world_from_camera
    out = anny_body(human.pose[None], human.shape[None], human.transl[None])
    from humanscene.geometry.transforms import world_to_camera

    vertices = world_to_camera(out.vertices[0], pose)[None]
    joints = world_to_camera(out.joints[0], pose)[None]
    shifted = vertices + torch.tensor([0.0, 0.0, 0.1])
    quick = Evaluator(anny_body, physical=False)
    (row,) = quick.add_people(shifted, joints + 0.1 * torch.tensor([0.0, 0, 1]),
                              vertices, joints, ["sit"])  # fmt: skip
    assert row["mpjpe"] == pytest.approx(100.0, abs=1e-3) and "physical" not in row
    summary = quick.summary()
    assert summary["people"] == 1 and summary["non_collision"] is None
    assert summary["per_interaction"]["sit"]["mpjpe"] == pytest.approx(100.0, abs=1e-3)
    scored = Evaluator(anny_body)
    (row,) = scored.add_people(vertices, joints, vertices, joints, ["stand"],
                               pose[None], [scene.objects])  # fmt: skip
    assert row["physical"] == row["against_truth"] == row["ground_truth"]
    assert scored.summary()["iou3d"] is None and scored.summary()["objects"] == 0


def test_objects_alone_score_a_frame(synth_root):
    scene = SynthDataset(synth_root, "all").scene(0)
    boxes = scene.object_boxes()
    evaluator = Evaluator(physical=False)
    row = evaluator.add_objects(boxes, boxes, [o.category for o in scene.objects],
                                scene.camera)  # fmt: skip
    assert row["iou3d"] == pytest.approx(1.0, abs=1e-4)
    assert row["iou_2d"] == pytest.approx(1.0, abs=1e-4)
    assert evaluator.summary()["objects"] == len(scene.objects)


def test_means_per_category_over_objects():
    """Two chairs (one shifted by half its size: IoU3D 1/3) and a bed: the
    overall mean is over objects, each category's over its own."""
    camera = level_camera()
    truth = Scene(camera, [cube(0.0, 4.0), cube(2.0, 4.0), cube(-2.0, 5.0)])
    for obj, category in zip(truth.objects, ("chair", "chair", "bed"), strict=True):
        obj.category = category
    pred = copy.deepcopy(truth)
    pred.objects[0].box = cube(0.5, 4.0).box
    evaluator = Evaluator()
    row = evaluator.add(pred, truth)
    assert row["iou3d"] == pytest.approx((1 / 3 + 1 + 1) / 3)
    out = evaluator.summary()
    assert out["iou3d"] == pytest.approx((1 / 3 + 1 + 1) / 3) and out["objects"] == 3
    assert out["per_category"]["chair"]["iou3d"] == pytest.approx(2 / 3)
    assert out["per_category"]["chair"]["count"] == 2
    bed = out["per_category"]["bed"]
    assert bed["count"] == 1 and bed["iou3d"] == pytest.approx(1.0)
    assert bed["iou_2d"] == pytest.approx(1.0)


def test_contact_head_scores_by_hand():
    predicted = torch.tensor(
        [
            [True, False, True, False, False, False, False],
            [True, True, False, False, False, False, False],
        ]
    )
    truth = torch.tensor([[1.0, 0, 0, -1, 0, 0, 0],
                          [1.0, 0, 1, 0, 0, 0, 0]])  # fmt: skip
    scores = contact_head_scores(predicted, truth)
    # 13 known: hits 2 (both first), false alarms 2, misses 1
    assert scores["precision"] == pytest.approx(0.5)
    assert scores["recall"] == pytest.approx(2 / 3)
    assert scores["accuracy"] == pytest.approx(10 / 13)
    assert scores["per_segment"]["L_Leg"] == pytest.approx(1.0)
    evaluator = Evaluator(physical=False)
    evaluator.add_contact_predictions(torch.where(predicted, 3.0, -3.0), truth)
    assert evaluator.summary()["contact_head"]["f1"] == pytest.approx(scores["f1"])
