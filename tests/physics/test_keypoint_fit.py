import torch

from humanscene.geometry.rotations import axis_angle_to_matrix
from humanscene.geometry.transforms import project
from humanscene.physics.keypoint_fit import fit_to_keypoints

K = torch.tensor([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])


def standing_joints(depth: float = 3.0) -> torch.Tensor:
    """(1, 24, 3) camera-frame joints: pelvis, hips, shoulders and head where a
    person facing the camera has them (y down), the rest at the pelvis."""
    joints = torch.zeros(1, 24, 3)
    joints[0, :, 2] = depth
    joints[0, 1] = torch.tensor([0.1, 0.05, depth])  # left hip
    joints[0, 2] = torch.tensor([-0.1, 0.05, depth])
    joints[0, 16] = torch.tensor([0.2, -0.45, depth])  # left shoulder
    joints[0, 17] = torch.tensor([-0.2, -0.45, depth])
    joints[0, 15] = torch.tensor([0.0, -0.7, depth])  # head
    return joints


def keypoints_of(joints: torch.Tensor, seen=(7, 8, 11, 12, 23, 24)) -> torch.Tensor:
    """BlazePose keypoints (1, 33, 3) where these joints project: ears either
    side of the head, shoulders, hips; ``seen`` ones visible."""
    uv = project(joints[0], K)
    keypoints = torch.zeros(1, 33, 3)
    for landmark, joint in {11: 16, 12: 17, 23: 1, 24: 2}.items():
        keypoints[0, landmark, :2] = uv[joint]
    keypoints[0, 7, :2] = uv[15] + torch.tensor([12.0, 0])
    keypoints[0, 8, :2] = uv[15] - torch.tensor([12.0, 0])
    keypoints[0, list(seen), 2] = 1.0
    return keypoints


def test_a_turned_and_distant_body_is_brought_onto_its_keypoints():
    """A close person's body turned 35° about the vertical and 0.8 m too far
    (its torso 0.8 m from where it is): the fit brings it within a third of
    that, and its projected torso joints within 6% of the box of the
    keypoints."""
    true = standing_joints(depth=1.5)
    keypoints = keypoints_of(true)
    pelvis = true[:, 0]
    turn = axis_angle_to_matrix(torch.tensor([[0.0, 0.6, 0.0]]))
    wrong = (true - pelvis[:, None]) @ turn.transpose(1, 2) + pelvis[:, None]
    wrong = wrong + torch.tensor([0.05, -0.05, 0.8])
    box = torch.tensor([[100.0, 0, 540, 480]])
    fit = fit_to_keypoints(wrong, keypoints, box, K)
    assert fit.fitted.tolist() == [True]
    moved = fit.apply(wrong, wrong[:, 0])
    torso = [1, 2, 15, 16, 17]
    before = (wrong[0, torso] - true[0, torso]).norm(dim=-1).mean()
    after = (moved[0, torso] - true[0, torso]).norm(dim=-1).mean()
    assert after < before / 3, (before, after)
    image = (project(moved[0, torso], K) - project(true[0, torso], K)).norm(dim=-1)
    assert image.max() < 0.06 * 480, image


def test_a_person_seen_at_fewer_than_three_torso_points_is_left_alone():
    """Two shoulders only, or nothing seen: identity and no move."""
    joints = standing_joints().expand(2, 24, 3).clone()
    keypoints = torch.cat(
        [keypoints_of(joints[:1], seen=(11, 12)), torch.zeros(1, 33, 3)]
    )
    boxes = torch.tensor([[200.0, 50, 440, 470]]).expand(2, 4)
    fit = fit_to_keypoints(joints, keypoints, boxes, K)
    assert fit.fitted.tolist() == [False, False]
    assert torch.equal(fit.rotation, torch.eye(3).expand(2, 3, 3))
    assert torch.equal(fit.translation, torch.zeros(2, 3))
