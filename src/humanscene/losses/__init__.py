"""Unweighted loss terms; the weighting happens where they are summed."""

from humanscene.losses.adversarial import discriminator_loss, generator_loss

__all__ = ["discriminator_loss", "generator_loss"]
