"""Networks: the graph discriminator, ObjectNet (and, later, HumanNet)."""

from humanscene.models.discriminator import GraphDiscriminator
from humanscene.models.object_boxes import BoxParams, decode_boxes, encode_boxes
from humanscene.models.object_net import ObjectNet
from humanscene.models.relation import RelationNet

__all__ = [
    "BoxParams",
    "GraphDiscriminator",
    "ObjectNet",
    "RelationNet",
    "decode_boxes",
    "encode_boxes",
]
