"""HumanNet's loss terms (docs/spec.md §7), unweighted; the trainer applies the paper's
weights (vertices 1, pose 1, shape 0.1, 2D 5, 3D 5, total x 60), and two
extensions: a root-translation term (weight 0 in the paper) and the heading
bins' cross-entropy (with ``model.heading_bins``; the paper has no bins)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor
from torch.nn.functional import (
    binary_cross_entropy_with_logits,
    cross_entropy,
    l1_loss,
    mse_loss,
)

# 2D joints count where the truth lies within the crop grown by half (crop
# coordinates, [-1, 1] is the crop); a portrait's feet, metres below the
# frame, would otherwise dominate. Predictions are clamped to +-KEYPOINT_CLAMP.
KEYPOINT_REACH = 1.5
KEYPOINT_CLAMP = 4.0


@dataclass
class HumanLossTerms:
    """Each term averaged over people (and joints, vertices, coordinates)."""

    vertices: Tensor
    pose: Tensor
    shape: Tensor
    keypoints2d: Tensor
    joints3d: Tensor
    translation: Tensor
    heading: Tensor
    contact: Tensor
    penetration: Tensor
    """Zero here; set with the physical terms (:mod:`humanscene.losses.physical`)."""
    touch: Tensor


def root_relative(points: Tensor, joints: Tensor) -> Tensor:
    """Points (B, N, 3) relative to the root joint ``joints[:, 0]``."""
    return points - joints[:, :1]


def body_frame(points: Tensor, joints: Tensor, rotation: Tensor) -> Tensor:
    """Points (B, N, 3) relative to the root joint, in the root's own axes:
    ``rotation`` (B, 3, 3) turns those axes into the points' frame."""
    return root_relative(points, joints) @ rotation


def human_loss_terms(
    pred_vertices: Tensor,
    pred_joints: Tensor,
    pred_pose: Tensor,
    pred_shape: Tensor,
    pred_keypoints: Tensor,
    gt_vertices: Tensor,
    gt_joints: Tensor,
    gt_pose: Tensor,
    gt_shape: Tensor,
    gt_keypoints: Tensor,
    pred_root: Tensor,
    gt_root: Tensor,
    heading_logits: Tensor | None = None,
    gt_heading: Tensor | None = None,
    contact_logits: Tensor | None = None,
    gt_contact: Tensor | None = None,
) -> HumanLossTerms:
    """The terms: the paper's five, then the translation, heading and contact
    terms.

    Vertices and 3D joints are compared root-relative in the camera frame
    (L2); poses as rotation matrices (L2), shapes L1; 2D joints are the full
    perspective projections mapped into the crop's [-1, 1] coordinates (L2,
    :func:`keypoint_loss`: only joints whose truth lies near the crop, a
    deviation from the paper's all-joint term);
    the translation term is the L1 distance (m) of the camera-frame root
    joints ``pred_root``, ``gt_root`` (B, 3); the heading term the
    cross-entropy of the heading bins' logits (B, bins) against the true bins
    (B,), zero without them; the contact term the binary cross-entropy of the
    contact segments' logits (B, 7) against the truth (B, 7; -1 unknown,
    left out), zero without them.
    """
    heading = pred_root.new_zeros(())
    if heading_logits is not None and gt_heading is not None:
        heading = cross_entropy(heading_logits.float(), gt_heading)
    return HumanLossTerms(
        vertices=mse_loss(
            root_relative(pred_vertices, pred_joints),
            root_relative(gt_vertices, gt_joints),
        ),
        pose=mse_loss(pred_pose, gt_pose),
        shape=l1_loss(pred_shape, gt_shape),
        keypoints2d=keypoint_loss(pred_keypoints, gt_keypoints),
        joints3d=mse_loss(
            root_relative(pred_joints, pred_joints),
            root_relative(gt_joints, gt_joints),
        ),
        translation=l1_loss(pred_root, gt_root),
        heading=heading,
        contact=contact_loss(contact_logits, gt_contact, pred_root),
        penetration=pred_root.new_zeros(()),
        touch=pred_root.new_zeros(()),
    )


def contact_loss(logits: Tensor | None, truth: Tensor | None, like: Tensor) -> Tensor:
    """Binary cross-entropy over the known (>= 0) contact labels; zero (on
    ``like``'s device) without logits or labels."""
    if logits is None or truth is None or not (truth >= 0).any():
        return like.new_zeros(())
    known = truth >= 0
    return binary_cross_entropy_with_logits(logits.float()[known], truth[known].float())


def keypoint_loss(pred: Tensor, truth: Tensor) -> Tensor:
    """Mean squared error of 2D joints (B, J, 2) in crop coordinates over the
    joints whose truth lies within ``KEYPOINT_REACH`` of the crop's centre
    (each coordinate), predictions clamped to ``KEYPOINT_CLAMP``; zero when
    none does."""
    near = (truth.abs() <= KEYPOINT_REACH).all(dim=-1, keepdim=True)
    counted = near.expand_as(pred)
    error = (pred.clamp(-KEYPOINT_CLAMP, KEYPOINT_CLAMP) - truth) ** 2
    error = torch.where(counted, error, torch.zeros_like(error))
    return error.sum() / counted.sum().clamp(min=1)
