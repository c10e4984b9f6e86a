import math

import pytest
import torch

from humanscene.geometry import Box3D, axis_angle_to_matrix, iou_2d, iou_3d, iou_bev


def cube(x=0.0, y=0.0, z=0.0, yaw=0.0, size=(1.0, 1.0, 1.0)) -> Box3D:
    return Box3D.from_yaw(
        torch.tensor([x, y, z]), torch.tensor(size), torch.tensor(yaw)
    )


def random_boxes(n: int, rng) -> Box3D:
    return Box3D.from_yaw(
        torch.randn(n, 3, generator=rng) * 0.5,
        torch.rand(n, 3, generator=rng) + 0.2,
        (torch.rand(n, generator=rng) - 0.5) * 2 * math.pi,
    )


def test_identical_boxes_give_one_and_disjoint_zero():
    assert float(iou_3d(cube(yaw=0.3), cube(yaw=0.3))) == pytest.approx(1.0)
    assert float(iou_bev(cube(yaw=0.3), cube(yaw=0.3))) == pytest.approx(1.0)
    assert float(iou_3d(cube(), cube(x=3.0))) == 0.0
    assert float(iou_3d(cube(), cube(z=1.5))) == 0.0  # stacked, no height overlap
    assert float(iou_bev(cube(), cube(z=1.5))) == pytest.approx(1.0)


def test_unit_cube_turned_45_degrees():
    # intersection is a regular octagon of area 2(sqrt2 - 1): IoU = 1/sqrt2
    area = 2 * (math.sqrt(2) - 1)
    expected = area / (2 - area)
    assert float(iou_3d(cube(), cube(yaw=math.pi / 4))) == pytest.approx(
        expected, abs=1e-6
    )
    assert expected == pytest.approx(1 / math.sqrt(2))


def test_hand_computed_shifts():
    assert float(iou_3d(cube(), cube(x=0.5))) == pytest.approx(0.5 / 1.5)
    # half the height overlaps: 0.5 / (1 + 1 - 0.5)
    assert float(iou_3d(cube(), cube(z=0.5))) == pytest.approx(1 / 3)
    # a box inside another: volume ratio
    assert float(iou_3d(cube(size=(2, 2, 2)), cube())) == pytest.approx(1 / 8)


def test_symmetric_and_bev_bounds_3d_for_equal_heights(rng):
    a, b = random_boxes(200, rng), random_boxes(200, rng)
    assert torch.allclose(iou_3d(a, b), iou_3d(b, a), atol=1e-6)
    assert torch.allclose(iou_bev(a, b), iou_bev(b, a), atol=1e-6)
    same_height = Box3D.from_yaw(
        torch.cat([b.center[:, :2], a.center[:, 2:]], 1),
        torch.cat([b.size[:, :2], a.size[:, 2:]], 1),
        b.yaw,
    )
    assert (iou_bev(a, same_height) >= iou_3d(a, same_height) - 1e-6).all()
    assert ((iou_3d(a, b) >= 0) & (iou_3d(a, b) <= 1)).all()


def test_pairwise_by_broadcasting(rng):
    a, b = random_boxes(3, rng), random_boxes(4, rng)
    table = iou_3d(a[:, None], b[None])
    assert table.shape == (3, 4)
    assert float(table[2, 1]) == pytest.approx(float(iou_3d(a[2], b[1])))


def test_tilted_boxes_are_refused():
    tilted = Box3D(
        torch.zeros(3), torch.ones(3), axis_angle_to_matrix(torch.tensor([0.3, 0, 0]))
    )
    with pytest.raises(ValueError, match="gravity-aligned"):
        iou_3d(tilted, cube())


def test_iou_2d_hand_computed():
    a = torch.tensor([0.0, 0, 10, 10])
    assert float(iou_2d(a, a)) == 1.0
    assert float(iou_2d(a, torch.tensor([5.0, 0, 15, 10]))) == pytest.approx(50 / 150)
    assert float(iou_2d(a, torch.tensor([20.0, 20, 30, 30]))) == 0.0
    assert iou_2d(a[None].repeat(3, 1), a).shape == (3,)
