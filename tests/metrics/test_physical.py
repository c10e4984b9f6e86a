import math

import pytest
import torch
import trimesh

from humanscene.geometry import Box3D
from humanscene.metrics import (
    CollisionScene,
    contact,
    contact_tolerant,
    floating_height,
    non_collision,
    penetration_depth,
)


@pytest.fixture(scope="module")
def standing(anny_body):
    """A standing body whose soles rest exactly on z = 0, 1 mm up."""
    out = anny_body(
        torch.eye(3).repeat(1, 24, 1, 1), torch.full((1, 6), 0.5), torch.zeros(1, 3)
    )
    vertices = out.vertices[0].detach().double()
    return vertices - torch.tensor(
        [0, 0, float(vertices[:, 2].min()) - 0.001], dtype=torch.float64
    )


def box(x: float, y: float = 0.0, size=(0.6, 0.6, 1.0), yaw: float = 0.2) -> Box3D:
    return Box3D.from_yaw(
        torch.tensor([[x, y, size[2] / 2]], dtype=torch.float64),
        torch.tensor([size], dtype=torch.float64),
        torch.tensor([yaw], dtype=torch.float64),
    )


def test_body_beside_a_box_is_free_and_collides_once_the_box_moves_in(standing):
    free = non_collision(standing, CollisionScene(boxes=box(1.5)))
    assert float(free) == 1.0
    # the body faces -y: push a box into it from the front
    scores = [
        float(non_collision(standing, CollisionScene(boxes=box(0.0, y, yaw=0.0))))
        for y in (-0.4, -0.3, -0.2)
    ]
    assert 1.0 > scores[0] > scores[1] > scores[2]
    assert scores[2] < 0.8


def test_contact_strict_and_tolerant(standing):
    floor = CollisionScene()
    assert float(contact(standing, floor)) == 0.0  # 1 mm above the floor
    assert float(contact_tolerant(standing, floor)) == 1.0
    raised = standing + torch.tensor([0, 0, 0.05], dtype=torch.float64)
    assert float(contact_tolerant(raised, floor)) == 0.0
    sunk = standing - torch.tensor([0, 0, 0.002], dtype=torch.float64)
    assert float(contact(sunk, floor)) == 1.0


def test_a_vertex_on_a_surface_scores_as_posa_does():
    """POSA's eval_physical_metric: contact needs a vertex inside (< 0);
    non-collision is 1 unless one is, else the share outside (> 0)."""
    on_floor = torch.tensor([[0.0, 0, 0], [0, 0, 1]], dtype=torch.float64)
    floor = CollisionScene()
    assert float(contact(on_floor, floor)) == 0.0
    assert float(non_collision(on_floor, floor)) == 1.0
    assert float(contact_tolerant(on_floor, floor)) == 1.0
    sunk = on_floor - torch.tensor([0, 0, 0.5], dtype=torch.float64)
    assert float(contact(sunk, floor)) == 1.0
    assert float(non_collision(sunk, floor)) == 0.5
    on_and_in = torch.tensor(
        [[0.0, 0, 0], [0, 0, 1], [0, 0, -0.1]], dtype=torch.float64
    )
    assert float(non_collision(on_and_in, floor)) == pytest.approx(1 / 3)


def test_penetration_depth_hand_computed(standing):
    sunk = standing - torch.tensor(
        [0, 0, 0.031], dtype=torch.float64
    )  # soles 3 cm under
    depth = penetration_depth(sunk, CollisionScene())
    assert float(depth.max) == pytest.approx(0.03, abs=1e-6)
    assert 0 < float(depth.mean) < 0.03
    none = penetration_depth(standing, CollisionScene())
    assert float(none.max) == 0.0 and float(none.mean) == 0.0


def test_floating_height_over_floor_and_over_a_box(standing):
    raised = standing + torch.tensor([0, 0, 0.049], dtype=torch.float64)
    assert float(floating_height(raised, CollisionScene())) == pytest.approx(
        0.05, abs=1e-6
    )
    # standing on a 40 cm platform, 5 cm above it
    platform = box(0.0, size=(1.0, 1.0, 0.4))
    on_top = standing + torch.tensor([0, 0, 0.449], dtype=torch.float64)
    assert float(
        floating_height(on_top, CollisionScene(boxes=platform))
    ) == pytest.approx(0.05, abs=1e-6)
    sunk = standing - torch.tensor([0, 0, 0.01], dtype=torch.float64)
    assert float(floating_height(sunk, CollisionScene())) == 0.0
    assert math.isinf(float(floating_height(standing, CollisionScene(floor_z=None))))


def test_meshes_and_boxes_agree(standing):
    solid = box(0.3)
    mesh = trimesh.creation.box(extents=[0.6, 0.6, 1.0])
    transform = torch.eye(4, dtype=torch.float64)
    transform[:3, :3], transform[:3, 3] = solid.rotation[0], solid.center[0]
    mesh.apply_transform(transform.numpy())
    by_box = CollisionScene(boxes=solid, floor_z=None)
    by_mesh = CollisionScene(
        meshes=[(torch.from_numpy(mesh.vertices), torch.from_numpy(mesh.faces))],
        floor_z=None,
    )
    assert float(non_collision(standing, by_box)) == pytest.approx(
        float(non_collision(standing, by_mesh))
    )
    assert float(penetration_depth(standing, by_box).max) == pytest.approx(
        float(penetration_depth(standing, by_mesh).max), abs=1e-9
    )


def test_batched_bodies(standing):
    both = torch.stack(
        [standing, standing + torch.tensor([0.3, 0, 0], dtype=torch.float64)]
    )
    scores = non_collision(both, CollisionScene(boxes=box(0.6)))
    assert scores.shape == (2,) and scores[1] < scores[0]
