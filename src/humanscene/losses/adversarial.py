"""Adversarial loss terms on discriminator logits, unweighted (docs/spec.md §5).

Label 1 = real (ground truth), 0 = predicted. The weights (``lambda_disc``,
``lambda_gen``, 0.1 in the paper) are applied where the losses are summed.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torch.nn.functional import binary_cross_entropy_with_logits as bce


def discriminator_loss(real_logits: Tensor, fake_logits: Tensor) -> Tensor:
    """``-log D(real) - log(1 - D(fake))``, each averaged over its graphs."""
    return bce(real_logits, torch.ones_like(real_logits)) + bce(
        fake_logits, torch.zeros_like(fake_logits)
    )


def generator_loss(fake_logits: Tensor) -> Tensor:
    """Non-saturating generator term ``-log D(fake)``, averaged over graphs."""
    return bce(fake_logits, torch.ones_like(fake_logits))
