"""SMPL and SMPL-X (licensed model files the user provides) via the smplx package.

SMPL's own canonical frame is y up, facing +z. To share the canonical frame of
:class:`BodyModel` (z up, facing -y) the body is turned by ``C = Rx(+90°)``:
``pose[0] = R_world @ C^T`` where ``R_world`` is SMPL's global orientation in the
world frame, and local joint rotations are conjugated, ``pose[j] = C R_j C^T``.
:func:`pose_from_smpl` and :func:`pose_to_smpl` convert.
"""

from __future__ import annotations

import json
import math
import pickle
import zipfile
from collections.abc import Sequence
from pathlib import Path

import smplx
import torch
from torch import Tensor, nn

from humanscene.body.base import BodyOutput, subtrees
from humanscene.constants import CONTACT_SEGMENTS, SMPL_JOINT_NAMES
from humanscene.errors import InputError
from humanscene.geometry.rotations import rotation_x

# SMPL-X joints standing in for SMPL's hand joints (the middle-finger knuckles).
_SMPLX_HAND_JOINTS = (28, 43)
_FILE_PREFIX = {"smpl": "SMPL", "smplx": "SMPLX"}
_CANONICAL = rotation_x(torch.tensor(math.pi / 2, dtype=torch.float64)).float()


def pose_from_smpl(global_orient: Tensor, body_pose: Tensor) -> Tensor:
    """SMPL-convention rotations to this package's canonical pose.

    Args:
        global_orient: (B, 3, 3) SMPL global orientation (in the target frame).
        body_pose: (B, J-1, 3, 3) SMPL local joint rotations.

    Returns:
        (B, J, 3, 3) pose for :class:`SmplxBody`.
    """
    c = _CANONICAL.to(body_pose)
    root = global_orient @ c.T
    return torch.cat([root[:, None], c @ body_pose @ c.T], dim=1)


def pose_to_smpl(pose: Tensor) -> tuple[Tensor, Tensor]:
    """Inverse of :func:`pose_from_smpl`: (B, J, 3, 3) -> global_orient, body_pose."""
    c = _CANONICAL.to(pose)
    return pose[:, 0] @ c, c.T @ pose[:, 1:] @ c


def find_model_file(model_path: str | Path, model_type: str, gender: str) -> Path:
    """The model file for a type and gender, from a file or a models folder.

    A folder may hold ``<TYPE>_<GENDER>.pkl|npz`` itself or in a ``smpl/`` or
    ``smplx/`` subfolder (the layout of the smplx package).
    """
    path = Path(model_path).expanduser()
    if path.is_file():
        return path
    stem = f"{_FILE_PREFIX[model_type]}_{gender.upper()}"
    tried = [
        folder / f"{stem}.{ext}"
        for folder in (path / model_type, path)
        for ext in ("npz", "pkl")
    ]
    for candidate in tried:
        if candidate.is_file():
            return candidate
    raise InputError(
        f"no {model_type.upper()} model file found in {path} (looked for "
        f"{', '.join(str(t) for t in tried)}). {model_type.upper()} is licensed: "
        f"download it from https://{'smpl-x' if model_type == 'smplx' else 'smpl'}"
        ".is.tue.mpg.de and pass its folder, or use the open body model 'anny'"
    )


def load_prox_segments(folder: str | Path, num_vertices: int) -> dict[str, Tensor]:
    """PROX ``body_segments/<name>.json`` files (``verts_ind``) as index tensors."""
    folder = Path(folder).expanduser()
    segments = {}
    for name in CONTACT_SEGMENTS:
        path = folder / f"{name}.json"
        try:
            indices = torch.tensor(json.loads(path.read_text())["verts_ind"])
        except FileNotFoundError:
            raise InputError(
                f"{path}: missing; pass PROX's body_segments folder"
            ) from None
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(
                f"{path}: expected a JSON object with a 'verts_ind' list ({error})"
            ) from None
        if indices.dim() != 1 or indices.min() < 0 or indices.max() >= num_vertices:
            raise InputError(
                f"{path}: verts_ind must index the model's {num_vertices} vertices"
            )
        segments[name] = indices.long()
    return segments


