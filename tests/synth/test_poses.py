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
