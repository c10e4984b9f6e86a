import pytest
import torch

from humanscene.constants import SMPL_JOINT_NAMES
from humanscene.geometry.rotations import axis_angle_to_matrix
from humanscene.physics.articulation import (
    ARTICULATED,
    Articulation,
    articulate,
    small_turns,
    turned_pose,
)


def seated_pose() -> torch.Tensor:
    """(1, 24, 3, 3): hips and knees bent a right angle, the body turned."""
    pose = torch.eye(3).repeat(1, 24, 1, 1)
    for joint, rotvec in (
        ("pelvis", [0.0, 0, 0.7]), ("left_hip", [-1.5, 0, 0.1]),
        ("right_hip", [-1.5, 0, -0.1]), ("left_knee", [1.5, 0, 0]),
        ("right_knee", [1.5, 0, 0]), ("left_elbow", [0, -1.0, 0]),
    ):  # fmt: skip
        pose[0, SMPL_JOINT_NAMES.index(joint)] = axis_angle_to_matrix(
            torch.tensor(rotvec)
        )
    return pose


def test_small_turns_are_rotations_within_a_millionth():
    rotvec = torch.randn(50, 3, generator=torch.Generator().manual_seed(0))
    rotvec = rotvec / rotvec.norm(dim=-1, keepdim=True) * torch.rand(50, 1) * 0.5
    assert torch.allclose(small_turns(rotvec), axis_angle_to_matrix(rotvec), atol=1e-6)
    assert torch.equal(small_turns(torch.zeros(3)), torch.eye(3))


def test_levels_put_knees_and_elbows_before_hips_and_shoulders(anny_body):
    art = Articulation.of(anny_body)
    names = [[ARTICULATED[i] for i in level.tolist()] for level in art.levels]
    assert [sorted(n) for n in names] == [
        sorted(n for n in ARTICULATED if "knee" in n or "elbow" in n),
        sorted(n for n in ARTICULATED if "hip" in n or "shoulder" in n),
    ]
    with pytest.raises(ValueError, match="pelvis"):
        Articulation.of(anny_body, ("pelvis",))


def test_articulated_points_match_the_body_model_turned(anny_body):
    """Turns at all eight joints at once: the skeleton exactly where the body
    model puts it, the vertices within millimetres (the blend at bent joints)."""
    art = Articulation.of(anny_body)
    pose, shape = seated_pose(), torch.full((1, 6), 0.5)
    transl = torch.tensor([[0.3, 0.2, 0.9]])
    rotvec = torch.randn(1, 8, 3, generator=torch.Generator().manual_seed(1))
    rotvec = rotvec / rotvec.norm(dim=-1, keepdim=True) * 0.15
    with torch.no_grad():
        before = anny_body(pose, shape, transl)
        after = anny_body(turned_pose(pose, art.joints, rotvec), shape, transl)
    centres, turns = before.joints[:, art.joints], small_turns(rotvec)
    joints = articulate(before.joints, art.follows, centres, turns, art.levels)
    vertices = articulate(before.vertices, art.weights, centres, turns, art.levels)
    moved = (after.vertices - before.vertices).norm(dim=-1)
    error = (vertices - after.vertices).norm(dim=-1)
    assert float(moved.max()) > 0.1  # the turns move the limbs a lot
    assert float((joints - after.joints).norm(dim=-1).max()) < 1e-4
    assert float(error.mean()) < 5e-4 and float(error.max()) < 0.01


def test_subtree_weights_follow_the_skeleton(anny_body):
    weights = anny_body.subtree_weights(("pelvis", "left_hip", "left_knee"))
    assert torch.allclose(weights[:, 0], torch.ones(len(weights)))
    assert bool((weights[:, 2] <= weights[:, 1] + 1e-6).all())  # the knee below the hip
    assert int((weights[:, 2] > 0.99).sum()) > 500  # the shin and foot


def test_smplx_subtree_weights_sum_its_skinning_weights(fake_smplx_file):
    from humanscene.body.smplx_body import SmplxBody

    body = SmplxBody(fake_smplx_file, "smplx")
    weights = body.subtree_weights(("pelvis", "left_knee", "left_ankle"))
    lbs = body.layer.lbs_weights
    assert torch.allclose(weights[:, 0], lbs.sum(1))
    assert torch.allclose(weights[:, 2], lbs[:, [7, 10]].sum(1))  # ankle and foot
    assert bool((weights[:, 1] >= weights[:, 2] - 1e-6).all())
