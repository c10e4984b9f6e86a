import torch

from humanscene.data.synth import SynthDataset, read_blazepose
from humanscene.metrics.consistency import BLAZEPOSE_TO_SMPL, keypoint_error, mask_iou


def test_keypoint_error_is_the_mean_distance_over_the_box_side():
    K = torch.tensor([[100.0, 0, 50], [0, 100, 50], [0, 0, 1]])
    joints = torch.zeros(24, 3)
    joints[:, 2] = 2.0  # every joint at the image centre (50, 50)
    keypoints = torch.zeros(33, 3)
    keypoints[:, :2] = torch.tensor([56.0, 58.0])  # 10 px away
    keypoints[list(BLAZEPOSE_TO_SMPL), 2] = 1.0
    box = torch.tensor([0.0, 0, 40, 100])  # longer side 100
    assert abs(keypoint_error(joints, K, keypoints, box) - 0.1) < 1e-6
    keypoints[:, 2] = 0.2  # nothing seen well enough
    assert keypoint_error(joints, K, keypoints, box) is None


def test_mask_iou():
    a = torch.zeros(10, 10, dtype=torch.bool)
    b = torch.zeros(10, 10, dtype=torch.bool)
    a[:, :6], b[:, 4:] = True, True
    assert abs(mask_iou(a, b) - 0.2) < 1e-6
    assert mask_iou(a, torch.zeros_like(b)) is None


def test_the_true_body_agrees_with_blazepose_on_a_render(synth_root, anny_body):
    """BlazePose's limb landmarks on a synthetic render lie near the true
    body's projected SMPL joints: the landmark-to-joint map is right."""
    errors = []
    data = SynthDataset(synth_root, "all")
    for index in range(len(data)):
        folder, scene = data.frames[index], data.scene(index)
        (seen,) = read_blazepose(folder / "blazepose.npz")
        if seen is None:
            continue
        human = scene.humans[0]
        out = anny_body(human.pose[None], human.shape[None], human.transl[None])
        joints = scene.camera.to_camera(out.joints[0])
        error = keypoint_error(joints, scene.camera.K, seen.keypoints, human.box2d)
        if error is not None:
            errors.append(error)
    assert len(errors) >= 5
    assert sorted(errors)[len(errors) // 2] < 0.06  # the median
