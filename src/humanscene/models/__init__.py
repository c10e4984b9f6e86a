"""Networks: the graph discriminator (and, later, ObjectNet and HumanNet)."""

from humanscene.models.discriminator import GraphDiscriminator

__all__ = ["GraphDiscriminator"]
