import dataclasses

import numpy as np
import torch

from humanscene.constants import CONTACT_SEGMENTS
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.transforms import (
    invert_rigid,
    project,
    projection_matrix,
    world_to_camera,
)
from humanscene.physics.refine import RefineConfig, refine_scene
from humanscene.physics.rigid_energy import RigidProblem, energy
from humanscene.physics.terms import PartLayout, sample_vertices, segment_rows

K = torch.tensor([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
POSE = torch.tensor([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 1.5], [0, 0, 0, 1]])


def seated_scene(chair):
    """A column of points sunk into a turned chair's seat and the floor, and
    a second chair deep in the first: every term at work."""
    objects = [chair(0.0, yaw=0.3), chair(0.3, z=0.5, yaw=-0.2)]
    grid = torch.stack(torch.meshgrid(
        torch.linspace(-0.15, 0.15, 4), torch.linspace(-0.1, 0.1, 3),
        torch.linspace(0, 1.2, 12), indexing="ij"), -1).reshape(-1, 3)  # fmt: skip
    body = (grid + torch.tensor([0.05, 2.0, 0.3]))[None]
    order = body[0, :, 2].argsort()
    segments = {name: order[:20] if "Leg" in name or name == "gluteus"
                else order[-20:] for name in CONTACT_SEGMENTS}  # fmt: skip
    boxes = Box3D.stack([o.box for o in objects])
    corners = project(world_to_camera(boxes.corners(), POSE), K)
    box2d = torch.cat([corners.amin(1), corners.amax(1)], -1) + 5.0  # the image's
    touching = torch.tensor(
        [[name in ("gluteus", "L_Leg") for name in CONTACT_SEGMENTS]]
    )
    return body, segments, objects, boxes, box2d, touching


def test_the_gradient_is_the_energys(chair):
    """Against central differences (float64) at random moves, turns and
    growths of the people and objects."""
    body, segments, objects, boxes, box2d, touching = seated_scene(chair)
    sampled = sample_vertices(250, body.shape[1], segments)
    layout = PartLayout.from_objects(objects)
    config = RefineConfig()
    problem = RigidProblem(
        body=body[:, sampled].double().numpy(), joints=body[:, ::10].double().numpy(),
        rows=segment_rows(sampled, segments).numpy(),
        touched=touching.double().numpy(), owner=layout.owner.numpy(),
        part_center=layout.center.numpy(), part_size=layout.size.numpy(),
        projection=projection_matrix(K, invert_rigid(POSE)).double().numpy(),
        image_weight=np.array([0.05]), center0=boxes.center.double().numpy(),
        size0=boxes.size.double().numpy(), yaw0=boxes.yaw.double().numpy(),
        box_target=(box2d / 800).double().numpy(), diagonal=800.0,
        limit=np.array([640.0, 480, 640, 480]), in_front=np.ones(2),
        weights=vars(config),
    )  # fmt: skip
    generator = np.random.default_rng(0)
    variables = [
        generator.normal(0, 0.03, (1, 3)), generator.normal(0, 0.05, (2, 3)),
        generator.normal(0, 0.1, 2), generator.normal(0, 0.05, (2, 3)),
    ]  # fmt: skip
    terms, grads = energy(problem, *variables)
    assert {"penetration", "touch", "contact", "box_overlap"} <= set(terms)
    assert terms["penetration"] > 0 and terms["box_overlap"] > 0

    def total(values):
        return sum(energy(problem, *values, gradient=False)[0].values())

    for k, variable in enumerate(variables):
        for index in np.ndindex(variable.shape):
            step = [v.copy() for v in variables]
            step[k][index] += 1e-6
            back = [v.copy() for v in variables]
            back[k][index] -= 1e-6
            numeric = (total(step) - total(back)) / 2e-6
            assert abs(grads[k][index] - numeric) < 1e-3 * max(1.0, abs(numeric))


def test_closed_form_steps_are_autograds(chair):
    """``closed_form`` takes the same steps as autograd's, to rounding."""
    body, segments, objects, boxes, box2d, touching = seated_scene(chair)
    results = {}
    for closed_form in (True, False):
        results[closed_form] = refine_scene(
            body, body[:, ::10], torch.tensor([[200.0, 100, 300, 460]]), segments,
            boxes, PartLayout.from_objects(objects), box2d, K, POSE, (640, 480),
            dataclasses.replace(RefineConfig(), closed_form=closed_form), touching,
        )  # fmt: skip
    fast, slow = results[True], results[False]
    assert slow.translation.abs().max() > 0.01  # it moved
    assert torch.allclose(fast.translation, slow.translation, atol=1e-5)
    for field in ("center", "size", "yaw"):
        assert torch.allclose(
            getattr(fast.objects, field), getattr(slow.objects, field), atol=1e-5
        )
    assert list(fast.energy) == list(slow.energy)
    for name, (before, after) in slow.energy.items():
        assert fast.energy[name][0] == pytest_approx(before)
        assert fast.energy[name][1] == pytest_approx(after)


def pytest_approx(value):
    import pytest

    return pytest.approx(value, rel=1e-3, abs=1e-4)
