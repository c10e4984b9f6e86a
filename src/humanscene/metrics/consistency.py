"""Consistency of a reconstructed person with what BlazePose sees in the
photo: a confidence signal on photos with no 3D truth.

- ``keypoint_error``: the mean image distance between the body's projected
  joints and BlazePose's keypoints (the 12 limb landmarks it sees with
  visibility >= 0.5: shoulders, elbows, wrists, hips, knees, ankles), over the
  longer side of the person's box.
- ``mask_iou``: the IoU of the body's rendered silhouette with BlazePose's
  person mask.
"""

from __future__ import annotations

import torch
from torch import Tensor

from humanscene.geometry.boxes2d import box_size
from humanscene.geometry.transforms import project

# BlazePose landmark -> SMPL joint (constants.SMPL_JOINT_NAMES order)
BLAZEPOSE_TO_SMPL = {
    11: 16, 12: 17, 13: 18, 14: 19, 15: 20, 16: 21,  # shoulders, elbows, wrists
    23: 1, 24: 2, 25: 4, 26: 5, 27: 7, 28: 8,  # hips, knees, ankles
}  # fmt: skip
MIN_VISIBILITY = 0.5
MIN_DEPTH = 0.05  # metres


def keypoint_error(
    joints_cam: Tensor, K: Tensor, keypoints: Tensor, box: Tensor
) -> float | None:
    """Mean 2D distance over the box's longer side between joints (24, 3)
    (camera frame) projected by ``K`` and the matching BlazePose keypoints
    (33, 3); None when it sees none of them."""
    landmarks = torch.tensor(list(BLAZEPOSE_TO_SMPL))
    seen = keypoints[landmarks, 2] >= MIN_VISIBILITY
    if not seen.any():
        return None
    joints = joints_cam[torch.tensor(list(BLAZEPOSE_TO_SMPL.values()))].float()
    joints = torch.cat([joints[:, :2], joints[:, 2:].clamp_min(MIN_DEPTH)], dim=1)
    pixels = project(joints, K.float())
    distance = (pixels - keypoints[landmarks, :2].float()).norm(dim=1)[seen]
    return float(distance.mean() / box_size(box[None].float()).amax())


def mask_iou(silhouette: Tensor, mask: Tensor) -> float | None:
    """IoU of the body's rendered silhouette (H, W) with a person mask
    (H, W); None for an empty mask."""
    if not mask.any():
        return None
    union = (silhouette | mask).sum()
    return float((silhouette & mask).sum() / union)
