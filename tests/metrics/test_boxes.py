import math

import pytest
import torch

from humanscene.geometry import Box3D
from humanscene.metrics.boxes import box_errors, image_boxes


def test_box_errors_hand_computed():
    gt = Box3D.from_yaw(
        torch.tensor([[0.0, 0, 0.5]]), torch.ones(1, 3), torch.tensor([0.0])
    )
    pred = Box3D.from_yaw(
        torch.tensor([[0.5, 0, 0.5]]),
        torch.tensor([[1.0, 1, 1.3]]),
        torch.tensor([math.pi - 0.1]),
    )
    errors = box_errors(pred, gt)
    assert float(errors["center_error"]) == pytest.approx(0.5)
    assert float(errors["size_error"]) == pytest.approx(0.1)
    assert float(errors["yaw_error"]) == pytest.approx(
        180 - math.degrees(0.1), abs=1e-3
    )
    assert 0 < float(errors["iou3d"]) < float(errors["iou_bev"]) < 1


def test_image_boxes():
    k = torch.tensor([[100.0, 0, 50], [0, 100, 50], [0, 0, 1]])
    box = Box3D.from_yaw(
        torch.tensor([[0.0, 0, 2]]),
        torch.tensor([[0.5, 0.5, 0.5]]),
        torch.tensor([0.0]),
    )
    drawn = image_boxes(box, k, torch.eye(4), 100, 100)[0]
    # the near face at z = 1.75 spans +-0.25 m: +-14.3 px around the centre
    assert torch.allclose(
        drawn,
        torch.tensor([50 - 100 / 7, 50 - 100 / 7, 50 + 100 / 7, 50 + 100 / 7]),
        atol=1e-3,
    )
