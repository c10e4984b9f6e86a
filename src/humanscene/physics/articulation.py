"""Small turns at a few joints without the body model (docs/spec.md §13).

Linear blend skinning moves a vertex by its bones' transforms, weighted; a
turn at one joint moves every bone below it rigidly about the joint. So a
vertex follows a turn at joint j by its skinning weight summed over j's
subtree (the body model's ``subtree_weights``):

    v' = v + W_j(v) (R_j (v - c_j) - (v - c_j)),

applied from the deepest chosen joints up (a knee's turn, then the hip's
carrying the shin with it). This is the body model's own skinning wherever a
vertex's bones agree on where it is, and near it at a bent joint's blend
(within millimetres for the refinement's turns); the refinement's result goes
through the body model once, exactly (:func:`turned_pose`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from humanscene.body.base import subtrees
from humanscene.constants import SMPL_JOINT_NAMES, SMPL_PARENTS
from humanscene.geometry.rotations import axis_angle_to_matrix

ARTICULATED: tuple[str, ...] = (
    "left_hip", "right_hip", "left_knee", "right_knee",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
)  # fmt: skip
"""The joints to turn (``RefineConfig.articulated``, empty by default):
the legs and arms, which meet the furniture."""


@dataclass
class Articulation:
    """The joints a refinement turns and how the body follows them.

    Attributes:
        joints: (n,) their indices in ``SMPL_JOINT_NAMES``.
        weights: (V, n) each vertex's skinning weight below each joint.
        follows: (24, n) 1 where a skeleton joint is at or below each joint.
        levels: indices into the n joints, the deepest first; the joints of
            one level have disjoint subtrees.
    """

    joints: Tensor
    weights: Tensor
    follows: Tensor
    levels: list[Tensor]

    @classmethod
    def of(cls, body, names: Sequence[str] = ARTICULATED) -> Articulation:
        """For ``body`` (a :class:`~humanscene.body.BodyModel`) and the named
        joints, which must be among its pose joints."""
        unknown = [n for n in names if n not in body.pose_joints[1:]]
        if unknown:
            raise ValueError(f"not turnable joints of {body.name}: {unknown}")
        joints = torch.tensor([SMPL_JOINT_NAMES.index(n) for n in names])
        below = subtrees(SMPL_PARENTS, joints[:, None].tolist()).T  # (24, n)
        depth = below[joints].sum(1) - 1  # chosen joints above each one
        levels = [
            torch.nonzero(depth == d)[:, 0] for d in range(int(depth.max()), -1, -1)
        ] if len(names) else []  # fmt: skip
        return cls(joints, body.subtree_weights(names), below.float(), levels)


def small_turns(rotvec: Tensor) -> Tensor:
    """Rotation vectors (..., 3) to matrices (..., 3, 3) by Rodrigues' formula
    with its coefficients' Taylor series to the angle's fourth power: no
    division, smooth at zero, within 1e-6 of the exact rotation up to half a
    radian (the refinement's turns stay well inside)."""
    theta2 = rotvec.square().sum(-1)[..., None, None]
    first = 1 - theta2 / 6 * (1 - theta2 / 20)  # sin(t) / t
    second = 0.5 - theta2 / 24 * (1 - theta2 / 30)  # (1 - cos(t)) / t^2
    x, y, z = rotvec.unbind(-1)
    zero = torch.zeros_like(x)
    skew = torch.stack(
        [zero, -z, y, z, zero, -x, -y, x, zero], -1
    ).view(*rotvec.shape[:-1], 3, 3)  # fmt: skip
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device)
    return eye + first * skew + second * (skew @ skew)


def articulate(
    points: Tensor, weights: Tensor, centres: Tensor, turns: Tensor,
    levels: Sequence[Tensor],
) -> Tensor:  # fmt: skip
    """Points (P, N, 3) after turns (P, n, 3, 3) about the joints' centres
    (P, n, 3), each point following a joint by its weight (N, n); the turns
    are world-frame and apply about where the joints were before any."""
    for level in levels:
        offset = points[:, None] - centres[:, level, None]  # (P, L, N, 3)
        moved = offset @ turns[:, level].transpose(-1, -2) - offset
        points = points + (weights[:, level].T[None, :, :, None] * moved).sum(1)
    return points


def turned_pose(pose: Tensor, joints: Tensor, rotvec: Tensor) -> Tensor:
    """The pose (P, J, 3, 3) (the root's world rotation, then local joint
    rotations) whose joints ``joints`` (n,) are turned by world-frame
    rotation vectors (P, n, 3) about their centres, what
    :func:`articulate` does to the points: a joint's local rotation becomes
    ``W^T R W`` times it, W its parent's world rotation before the turns."""
    world = [pose[:, 0]]
    for k in range(1, pose.shape[1]):
        world.append(world[SMPL_PARENTS[k]] @ pose[:, k])
    turns = axis_angle_to_matrix(rotvec.to(pose))
    turned = pose.clone()
    for j, joint in enumerate(joints.tolist()):
        parent = world[SMPL_PARENTS[joint]]
        turned[:, joint] = (
            parent.transpose(-1, -2) @ turns[:, j] @ parent @ pose[:, joint]
        )
    return turned
