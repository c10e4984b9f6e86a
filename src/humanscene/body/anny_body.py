"""The open body model anny (Apache-2.0 code, CC0 assets), driven like SMPL.

anny has 104 bones. We drive the 24 that correspond to SMPL's joints (docs/spec.md §8)
and leave the others at rest; the shape is anny's 6 phenotype values in [0, 1]
(``gender, age, muscle, weight, height, proportions``). anny is z up, faces -y
and is in metres, which is the canonical frame of :class:`BodyModel`.

Two joints drive several bones with one rotation, so that they bend what the
SMPL joint bends: the SMPL foot joint turns the five first toe bones (its
position is the middle toe's), the SMPL hand joint the four first finger bones
of the fingers (position: the middle finger's; the thumb stays at rest).

anny's model data is built once per machine (:mod:`humanscene.body.anny_data`).
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Sequence

import torch
from torch import Tensor, nn

from humanscene.body.anny_data import anny_model
from humanscene.body.base import BodyOutput, subtrees
from humanscene.body.segments import load_segments
from humanscene.constants import SMPL_JOINT_NAMES
from humanscene.quiet import native_stderr_silenced

# SMPL joint -> the anny bones its rotation drives; the first bone's head is
# the joint's position.
ANNY_JOINT_BONES: dict[str, tuple[str, ...]] = {
    "pelvis": ("root",),
    "left_hip": ("upperleg01.L",),
    "right_hip": ("upperleg01.R",),
    "spine1": ("spine04",),
    "left_knee": ("lowerleg01.L",),
    "right_knee": ("lowerleg01.R",),
    "spine2": ("spine02",),
    "left_ankle": ("foot.L",),
    "right_ankle": ("foot.R",),
    "spine3": ("spine01",),
    "left_foot": tuple(f"toe{i}-1.L" for i in (3, 1, 2, 4, 5)),
    "right_foot": tuple(f"toe{i}-1.R" for i in (3, 1, 2, 4, 5)),
    "neck": ("neck01",),
    "left_collar": ("clavicle.L",),
    "right_collar": ("clavicle.R",),
    "head": ("head",),
    "left_shoulder": ("upperarm01.L",),
    "right_shoulder": ("upperarm01.R",),
    "left_elbow": ("lowerarm01.L",),
    "right_elbow": ("lowerarm01.R",),
    "left_wrist": ("wrist.L",),
    "right_wrist": ("wrist.R",),
    "left_hand": tuple(f"finger{i}-1.L" for i in (3, 2, 4, 5)),
    "right_hand": tuple(f"finger{i}-1.R" for i in (3, 2, 4, 5)),
}
ANNY_PHENOTYPES = ("gender", "age", "muscle", "weight", "height", "proportions")


def _quiet_warp() -> None:
    """Initialise warp (anny's fast skinning) without its start-up chatter,
    its skinning kernel made once (:func:`_kernel_once`).

    The banner goes by the log level; on machines without a CUDA driver warp's
    native code also prints a "could not load the CUDA driver" notice on
    stderr, which is silenced for the import only.
    """
    try:
        import warp
    except ImportError:
        return
    warp.config.log_level = max(warp.config.log_level, warp.LOG_WARNING)
    cuda = torch.cuda.is_available()
    with contextlib.nullcontext() if cuda else native_stderr_silenced():
        import anny.skinning.warp_skinning as skinning
    _kernel_once(skinning)


def _kernel_once(skinning) -> None:
    """anny (0.6) builds its warp skinning kernel anew in every forward
    (``get_kernel``: a quarter of a one-person forward on the CPU, 2 of
    9.5 ms); its arguments (bone count, warp dtypes) are hashable and the
    kernel depends on them alone, so one per set of them is kept."""
    if not hasattr(skinning.get_kernel, "cache_info"):
        skinning.get_kernel = functools.cache(skinning.get_kernel)


class AnnyBody(nn.Module):
    """anny behind the :class:`BodyModel` protocol.

    Args:
        skinning: anny's skinning method, ``"warp_lbs"`` (default when
            warp-lang is installed) or ``"lbs"``.
    """

    name = "anny"
    pose_joints = SMPL_JOINT_NAMES
    shape_dim = len(ANNY_PHENOTYPES)

    def __init__(self, skinning: str | None = None) -> None:
        super().__init__()
        _quiet_warp()
        self.model = anny_model(skinning)
        if tuple(self.model.phenotype_labels) != ANNY_PHENOTYPES:
            raise RuntimeError(
                f"unexpected anny phenotypes {self.model.phenotype_labels}"
            )
        labels = list(self.model.bone_labels)
        # Each of the 104 bones reads its rotation from this index into
        # [pose joints..., identity].
        bone_source = torch.full((len(labels),), len(SMPL_JOINT_NAMES))
        for j, joint in enumerate(SMPL_JOINT_NAMES):
            for bone in ANNY_JOINT_BONES[joint]:
                bone_source[labels.index(bone)] = j
        self.register_buffer("bone_source", bone_source, persistent=False)
        joint_bone = [labels.index(ANNY_JOINT_BONES[j][0]) for j in SMPL_JOINT_NAMES]
        self.register_buffer("joint_bone", torch.tensor(joint_bone), persistent=False)
        self.register_buffer("faces", self.model.faces.long().clone(), persistent=False)
        self.segments = load_segments("anny", len(self.model.template_vertices))

    @property
    def num_vertices(self) -> int:
        return len(self.model.template_vertices)

    def mean_shape(self) -> Tensor:
        return torch.full((self.shape_dim,), 0.5, device=self.faces.device)

    def subtree_weights(self, joints: Sequence[str]) -> Tensor:
        labels = list(self.model.bone_labels)
        below = subtrees(
            self.model.bone_parents,
            [[labels.index(bone) for bone in ANNY_JOINT_BONES[j]] for j in joints],
        )
        indices = self.model.vertex_bone_indices.long()
        weights = self.model.vertex_bone_weights.float()
        return (weights[:, None] * below[:, indices].permute(1, 0, 2)).sum(-1)

    def forward(self, pose: Tensor, shape: Tensor, transl: Tensor) -> BodyOutput:
        """Pose the body.

        Args:
            pose: (B, 24, 3, 3) rotations; ``pose[:, 0]`` the root's world rotation.
            shape: (B, 6) or (1, 6) phenotype values in [0, 1].
            transl: (B, 3) world position of the root (pelvis).

        Returns:
            BodyOutput with vertices (B, 13718, 3) and joints (B, 24, 3).
        """
        batch = pose.shape[0]
        if pose.shape[1:] != (len(SMPL_JOINT_NAMES), 3, 3):
            raise ValueError(
                f"anny pose must be (B, 24, 3, 3); got {tuple(pose.shape)}"
            )
        dtype = self.model.dtype
        pose, transl, shape = pose.to(dtype), transl.to(dtype), shape.to(dtype)
        eye = torch.eye(3, dtype=dtype, device=pose.device).expand(batch, 1, 3, 3)
        rotations = torch.cat([pose, eye], dim=1)[:, self.bone_source]
        translations = torch.zeros(
            batch, rotations.shape[1], 3, 1, dtype=dtype, device=pose.device
        )
        translations = torch.cat([transl[:, None, :, None], translations[:, 1:]], 1)
        bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=dtype, device=pose.device)
        deltas = torch.cat(
            [
                torch.cat([rotations, translations], dim=-1),
                bottom.expand(batch, rotations.shape[1], 1, 4),
            ],
            dim=-2,
        )
        out = self.model(deltas, shape)
        joints = out["bone_poses"][:, self.joint_bone, :3, 3]
        return BodyOutput(vertices=out["vertices"], joints=joints)
