import torch

from humanscene.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from humanscene.geometry.transforms import project
from humanscene.physics.keypoint_fit import (
    LANDMARK_OFFSETS,
    SEATED_OFFSETS,
    KeypointFitConfig,
    _residuals,
    fit_to_keypoints,
    landmark_points,
    torso_frame,
    torso_targets,
)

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
    joints[0, 9] = torch.tensor([0.0, -0.3, depth])  # spine
    return joints


def keypoints_of(joints: torch.Tensor, seen=(7, 8, 11, 12, 23, 24)) -> torch.Tensor:
    """BlazePose keypoints (1, 33, 3) where it puts them on a body of these
    joints: ears either side of the head, shoulders, hips; ``seen`` ones
    visible."""
    uv = project(landmark_points(joints)[0], K)
    keypoints = torch.zeros(1, 33, 3)
    for t, landmark in enumerate((11, 12, 23, 24)):
        keypoints[0, landmark, :2] = uv[t]
    keypoints[0, 7, :2] = uv[4] + torch.tensor([12.0, 0])
    keypoints[0, 8, :2] = uv[4] - torch.tensor([12.0, 0])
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


def test_the_fit_reaches_the_least_energy_l_bfgs_finds():
    """Six people, each turned up to 0.5 rad and moved up to 0.5 m from where
    noisy keypoints put them, one with a hip unseen: Levenberg-Marquardt ends
    at the energy (image error plus priors) that L-BFGS, run long from the
    same start, reaches, and at its turn and move within a millimetre."""
    generator = torch.Generator().manual_seed(3)
    count = 6
    joints = standing_joints().repeat(count, 1, 1)
    joints[..., 0] += torch.linspace(-1.5, 1.5, count)[:, None]
    pelvis = joints[:, 0]
    turn = torch.randn(count, 3, generator=generator) * 0.3
    true = (joints - pelvis[:, None]) @ axis_angle_to_matrix(turn).transpose(1, 2)
    true = true + pelvis[:, None] + torch.randn(count, 1, 3, generator=generator) * 0.3
    keypoints = torch.cat([keypoints_of(true[p : p + 1]) for p in range(count)])
    keypoints[..., :2] += torch.randn(count, 33, 2, generator=generator) * 4.0
    keypoints[0, 23, 2] = 0.0
    boxes = torch.tensor([[100.0, 0, 400, 480]]).expand(count, 4)
    fit = fit_to_keypoints(joints, keypoints, boxes, K)
    assert fit.fitted.all()

    targets, seen = torso_targets(keypoints)
    weight = seen.double()
    data = (
        landmark_points(joints.double()), pelvis.double(),
        targets.double(), (weight / weight.sum(1, keepdim=True)).sqrt(),
        torch.full((count,), 480.0, dtype=torch.float64), K.double(),
        KeypointFitConfig(),
    )  # fmt: skip
    x = torch.zeros(count, 6, dtype=torch.float64, requires_grad=True)
    optimiser = torch.optim.LBFGS(
        [x], max_iter=500, tolerance_grad=1e-12, tolerance_change=1e-15,
        line_search_fn="strong_wolfe",
    )  # fmt: skip

    def closure():
        optimiser.zero_grad()
        energy = _residuals(x, *data).square().sum()
        energy.backward()
        return energy

    optimiser.step(closure)
    found = torch.cat(
        [matrix_to_axis_angle(fit.rotation.double()), fit.translation.double()], -1
    )
    ours = _residuals(found, *data).square().sum(-1)
    theirs = _residuals(x.detach(), *data).square().sum(-1)
    assert (ours <= theirs * (1 + 1e-6) + 1e-12).all(), (ours, theirs)
    assert (found[:, 3:] - x.detach()[:, 3:]).abs().max() < 1e-3


def test_the_landmarks_sit_in_the_torsos_frame():
    """A body facing the camera (camera frame: x right, y down): its torso's
    axes are its left (+x), up (-y) and towards the camera (-z); its
    landmarks move by the offsets in them, and turn with the body."""
    joints = standing_joints()
    frame = torso_frame(joints)[0]
    expected = torch.tensor([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]).T
    torch.testing.assert_close(frame, expected)
    points = landmark_points(joints)[0]
    hip = points[2] - joints[0, 1]  # the left hip's landmark, from its joint
    left, up, forward = LANDMARK_OFFSETS[2]
    torch.testing.assert_close(hip, torch.stack([left, -up, -forward]))
    turn = axis_angle_to_matrix(torch.tensor([0.0, 0.7, 0.0]))
    turned = (joints - joints[:, :1]) @ turn.T + joints[:, :1]
    moved = (points - joints[0, :1]) @ turn.T + joints[0, :1]
    torch.testing.assert_close(landmark_points(turned)[0], moved)


def test_a_seated_person_is_fitted_to_the_seated_landmarks():
    """Keypoints where BlazePose puts a seated body's (its hips' landmarks
    higher and further forward): fitted as seated, the body ends where it
    is, within the priors' pull; fitted with the shared offsets, 3 cm off."""
    true = standing_joints(depth=2.0)
    uv = project(landmark_points(true, SEATED_OFFSETS)[0], K)
    keypoints = torch.zeros(1, 33, 3)
    for t, landmark in enumerate((11, 12, 23, 24)):
        keypoints[0, landmark] = torch.cat([uv[t], torch.ones(1)])
    for landmark, side in ((7, 12.0), (8, -12.0)):
        keypoints[0, landmark] = torch.tensor([uv[4, 0] + side, uv[4, 1], 1.0])
    wrong = true + torch.tensor([0.05, 0.1, 0.0])
    box = torch.tensor([[200.0, 0, 440, 480]])
    error = {}
    for seated in (True, False):
        fit = fit_to_keypoints(wrong, keypoints, box, K, seated=torch.tensor([seated]))
        moved = fit.apply(wrong, wrong[:, 0])
        error[seated] = float((moved - true)[0, [0, 1, 2, 16, 17]].norm(dim=-1).mean())
    assert error[True] < 0.015 < 0.025 < error[False], error
