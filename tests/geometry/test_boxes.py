import math

import pytest
import torch

from humanscene.geometry import Box3D, axis_angle_to_matrix, rotation_z, segment_box


def test_corners_follow_spec_order():
    box = Box3D.from_yaw(
        torch.tensor([1.0, 2.0, 3.0]), torch.tensor([2.0, 4.0, 6.0]), 0.0
    )
    expected = torch.tensor(
        [
            [2, 4, 6], [0, 4, 6], [0, 0, 6], [2, 0, 6],
            [2, 4, 0], [0, 4, 0], [0, 0, 0], [2, 0, 0],
        ],
        dtype=torch.float32,
    )  # fmt: skip
    assert torch.allclose(box.corners(), expected)


def test_top_face_is_counter_clockwise_from_above():
    box = Box3D.from_yaw(torch.zeros(3), torch.tensor([1.0, 2.0, 1.0]), 0.4)
    top = box.corners()[:4, :2]
    edges = top.roll(-1, 0) - top
    cross = (
        edges[:, 0] * edges.roll(-1, 0)[:, 1] - edges[:, 1] * edges.roll(-1, 0)[:, 0]
    )
    assert (cross > 0).all()


def test_yawed_corners_and_normals_hand_computed():
    box = Box3D.from_yaw(torch.zeros(3), torch.tensor([2.0, 1.0, 1.0]), math.pi / 2)
    # the box's x axis now points along world y
    assert torch.allclose(box.corners()[0], torch.tensor([-0.5, 1.0, 0.5]), atol=1e-6)
    expected = torch.tensor(
        [[0, 1, 0], [0, -1, 0], [-1, 0, 0], [1, 0, 0], [0, 0, 1], [0, 0, -1]],
        dtype=torch.float32,
    )
    assert torch.allclose(box.face_normals(), expected, atol=1e-6)


def test_normals_are_outward_from_the_centre(rng):
    rotation = axis_angle_to_matrix(torch.randn(5, 3, generator=rng))
    box = Box3D(
        torch.randn(5, 3, generator=rng),
        torch.rand(5, 3, generator=rng) + 0.1,
        rotation,
    )
    normals = box.face_normals()
    corners = box.corners()
    for face, members in enumerate(
        [
            [0, 3, 4, 7],
            [1, 2, 5, 6],
            [0, 1, 4, 5],
            [2, 3, 6, 7],
            [0, 1, 2, 3],
            [4, 5, 6, 7],
        ]
    ):
        outward = corners[:, members].mean(1) - box.center
        assert (torch.einsum("bi,bi->b", outward, normals[:, face]) > 0).all()


def test_batching_indexing_and_transform(rng):
    boxes = Box3D.from_yaw(
        torch.randn(4, 3, generator=rng), torch.ones(4, 3), torch.zeros(4)
    )
    assert boxes.batch_shape == (4,) and len(boxes) == 4
    assert boxes[1:3].batch_shape == (2,)
    assert boxes[:, None].batch_shape == (4, 1)
    assert Box3D.cat([boxes, boxes[:1]]).batch_shape == (5,)
    assert Box3D.stack([boxes, boxes]).batch_shape == (2, 4)
    transform = torch.eye(4)
    transform[:3, :3] = rotation_z(torch.tensor(0.5))
    transform[:3, 3] = torch.tensor([1.0, 2.0, 3.0])
    moved = boxes.transform(transform)
    by_corners = boxes.corners() @ transform[:3, :3].T + transform[:3, 3]
    assert torch.allclose(moved.corners(), by_corners, atol=1e-5)
    with pytest.raises(ValueError, match="one batch shape"):
        Box3D(torch.zeros(2, 3), torch.ones(3, 3), torch.eye(3).repeat(2, 1, 1))


def sorted_corners(box: Box3D) -> torch.Tensor:
    corners = box.corners().double()
    keys = corners[..., 0] * 1e6 + corners[..., 1] * 1e3 + corners[..., 2]
    return corners[keys.argsort()]


def grid(extent: list[float], n: int = 7) -> torch.Tensor:
    """A regular grid filling a box centred at 0 (its covariance is diagonal)."""
    axes = [torch.linspace(-e / 2, e / 2, n, dtype=torch.float64) for e in extent]
    return torch.cartesian_prod(*axes)


@pytest.mark.parametrize("method", ["plane", "pca"])
def test_segment_box_of_axis_aligned_cloud_is_its_bounding_box(method):
    offset = torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
    box = segment_box(grid([0.3, 0.1, 0.05]) + offset, method=method)
    bbox = Box3D(
        offset,
        torch.tensor([0.3, 0.1, 0.05], dtype=torch.float64),
        torch.eye(3, dtype=torch.float64),
    )
    assert torch.allclose(sorted_corners(box), sorted_corners(bbox), atol=1e-9)


@pytest.mark.parametrize("yaw", [0.5, -1.2, 2.0])
def test_segment_box_recovers_a_yawed_box(yaw):
    rotation = rotation_z(torch.tensor(yaw, dtype=torch.float64))
    center = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)
    size = torch.tensor([0.6, 0.2, 0.05], dtype=torch.float64)
    box = segment_box(grid(size.tolist()) @ rotation.T + center)
    expected = Box3D(center, size, rotation)
    assert torch.allclose(sorted_corners(box), sorted_corners(expected), atol=1e-9)


def test_segment_box_of_a_noisy_cloud_is_close(rng):
    local = (
        torch.rand(5000, 3, generator=rng, dtype=torch.float64) - 0.5
    ) * torch.tensor([0.6, 0.2, 0.05], dtype=torch.float64)
    rotation = rotation_z(torch.tensor(0.5, dtype=torch.float64))
    box = segment_box(local @ rotation.T)
    assert torch.allclose(
        box.size.sort().values,
        torch.tensor([0.05, 0.2, 0.6], dtype=torch.float64),
        atol=0.01,
    )
    assert abs(float(box.volume) - 0.006) < 0.0005


def test_segment_box_is_batched_and_differentiable(rng):
    vertices = torch.randn(4, 7, 50, 3, generator=rng, requires_grad=True)
    box = segment_box(vertices)
    assert box.batch_shape == (4, 7)
    box.corners().sum().backward()
    assert torch.isfinite(vertices.grad).all() and vertices.grad.abs().sum() > 0


def test_segment_box_gradient_is_finite_for_isotropic_clouds():
    # the 8 corners of a cube: every plane's covariance is isotropic
    cube = torch.cartesian_prod(*[torch.tensor([-1.0, 1.0])] * 3).requires_grad_()
    box = segment_box(cube)
    assert torch.allclose(box.size, torch.full((3,), 2.0))
    box.corners().square().sum().backward()
    assert torch.isfinite(cube.grad).all()


def test_box_faces_cover_the_surface_facing_outward():
    from humanscene.geometry.boxes import BOX_FACES

    box = Box3D.from_yaw(
        torch.tensor([1.0, 2.0, 0.5]), torch.tensor([2.0, 1.0, 0.6]), 0.7
    )
    corners = box.corners()
    triangles = corners[BOX_FACES]  # (12, 3, 3)
    normals = torch.linalg.cross(
        triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    )
    outward = triangles.mean(1) - box.center
    assert ((normals * outward).sum(-1) > 0).all()
    area = normals.norm(dim=-1).sum() / 2
    assert float(area) == pytest.approx(2 * (2 * 1 + 2 * 0.6 + 1 * 0.6), rel=1e-5)
