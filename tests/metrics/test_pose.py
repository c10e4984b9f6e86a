import pytest
import torch

from humanscene.geometry import axis_angle_to_matrix
from humanscene.metrics import mpjpe, pa_mpjpe, pa_v2v, v2v


def test_zero_for_identical_and_hand_computed_shift(rng):
    joints = torch.randn(4, 24, 3, generator=rng)
    assert torch.allclose(mpjpe(joints, joints), torch.zeros(4))
    shifted = joints + torch.tensor([0.003, 0.0, 0.004])  # 5 mm
    assert torch.allclose(mpjpe(shifted, joints), torch.full((4,), 5.0), atol=1e-3)
    assert torch.allclose(v2v(shifted, joints), torch.full((4,), 5.0), atol=1e-3)


def test_pa_is_zero_for_a_similar_copy(rng):
    gt = torch.randn(3, 24, 3, generator=rng, dtype=torch.float64)
    rotation = axis_angle_to_matrix(
        torch.randn(3, 3, generator=rng, dtype=torch.float64)
    )
    pred = 1.3 * gt @ rotation.transpose(-1, -2) + torch.tensor(
        [0.5, -1.0, 2.0], dtype=torch.float64
    )
    assert (mpjpe(pred, gt) > 100).all()
    assert torch.allclose(
        pa_mpjpe(pred, gt), torch.zeros(3, dtype=torch.float64), atol=1e-9
    )
    assert torch.allclose(
        pa_v2v(pred, gt), torch.zeros(3, dtype=torch.float64), atol=1e-9
    )


def test_pa_never_exceeds_the_raw_error(rng):
    gt = torch.randn(50, 24, 3, generator=rng)
    pred = gt + 0.05 * torch.randn(50, 24, 3, generator=rng)
    assert (pa_mpjpe(pred, gt) <= mpjpe(pred, gt) + 1e-4).all()


def test_shapes_must_match():
    with pytest.raises(ValueError, match="one shape"):
        mpjpe(torch.zeros(2, 24, 3), torch.zeros(2, 23, 3))
