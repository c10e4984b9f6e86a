"""Networks: ObjectNet, HumanNet and RelationNet, and loading them from files.

The graph discriminator lives in :mod:`humanscene.models.discriminator` and is
not imported here: it needs torch_geometric, which inference does not.
"""

from humanscene.models.checkpoints import (
    load_human_net,
    load_object_net,
    save_network,
)
from humanscene.models.human_net import HumanNet, HumanParams, build_human_net
from humanscene.models.object_boxes import BoxParams, decode_boxes, encode_boxes
from humanscene.models.object_net import ObjectNet, build_object_net
from humanscene.models.relation import RelationNet

__all__ = [
    "BoxParams",
    "HumanNet",
    "HumanParams",
    "ObjectNet",
    "RelationNet",
    "build_human_net",
    "build_object_net",
    "decode_boxes",
    "encode_boxes",
    "load_human_net",
    "load_object_net",
    "save_network",
]
