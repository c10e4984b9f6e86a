"""The body-model protocol every backend follows (docs/spec.md §8)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch
from torch import Tensor


@dataclass
class BodyOutput:
    """What a body model returns.

    Attributes:
        vertices: (B, V, 3) mesh vertices in the world frame, metres.
        joints: (B, 24, 3) the 24 SMPL joints (``constants.SMPL_JOINT_NAMES``).
    """

    vertices: Tensor
    joints: Tensor


def subtrees(parents: Sequence[int], roots: Sequence[Sequence[int]]) -> Tensor:
    """(len(roots), len(parents)) bool: the nodes of a tree at or below any
    of each row's roots; ``parents[k]`` is node k's parent (-1 for the
    root), and parents come before their children."""
    below = torch.zeros(len(roots), len(parents), dtype=torch.bool)
    for row, nodes in enumerate(roots):
        below[row, list(nodes)] = True
    for node, parent in enumerate(parents):
        if parent >= 0:
            below[:, node] |= below[:, parent]
    return below


@runtime_checkable
class BodyModel(Protocol):
    """A parametric body model.

    Canonical frame, shared by every backend: with ``pose`` all identity the body
    stands upright along +z, faces -y (its left is +x), and its root joint
    (pelvis) sits at ``transl``. ``pose[:, 0]`` rotates the whole body about
    the root; ``pose[:, j]`` for j > 0 are local joint rotations in axes aligned
    with that canonical frame (as SMPL's).

    Attributes:
        name: ``"anny"``, ``"smpl"`` or ``"smplx"``.
        pose_joints: names of the J pose joints; ``pose_joints[0]`` is the root.
        shape_dim: S, the number of shape parameters.
        faces: (F, 3) int64 triangles.
        segments: the 7 contact segments (``constants.CONTACT_SEGMENTS``) as
            int64 vertex-index tensors.
    """

    name: str
    pose_joints: tuple[str, ...]
    shape_dim: int
    faces: Tensor
    segments: dict[str, Tensor]

    def __call__(self, pose: Tensor, shape: Tensor, transl: Tensor) -> BodyOutput:
        """Pose the body.

        Args:
            pose: (B, J, 3, 3) rotation matrices.
            shape: (B, S) shape parameters.
            transl: (B, 3) world position of the root joint.
        """
        ...

    def mean_shape(self) -> Tensor:
        """(S,) the average body's shape parameters."""
        ...

    def subtree_weights(self, joints: Sequence[str]) -> Tensor:
        """(V, len(joints)): each vertex's skinning weight summed over the
        bones a joint's rotation moves (the joint's and all below it): how
        much of a small turn at that joint a vertex follows."""
        ...
