import math

import pytest
import torch

from humanscene.losses import discriminator_loss, generator_loss


def test_hand_computed_values():
    zero = torch.zeros(4)
    # D = 0.5 everywhere: -log 0.5 per term
    assert float(discriminator_loss(zero, zero)) == pytest.approx(2 * math.log(2))
    assert float(generator_loss(zero)) == pytest.approx(math.log(2))
    confident = torch.full((3,), 20.0)
    assert float(discriminator_loss(confident, -confident)) < 1e-6
    assert (
        float(generator_loss(-confident)) > 19
    )  # non-saturating: large when D says fake


def test_generator_gradient_pushes_fakes_towards_real():
    fake = torch.zeros(5, requires_grad=True)
    generator_loss(fake).backward()
    assert (fake.grad < 0).all()  # raising the fake logit lowers the loss
