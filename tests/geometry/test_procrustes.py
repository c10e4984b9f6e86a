import torch

from humanscene.geometry import axis_angle_to_matrix, similarity_procrustes


def test_recovers_a_similarity(rng):
    source = torch.randn(3, 30, 3, generator=rng, dtype=torch.float64)
    rotation = axis_angle_to_matrix(
        torch.randn(3, 3, generator=rng, dtype=torch.float64)
    )
    scale = torch.tensor([0.5, 1.0, 2.5], dtype=torch.float64)
    shift = torch.randn(3, 3, generator=rng, dtype=torch.float64)
    target = scale[:, None, None] * source @ rotation.transpose(-1, -2) + shift[:, None]
    fit = similarity_procrustes(source, target)
    assert torch.allclose(fit.scale, scale)
    assert torch.allclose(fit.rotation, rotation)
    assert torch.allclose(fit.apply(source), target)


def test_never_reflects(rng):
    source = torch.randn(40, 3, generator=rng, dtype=torch.float64)
    mirrored = source * torch.tensor([-1.0, 1, 1], dtype=torch.float64)
    fit = similarity_procrustes(source, mirrored)
    assert torch.linalg.det(fit.rotation) > 0
