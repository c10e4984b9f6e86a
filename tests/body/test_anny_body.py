import math

import pytest
import torch

from humanscene.body import BodyModel
from humanscene.constants import SMPL_JOINT_NAMES
from humanscene.geometry import rotation_x, rotation_z


def rest(batch: int = 1) -> torch.Tensor:
    return torch.eye(3).repeat(batch, 24, 1, 1)


def joint(name: str) -> int:
    return SMPL_JOINT_NAMES.index(name)


def pose_body(body, pose, shape=None, transl=None):
    batch = pose.shape[0]
    shape = torch.full((batch, 6), 0.5) if shape is None else shape
    transl = torch.zeros(batch, 3) if transl is None else transl
    return body(pose, shape, transl)


def test_follows_the_protocol(anny_body):
    assert isinstance(anny_body, BodyModel)
    assert anny_body.shape_dim == 6 and len(anny_body.pose_joints) == 24
    out = pose_body(anny_body, rest(2))
    assert out.vertices.shape == (2, 13718, 3) and out.joints.shape == (2, 24, 3)
    assert anny_body.faces.shape == (27420, 3) and anny_body.faces.dtype == torch.int64


def test_canonical_frame_upright_facing_minus_y(anny_body):
    out = pose_body(anny_body, rest())
    v, j = out.vertices[0], out.joints[0]
    extent = v.max(0).values - v.min(0).values
    assert extent[2] > 1.4 and extent[2] > 3 * extent[1]  # tall along z, metres
    assert j[joint("left_foot"), 1] < j[joint("left_ankle"), 1] - 0.05  # toes at -y
    assert (
        j[joint("left_hip"), 0] > 0.05 > -0.05 > j[joint("right_hip"), 0]
    )  # left is +x
    assert j[joint("head"), 2] > j[joint("neck"), 2] > j[joint("pelvis"), 2]


def test_root_sits_at_transl_and_turns_the_body(anny_body):
    yaw = rotation_z(torch.tensor(1.0))
    pose = rest()
    pose[0, 0] = yaw
    transl = torch.tensor([[1.0, -2.0, 0.9]])
    moved = pose_body(anny_body, pose, transl=transl)
    still = pose_body(anny_body, rest())
    assert torch.allclose(moved.joints[:, 0], transl, atol=1e-6)
    assert torch.allclose(moved.vertices, still.vertices @ yaw.T + transl, atol=1e-5)


def test_local_rotations_use_canonical_axes(anny_body):
    pose = rest()
    pose[0, joint("left_knee")] = rotation_x(torch.tensor(math.pi / 2))
    bent = pose_body(anny_body, pose).joints[0]
    straight = pose_body(anny_body, rest()).joints[0]
    # a positive turn about +x swings the shin backwards (+y), as SMPL's knee
    assert bent[joint("left_ankle"), 1] > straight[joint("left_ankle"), 1] + 0.3
    assert torch.allclose(bent[joint("right_ankle")], straight[joint("right_ankle")])


def test_foot_joint_turns_every_toe(anny_body):
    model = anny_body.model
    dominant = model.vertex_bone_indices.gather(
        1, model.vertex_bone_weights.argmax(1, keepdim=True)
    )[:, 0]
    pose = rest()
    pose[0, joint("left_foot")] = rotation_x(torch.tensor(-0.6))
    bent = pose_body(anny_body, pose).vertices[0]
    still = pose_body(anny_body, rest()).vertices[0]
    for toe in range(1, 6):
        bones = [
            i
            for i, n in enumerate(model.bone_labels)
            if n.startswith(f"toe{toe}-") and n.endswith(".L")
        ]
        moved = torch.isin(dominant, torch.tensor(bones))
        assert moved.any()
        assert (bent[moved, 2] - still[moved, 2]).mean() > 0.005, (
            f"toe {toe} did not lift"
        )


def test_height_phenotype_changes_height(anny_body):
    shape = torch.full((2, 6), 0.5)
    shape[0, 4], shape[1, 4] = 0.0, 1.0
    v = pose_body(anny_body, rest(2), shape=shape).vertices
    heights = v[..., 2].amax(-1) - v[..., 2].amin(-1)
    assert heights[1] > heights[0] + 0.2


def test_gradients_reach_pose_and_shape(anny_body):
    pose = rest(2).requires_grad_()
    shape = torch.full((2, 6), 0.4, requires_grad=True)
    transl = torch.zeros(2, 3, requires_grad=True)
    out = anny_body(pose, shape, transl)
    (out.vertices[..., 2].sum() + out.joints.sum()).backward()
    for tensor in (pose, shape, transl):
        assert torch.isfinite(tensor.grad).all() and tensor.grad.abs().sum() > 0


def test_rejects_a_wrong_pose_shape(anny_body):
    with pytest.raises(ValueError, match=r"\(B, 24, 3, 3\)"):
        anny_body(torch.eye(3).repeat(1, 22, 1, 1), torch.rand(1, 6), torch.zeros(1, 3))


def test_the_skinning_kernel_is_made_once_and_skins_as_anny_does(anny_body):
    """anny builds its warp kernel in every forward; ours keeps one per
    argument set, and the bodies come out as anny's own kernel gives them."""
    skinning = pytest.importorskip("anny.skinning.warp_skinning")
    if anny_body.model._skinning_method is not skinning.linear_blend_skinning:
        pytest.skip("anny runs without warp here")
    made = skinning.get_kernel
    pose = rest(3)
    pose[1, joint("left_knee")] = rotation_x(torch.tensor(1.0))
    shape = torch.rand(3, 6, generator=torch.Generator().manual_seed(0))
    transl = torch.randn(3, 3, generator=torch.Generator().manual_seed(1))
    ours = anny_body(pose, shape, transl).vertices
    kept, hits = made.cache_info().currsize, made.cache_info().hits
    anny_body(pose[:1], shape[:1], transl[:1])
    assert made.cache_info().currsize == kept >= 1
    assert made.cache_info().hits == hits + 1
    try:
        skinning.get_kernel = made.__wrapped__  # anny's own: a kernel per call
        theirs = anny_body(pose, shape, transl).vertices
    finally:
        skinning.get_kernel = made
    assert torch.equal(ours, theirs)
