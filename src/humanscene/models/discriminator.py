"""The PNA graph discriminator (SPEC §5): is this arrangement of boxes plausible?"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch_geometric.data import Batch
from torch_geometric.nn import BatchNorm, PNAConv, global_add_pool

from humanscene.config import DiscriminatorConfig
from humanscene.graph.scene_graph import EDGE_DIM, NODE_DIM


class GraphDiscriminator(nn.Module):
    """A linear node encoder to the hidden width, 4 PNAConv layers (aggregators
    mean, min, max, std; scalers identity, amplification, attenuation; edge
    features in every layer), BatchNorm and ReLU after each,
    ``global_add_pool``, then fully connected layers to one logit per graph:
    the torch_geometric PNA example's layout (SPEC §5), whose node embedding
    becomes a linear layer for our continuous corner features.

    Deviation from the example: each tower reads 1/5 of the input
    (``divide_input=True``; the example reads all of it in every tower). Scene
    graphs are complete, with P(P-1) edges, and the example's setting costs
    5x the message computation: 0.94 s against 0.13 s per forward of 256
    13-node scenes on 2 cores. ``DiscriminatorConfig.divide_input=False``
    restores it.

    Args:
        deg: the in-degree histogram of the training graphs (saved with the
            model; PNA's scalers need it).
        node_dim: node feature size (24, or 24 + len(NODE_TYPES) with types).
        edge_dim: edge feature size (172).
        config: widths and layer counts; SPEC defaults.
    """

    def __init__(
        self,
        deg: Tensor,
        node_dim: int = NODE_DIM,
        edge_dim: int = EDGE_DIM,
        config: DiscriminatorConfig | None = None,
    ) -> None:
        super().__init__()
        config = config or DiscriminatorConfig()
        self.config = config
        self.register_buffer("deg", deg.long().clone())
        self.node_dim, self.edge_dim = node_dim, edge_dim
        self.encoder = nn.Linear(node_dim, config.hidden)
        self.convs = nn.ModuleList(
            PNAConv(
                config.hidden,
                config.hidden,
                aggregators=list(config.aggregators),
                scalers=list(config.scalers),
                deg=self.deg,
                edge_dim=edge_dim,
                towers=config.towers,
                pre_layers=config.pre_layers,
                post_layers=config.post_layers,
                divide_input=config.divide_input,
            )
            for i in range(config.layers)
        )
        self.norms = nn.ModuleList(
            BatchNorm(config.hidden) for _ in range(config.layers)
        )
        head, width = [], config.hidden
        for hidden in config.head:
            head += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        head.append(nn.Linear(width, 1))
        self.head = nn.Sequential(*head)

    def forward(self, batch: Batch) -> Tensor:
        """One logit per graph, (B,); ``sigmoid`` of it is the probability of real."""
        x = self.encoder(batch.x)
        for conv, norm in zip(self.convs, self.norms, strict=True):
            x = torch.relu(norm(conv(x, batch.edge_index, batch.edge_attr)))
        pooled = global_add_pool(x, batch.batch, size=batch.num_graphs)
        return self.head(pooled)[:, 0]
