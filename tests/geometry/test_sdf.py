import math

import pytest
import torch
import trimesh

from humanscene.geometry import (
    Box3D,
    box_distance_below,
    box_signed_distance,
    mesh_distance_below,
    mesh_signed_distance,
    raised_box_signed_distance,
    rotation_z,
)


def unit_cube(yaw=0.0, center=(0.0, 0.0, 0.0)) -> Box3D:
    return Box3D.from_yaw(
        torch.tensor([center], dtype=torch.float64),
        torch.ones(1, 3, dtype=torch.float64),
        torch.tensor([yaw], dtype=torch.float64),
    )


def test_box_distance_hand_computed():
    points = torch.tensor(
        [[0.0, 0, 0], [1, 0, 0], [1, 1, 1], [0.3, 0, 0]], dtype=torch.float64
    )
    distance = box_signed_distance(points, unit_cube())[:, 0]
    assert torch.allclose(
        distance, torch.tensor([-0.5, 0.5, math.sqrt(3) / 2, -0.2], dtype=torch.float64)
    )


def test_box_distance_follows_the_rotation():
    # a cube turned 45 degrees reaches sqrt(2)/2 along x
    distance = box_signed_distance(
        torch.tensor([[1.0, 0, 0]], dtype=torch.float64), unit_cube(math.pi / 4)
    )
    assert float(distance) == pytest.approx(1 - math.sqrt(2) / 2)


def test_box_distance_is_batched_and_differentiable(rng):
    points = torch.randn(2, 10, 3, generator=rng, requires_grad=True)
    boxes = Box3D.from_yaw(
        torch.zeros(2, 4, 3), torch.ones(2, 4, 3), torch.zeros(2, 4).requires_grad_()
    )
    distance = box_signed_distance(points, boxes)
    assert distance.shape == (2, 10, 4)
    distance.sum().backward()
    assert torch.isfinite(points.grad).all()


def test_one_box_list_takes_the_matrix_product_path_with_the_same_result(rng):
    points = torch.randn(50, 3, generator=rng, dtype=torch.float64)
    boxes = Box3D.from_yaw(
        torch.randn(6, 3, generator=rng, dtype=torch.float64),
        torch.rand(6, 3, generator=rng, dtype=torch.float64) + 0.2,
        torch.rand(6, generator=rng, dtype=torch.float64) * 6,
    )
    fast = box_signed_distance(points, boxes)
    general = box_signed_distance(points[None], boxes[None])[0]  # the batched path
    assert torch.allclose(fast, general, atol=1e-12)


def test_mesh_distance_matches_the_analytic_box(rng):
    points = (torch.rand(2000, 3, generator=rng, dtype=torch.float64) - 0.5) * 2
    box = Box3D.from_yaw(
        torch.tensor([[0.1, -0.2, 0.3]], dtype=torch.float64),
        torch.tensor([[0.8, 0.5, 0.3]], dtype=torch.float64),
        torch.tensor([0.7], dtype=torch.float64),
    )
    mesh = trimesh.creation.box(extents=[0.8, 0.5, 0.3])
    transform = torch.eye(4, dtype=torch.float64)
    transform[:3, :3], transform[:3, 3] = box.rotation[0], box.center[0]
    mesh.apply_transform(transform.numpy())
    from_mesh = mesh_signed_distance(points, mesh.vertices, mesh.faces)
    assert torch.allclose(from_mesh, box_signed_distance(points, box)[:, 0], atol=1e-9)


def test_mesh_sign_is_right_inside_overlapping_parts():
    parts = trimesh.util.concatenate(
        [
            trimesh.creation.box(extents=[1, 1, 1]),
            trimesh.creation.box(extents=[1, 1, 1]).apply_translation([0.5, 0, 0]),
        ]
    )
    points = torch.tensor([[0.25, 0, 0], [0.9, 0, 0], [1.2, 0, 0]], dtype=torch.float64)
    distance = mesh_signed_distance(points, parts.vertices, parts.faces)
    assert (distance[:2] < 0).all() and distance[2] == pytest.approx(0.2)


def test_distance_below_boxes_and_meshes():
    boxes = Box3D.from_yaw(
        torch.tensor([[0.0, 0, 0.25], [3, 0, 0.5]], dtype=torch.float64),
        torch.tensor([[1.0, 1, 0.5], [1, 1, 1]], dtype=torch.float64),
        torch.tensor([0.3, 0.0], dtype=torch.float64),
    )
    points = torch.tensor(
        [[0.0, 0, 1.0], [0, 0, 0.2], [3, 0, 1.5], [10, 0, 1]], dtype=torch.float64
    )
    below = box_distance_below(points, boxes)
    assert below[0, 0] == pytest.approx(0.5) and below[1, 0] == 0.0
    assert below[2, 1] == pytest.approx(0.5)
    assert math.isinf(below[3].min())
    mesh = trimesh.creation.box(extents=[1, 1, 0.5]).apply_translation([0, 0, 0.25])
    from_mesh = mesh_distance_below(points[[0, 3]], mesh.vertices, mesh.faces)
    assert from_mesh[0] == pytest.approx(0.5) and math.isinf(from_mesh[1])


def test_raised_points_take_the_distances_of_moved_points(rng):
    points = torch.randn(40, 3, generator=rng)
    boxes = Box3D(
        torch.randn(5, 3, generator=rng) * 0.5,
        torch.rand(5, 3, generator=rng) + 0.1,
        rotation_z(torch.randn(5, generator=rng)),
    )
    rises = torch.linspace(-0.5, 0.5, 7)
    expected = torch.stack(
        [box_signed_distance(points + torch.tensor([0.0, 0, r]), boxes) for r in rises]
    )
    got = raised_box_signed_distance(points, boxes, rises)
    assert got.shape == (7, 40, 5)
    assert torch.allclose(got, expected, atol=1e-5)
    assert (got < 0).any() and (got > 0).any()  # inside and outside both seen