class SmplxBody(nn.Module):
    """SMPL (24 pose joints, 10 betas) or SMPL-X (22 pose joints: root and body;
    hands, jaw and eyes at rest) behind the :class:`BodyModel` protocol.

    Args:
        model_path: a model file, or a folder holding it (see
            :func:`find_model_file`).
        model_type: ``"smpl"`` or ``"smplx"``.
        gender: ``"neutral"``, ``"male"`` or ``"female"``.
        num_betas: number of shape parameters.
        segments_dir: folder of PROX-style ``<segment>.json`` files; needed only
            where contact segments are used.
    """

    def __init__(
        self,
        model_path: str | Path,
        model_type: str = "smplx",
        gender: str = "neutral",
        num_betas: int = 10,
        segments_dir: str | Path | None = None,
    ) -> None:
        super().__init__()
        if model_type not in _FILE_PREFIX:
            raise InputError(
                f"model_type must be 'smpl' or 'smplx'; got {model_type!r}"
            )
        path = find_model_file(model_path, model_type, gender)
        layer_cls = smplx.SMPLLayer if model_type == "smpl" else smplx.SMPLXLayer
        kwargs = {"ext": path.suffix[1:]} if model_type == "smplx" else {}
        try:
            self.layer = layer_cls(
                str(path), gender=gender, num_betas=num_betas, **kwargs
            )
        except (
            OSError,
            EOFError,
            KeyError,
            ValueError,
            TypeError,
            AttributeError,
            pickle.UnpicklingError,
            zipfile.BadZipFile,
        ) as error:
            raise InputError(
                f"{path}: not a readable {model_type.upper()} model file ({error})"
            ) from None
        self.name = model_type
        num_pose = 24 if model_type == "smpl" else 22
        self.pose_joints = SMPL_JOINT_NAMES[:num_pose]
        self.shape_dim = self.layer.num_betas
        joint_ids = list(range(num_pose)) + (
            [] if model_type == "smpl" else list(_SMPLX_HAND_JOINTS)
        )
        self.register_buffer("joint_ids", torch.tensor(joint_ids), persistent=False)
        self.register_buffer("faces", self.layer.faces_tensor.long(), persistent=False)
        self.register_buffer("canonical", _CANONICAL.clone(), persistent=False)
        self._segments_dir = segments_dir
        self._segments: dict[str, Tensor] | None = None

    @property
    def num_vertices(self) -> int:
        return self.layer.v_template.shape[0]

    @property
    def segments(self) -> dict[str, Tensor]:
        if self._segments is None:
            if self._segments_dir is None:
                raise InputError(
                    f"{self.name.upper()} contact segments are not bundled: pass "
                    "segments_dir=<PROX body_segments folder> to the body model"
                )
            self._segments = load_prox_segments(self._segments_dir, self.num_vertices)
        return self._segments

    def mean_shape(self) -> Tensor:
        return torch.zeros(self.shape_dim, device=self.faces.device)

    def subtree_weights(self, joints: Sequence[str]) -> Tensor:
        below = subtrees(
            self.layer.parents.tolist(), [[SMPL_JOINT_NAMES.index(j)] for j in joints]
        )
        return self.layer.lbs_weights.float() @ below.T.float()

    def forward(self, pose: Tensor, shape: Tensor, transl: Tensor) -> BodyOutput:
        """Pose the body.

        Args:
            pose: (B, J, 3, 3), J = 24 (SMPL) or 22 (SMPL-X), canonical frame.
            shape: (B, S) betas.
            transl: (B, 3) world position of the root joint.

        Returns:
            BodyOutput with vertices (B, V, 3) and joints (B, 24, 3).
        """
        batch = pose.shape[0]
        if pose.shape[1:] != (len(self.pose_joints), 3, 3):
            raise ValueError(
                f"{self.name} pose must be (B, {len(self.pose_joints)}, 3, 3); "
                f"got {tuple(pose.shape)}"
            )
        dtype = self.layer.v_template.dtype
        pose, shape, transl = pose.to(dtype), shape.to(dtype), transl.to(dtype)
        c = self.canonical.to(dtype)
        eye = torch.eye(3, dtype=dtype, device=pose.device).expand(batch, 1, 3, 3)
        local = self.layer(
            betas=shape.expand(batch, -1),
            global_orient=eye,
            body_pose=c.T @ pose[:, 1:] @ c,
        )
        root = local.joints[:, :1]
        world_rotation = pose[:, 0] @ c  # SMPL frame -> world

        def to_world(points: Tensor) -> Tensor:
            return (points - root) @ world_rotation.transpose(-1, -2) + transl[:, None]

        return BodyOutput(
            vertices=to_world(local.vertices),
            joints=to_world(local.joints[:, self.joint_ids]),
        )


def human_from_smpl(
    body: SmplxBody,
    global_orient: Tensor,
    body_pose: Tensor,
    betas: Tensor,
    transl: Tensor,
    world_from_frame: Tensor,
) -> tuple[Tensor, Tensor]:
    """Our ``(pose, transl)`` for SMPL/SMPL-X parameters given in another frame.

    SMPL places a body as ``R (v - j0) + j0 + transl`` with ``j0`` the shaped
    root joint; we keep the root's position instead. PROX fits, for example,
    are in the colour camera's frame: pass its ``cam2world``.

    Args:
        global_orient: (3, 3) SMPL global orientation in that frame.
        body_pose: (J-1, 3, 3) SMPL local joint rotations.
        betas: (S,). transl: (3,) SMPL translation in that frame.
        world_from_frame: (4, 4) from that frame to the world.

    Returns:
        pose (J, 3, 3) and transl (3,), world frame.
    """
    rotation, offset = world_from_frame[:3, :3], world_from_frame[:3, 3]
    with torch.no_grad():
        root = body.layer(betas=betas[None].to(body.layer.v_template.dtype)).joints[
            0, 0
        ]
    pose = pose_from_smpl((rotation @ global_orient)[None], body_pose[None])[0]
    return pose, rotation @ (root.to(transl) + transl) + offset
