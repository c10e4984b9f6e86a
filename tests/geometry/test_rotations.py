import math

import torch

from humanscene.geometry import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_rot6d,
    rot6d_to_matrix,
    rotation_error,
    rotation_x,
    rotation_y,
    rotation_z,
    yaw_of,
)


def test_rot6d_gives_rotations_and_round_trips(rng):
    rotations = rot6d_to_matrix(torch.randn(100, 6, generator=rng))
    assert rotation_error(rotations).max() < 1e-5
    assert torch.allclose(
        rot6d_to_matrix(matrix_to_rot6d(rotations)), rotations, atol=1e-6
    )


def test_rot6d_layout_is_first_two_columns():
    x = torch.tensor([1.0, 0, 0, 1, 0, 0])  # columns e_x, e_y read row-major
    assert torch.allclose(rot6d_to_matrix(x), torch.eye(3))


def test_axis_angle_round_trip(rng):
    rotvec = torch.randn(50, 3, generator=rng).clamp(-2, 2)
    rotations = axis_angle_to_matrix(rotvec)
    assert torch.allclose(matrix_to_axis_angle(rotations), rotvec, atol=1e-5)


def test_axis_rotations_are_right_handed():
    quarter = torch.tensor(math.pi / 2)
    ex, ey, ez = torch.eye(3)
    assert torch.allclose(rotation_z(quarter) @ ex, ey, atol=1e-7)
    assert torch.allclose(rotation_x(quarter) @ ey, ez, atol=1e-7)
    assert torch.allclose(rotation_y(quarter) @ ez, ex, atol=1e-7)
    assert torch.allclose(
        rotation_z(quarter), axis_angle_to_matrix(quarter * ez), atol=1e-6
    )


def test_yaw_of_inverts_rotation_z():
    yaw = torch.linspace(-3.1, 3.1, 13)
    assert torch.allclose(yaw_of(rotation_z(yaw)), yaw, atol=1e-6)


def test_rotation_error_catches_reflections_and_stretches():
    rotation = rotation_z(torch.tensor(0.4))
    assert rotation_error(rotation) < 1e-6
    reflected = rotation * torch.tensor([1.0, 1, -1])[:, None]  # orthonormal, det -1
    assert abs(float(rotation_error(reflected)) - 2) < 1e-5
    assert rotation_error(torch.stack([rotation, 1.1 * rotation])).tolist()[1] > 0.2
