import torch

from humanscene.geometry import (
    axis_angle_to_matrix,
    camera_to_world,
    invert_rigid,
    project,
    project_world,
    projection_matrix,
    ray_directions,
    unproject,
    world_to_camera,
)

K = torch.tensor([[600.0, 0, 320], [0, 610, 240], [0, 0, 1]])


def rigid(rng) -> torch.Tensor:
    transform = torch.eye(4)
    transform[:3, :3] = axis_angle_to_matrix(torch.randn(3, generator=rng))
    transform[:3, 3] = torch.randn(3, generator=rng)
    return transform


def test_project_unproject_round_trip(rng):
    points = torch.rand(20, 3, generator=rng) + torch.tensor([-0.5, -0.5, 1.0])
    uv = project(points, K)
    assert torch.allclose(unproject(uv, points[:, 2], K), points, atol=1e-5)


def test_project_hand_computed():
    uv = project(torch.tensor([[0.1, -0.2, 2.0]]), K)
    assert torch.allclose(uv, torch.tensor([[320 + 600 * 0.05, 240 - 610 * 0.1]]))


def test_rays_are_unit_and_hit_the_pixel(rng):
    uv = torch.rand(10, 2, generator=rng) * 400
    rays = ray_directions(uv, K)
    assert torch.allclose(rays.norm(dim=-1), torch.ones(10))
    assert torch.allclose(project(rays * 3.0, K), uv, atol=1e-3)


def test_camera_world_round_trip(rng):
    world_from_camera = rigid(rng)
    points = torch.randn(7, 3, generator=rng)
    there = camera_to_world(points, world_from_camera)
    assert torch.allclose(world_to_camera(there, world_from_camera), points, atol=1e-5)
    assert torch.allclose(
        world_from_camera @ invert_rigid(world_from_camera), torch.eye(4), atol=1e-6
    )


def test_projected_box_clips_to_the_frustum():
    from humanscene.geometry import projected_box

    k = torch.tensor([[100.0, 0, 50], [0, 100, 50], [0, 0, 1]])
    face = torch.tensor([[0, 1, 2]])
    # pixels (-100, 50), (50, 50), (-100, 200): inside the 100x100 image the
    # triangle is (0, 50), (50, 50), (0, 100)
    partial = torch.tensor([[-1.5, 0.0, 1.0], [0.0, 0.0, 1.0], [-1.5, 1.5, 1.0]])
    assert torch.allclose(
        projected_box(partial, face, k, 100, 100),
        torch.tensor([0.0, 50, 50, 100]),
        atol=1e-4,
    )
    # corners all outside, the image inside: the whole image
    covering = torch.tensor([[-1.5, -1.5, 1.0], [2.5, -1.5, 1.0], [-1.5, 2.5, 1.0]])
    assert torch.allclose(
        projected_box(covering, face, k, 100, 100),
        torch.tensor([0.0, 0, 100, 100]),
        atol=1e-4,
    )
    # one corner behind the camera: the near plane cuts the triangle
    behind = torch.tensor([[0.0, 0.0, 2.0], [0.2, 0.2, 2.0], [0.0, 0.0, -1.0]])
    assert torch.allclose(
        projected_box(behind, face, k, 100, 100),
        torch.tensor([50.0, 50, 100, 100]),
        atol=1e-4,
    )
    outside = torch.tensor([[5.0, 5.0, 1.0], [6.0, 5.0, 1.0], [5.0, 6.0, 1.0]])
    assert projected_box(outside, face, k, 100, 100) is None


def test_projecting_world_points_through_one_matrix(rng):
    world_from_camera = rigid(rng)
    camera = torch.rand(4, 6, 3, generator=rng) + torch.tensor([-0.5, -0.5, 1.0])
    points = camera_to_world(camera, world_from_camera)
    projection = projection_matrix(K, invert_rigid(world_from_camera))
    assert projection.shape == (3, 4)
    uv = project_world(points, projection)
    assert torch.allclose(uv, project(camera, K), atol=1e-3)
