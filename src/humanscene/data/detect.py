"""People in a photo, found with mediapipe's pose model (the ``detect`` extra).

``pip install .[detect]`` adds mediapipe 0.10.21, the last release whose wheel
ships its pose models (no download at run time). Its single-person pose model
gives 33 landmarks and a person mask; the person's box holds both (see
:func:`_box`). Furniture boxes still come from a detections file.
"""

from __future__ import annotations

import numpy as np
import torch

from humanscene.data.detections import Detection
from humanscene.errors import InputError

MASK_THRESHOLD = 0.5
INSTALL = (
    "pip install --no-deps mediapipe==0.10.21 absl-py attrs flatbuffers (the "
    "humanscene[detect] extra; without --no-deps pip downgrades numpy and protobuf)"
)


def detect_person(image: np.ndarray) -> Detection | None:
    """The most prominent person in an (H, W, 3) uint8 RGB image, with its box,
    mask and 33 keypoints (pixels, visibility), or None when there is nobody."""
    try:
        from mediapipe.python.solutions.pose import Pose
    except ImportError:
        raise InputError(f"finding people needs mediapipe: {INSTALL}") from None
    height, width = image.shape[:2]
    with Pose(
        static_image_mode=True, model_complexity=1, enable_segmentation=True
    ) as pose:
        result = pose.process(np.ascontiguousarray(image))
    if result.pose_landmarks is None:
        return None
    keypoints = torch.tensor(
        [
            [p.x * width, p.y * height, p.visibility]
            for p in result.pose_landmarks.landmark
        ]
    )
    mask = None
    if result.segmentation_mask is not None:
        mask = torch.from_numpy(result.segmentation_mask > MASK_THRESHOLD)
    box = _box(mask, keypoints, width, height)
    if box is None:
        return None
    return Detection("person", box, mask, keypoints)


def _box(mask, keypoints, width: int, height: int):
    """The box of the mask and of all 33 landmarks: mediapipe places the ones
    outside the photo too, so a person cut off by the frame gets a box of
    their whole body (it may reach past the image, as CLIFF's boxes do)."""
    boxes = [torch.cat([keypoints[:, :2].amin(0), keypoints[:, :2].amax(0)])]
    if mask is not None and mask.any():
        ys, xs = torch.nonzero(mask, as_tuple=True)
        boxes.append(torch.stack([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]))
    boxes = torch.stack(boxes).float()
    box = torch.cat([boxes[:, :2].amin(0), boxes[:, 2:].amax(0)])
    inside = box[2] > 0 and box[3] > 0 and box[0] < width and box[1] < height
    return box if inside and (box[2:] > box[:2]).all() else None
