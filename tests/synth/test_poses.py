import numpy as np
import pytest
import torch

from humanscene.constants import SMPL_JOINT_NAMES
from humanscene.synth import poses


def test_aim_takes_one_direction_onto_another():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        turn = poses.aim(a, b)
        assert np.allclose(turn @ a / np.linalg.norm(a), b / np.linalg.norm(b))
        assert np.allclose(turn.T @ turn, np.eye(3)) and np.linalg.det(turn) > 0
    opposite = poses.aim(np.array([0.0, 0, 1]), np.array([0.0, 0, -1]))
    assert np.allclose(opposite @ [0, 0, 1], [0, 0, -1])
    assert np.allclose(poses.axis_angle([0, 0, np.pi / 2]) @ [1, 0, 0], [0, 1, 0])


@pytest.mark.parametrize("make", [poses.stand, poses.walk, poses.sit])
def test_templates_aim_their_limbs(make, anny_body):
    rest = anny_body(torch.eye(3).repeat(1, 24, 1, 1), anny_body.mean_shape()[None],
                     torch.zeros(1, 3)).joints[0].double().numpy()  # fmt: skip
    template = make(np.random.default_rng(1))
    local = poses.solve_pose(template, rest)
    assert local.shape == (24, 3, 3) and np.allclose(local[0], np.eye(3))
    world = np.tile(np.eye(3), (24, 1, 1))
    for j in range(1, 24):
        world[j] = world[poses.SMPL_PARENTS[j]] @ local[j]
    for name, target in template.aims.items():
        j = SMPL_JOINT_NAMES.index(name)
        bone = rest[poses.AIM_CHILD[j]] - rest[j]
        aimed = world[j] @ bone
        cosine = aimed @ target / np.linalg.norm(aimed) / np.linalg.norm(target)
        assert cosine > 0.999, name


def _sitting_joints(anny_body, style):
    shape = anny_body.mean_shape()[None]
    rest = anny_body(torch.eye(3).repeat(1, 24, 1, 1), shape, torch.zeros(1, 3))
    rest = rest.joints[0].double().numpy()
    template = poses.sit(np.random.default_rng(2), 0.0, style)
    local = torch.tensor(poses.solve_pose(template, rest), dtype=torch.float32)
    joints = anny_body(local[None], shape, torch.zeros(1, 3)).joints[0].numpy()
    return template, rest, {name: joints[j] for j, name in enumerate(SMPL_JOINT_NAMES)}


@pytest.mark.parametrize("hands", ["lap", "knees", "thighs", "crossed"])
def test_sitting_styles_aim_their_limbs(hands, anny_body):
    style = poses.SitStyle(lean=-0.3, cross="right", hands=hands)
    template, rest, _ = _sitting_joints(anny_body, style)
    local = poses.solve_pose(template, rest)
    world = np.tile(np.eye(3), (24, 1, 1))
    for j in range(1, 24):
        world[j] = world[poses.SMPL_PARENTS[j]] @ local[j]
    for name, target in template.aims.items():
        j = SMPL_JOINT_NAMES.index(name)
        aimed = world[j] @ (rest[poses.AIM_CHILD[j]] - rest[j])
        cosine = aimed @ target / np.linalg.norm(aimed) / np.linalg.norm(target)
        assert cosine > 0.999, name


def test_a_crossed_leg_lies_over_the_other_and_a_lean_moves_the_neck(anny_body):
    """Body frame: facing -y, left = +x, z up."""
    _, _, upright = _sitting_joints(anny_body, poses.SitStyle())
    _, _, crossed = _sitting_joints(anny_body, poses.SitStyle(cross="left"))
    _, _, back = _sitting_joints(anny_body, poses.SitStyle(lean=-0.4))
    _, _, edge = _sitting_joints(anny_body, poses.SitStyle(lean=0.3))
    # the left knee rises over the right thigh and crosses the midline
    assert crossed["left_knee"][2] > crossed["right_knee"][2] + 0.1
    assert crossed["left_knee"][0] < upright["left_knee"][0] - 0.1
    assert abs(upright["left_knee"][2] - upright["right_knee"][2]) < 0.05

    # leaning back moves the neck behind the pelvis (+y), on the edge before it
    def neck_behind(joints):
        return joints["neck"][1] - joints["pelvis"][1]

    assert neck_behind(back) > neck_behind(upright) + 0.1
    assert neck_behind(edge) < neck_behind(upright) - 0.08


def test_sitting_styles_vary():
    rng = np.random.default_rng(0)
    styles = [poses.sit_style(rng) for _ in range(300)]
    assert {s.hands for s in styles} == {"lap", "knees", "thighs", "crossed"}
    assert {s.cross for s in styles} == {"", "left", "right"}
    leans = np.array([s.lean for s in styles])
    assert leans.min() < -0.3 and leans.max() > 0.25
