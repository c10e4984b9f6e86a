"""The PNA graph discriminator (docs/spec.md §5): is this arrangement of boxes
plausible? Also its checkpoint file."""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from pathlib import Path

import torch
from torch import Tensor, nn
from torch_geometric.data import Batch
from torch_geometric.nn import BatchNorm, PNAConv, global_add_pool

from humanscene.config import (
    DiscriminatorConfig,
    DiscriminatorTrainConfig,
    from_dict,
    to_dict,
)
from humanscene.errors import InputError
from humanscene.files import read_torch_file, write_atomic
from humanscene.graph.scene_graph import EDGE_DIM, NODE_DIM


class GraphDiscriminator(nn.Module):
    """A linear node encoder to the hidden width, 4 PNAConv layers (aggregators
    mean, min, max, std; scalers identity, amplification, attenuation; edge
    features in every layer), BatchNorm and ReLU after each,
    ``global_add_pool``, then fully connected layers to one logit per graph:
    the torch_geometric PNA example's layout (docs/spec.md §5), whose node embedding
    becomes a linear layer for our continuous corner features.

    Deviation from the example: each tower reads 1/5 of the input
    (``divide_input=True``; the example reads all of it in every tower). Scene
    graphs are complete, with P(P-1) edges, and the example's setting costs
    5x the message computation (docs/results.md); ``divide_input=False``
    restores it.

    Args:
        deg: the in-degree histogram of the training graphs (saved with the
            model; PNA's scalers need it).
        node_dim: node feature size (24, or 24 + len(NODE_TYPES) with types).
        edge_dim: edge feature size (172).
        hidden: width of every PNAConv layer (docs/spec.md: 75).
        layers: number of PNAConv layers.
        towers: PNAConv towers (``hidden`` must divide by it).
        divide_input: split each layer's input across the towers.
        pre_layers, post_layers: PNAConv's layers before and after aggregation.
        aggregators, scalers: PNA's aggregators and degree scalers.
        head: hidden widths of the fully connected head after pooling (then 1).
    """

    def __init__(
        self,
        deg: Tensor,
        node_dim: int = NODE_DIM,
        edge_dim: int = EDGE_DIM,
        hidden: int = 75,
        layers: int = 4,
        towers: int = 5,
        divide_input: bool = True,
        pre_layers: int = 1,
        post_layers: int = 1,
        aggregators: Sequence[str] = ("mean", "min", "max", "std"),
        scalers: Sequence[str] = ("identity", "amplification", "attenuation"),
        head: Sequence[int] = (50, 25),
    ) -> None:
        super().__init__()
        self.register_buffer("deg", deg.long().clone())
        self.node_dim, self.edge_dim = node_dim, edge_dim
        self.encoder = nn.Linear(node_dim, hidden)
        self.convs = nn.ModuleList(
            PNAConv(
                hidden,
                hidden,
                aggregators=list(aggregators),
                scalers=list(scalers),
                deg=self.deg,
                edge_dim=edge_dim,
                towers=towers,
                pre_layers=pre_layers,
                post_layers=post_layers,
                divide_input=divide_input,
            )
            for _ in range(layers)
        )
        self.norms = nn.ModuleList(BatchNorm(hidden) for _ in range(layers))
        widths, width = [], hidden
        for size in head:
            widths += [nn.Linear(width, size), nn.ReLU()]
            width = size
        widths.append(nn.Linear(width, 1))
        self.head = nn.Sequential(*widths)

    def forward(self, batch: Batch) -> Tensor:
        """One logit per graph, (B,); ``sigmoid`` of it is the probability of real."""
        x = self.encoder(batch.x)
        for conv, norm in zip(self.convs, self.norms, strict=True):
            x = torch.relu(norm(conv(x, batch.edge_index, batch.edge_attr)))
        pooled = global_add_pool(x, batch.batch, size=batch.num_graphs)
        return self.head(pooled)[:, 0]


def build_discriminator(
    config: DiscriminatorConfig, deg: Tensor, node_dim: int = NODE_DIM
) -> GraphDiscriminator:
    """The discriminator a config describes, for graphs of ``deg`` and ``node_dim``."""
    return GraphDiscriminator(
        deg,
        node_dim,
        EDGE_DIM,
        hidden=config.hidden,
        layers=config.layers,
        towers=config.towers,
        divide_input=config.divide_input,
        pre_layers=config.pre_layers,
        post_layers=config.post_layers,
        aggregators=config.aggregators,
        scalers=config.scalers,
        head=config.head,
    )


def save_discriminator(
    model: GraphDiscriminator, config: DiscriminatorTrainConfig, path: str | Path
) -> Path:
    """Weights, degree histogram and config in one file (loads with weights_only)."""
    buffer = io.BytesIO()
    torch.save(
        {
            "state_dict": model.state_dict(),
            "deg": model.deg,
            "node_dim": model.node_dim,
            "config": json.dumps(to_dict(config)),
        },
        buffer,
    )
    return write_atomic(path, buffer.getvalue())


def load_discriminator(
    path: str | Path,
) -> tuple[GraphDiscriminator, DiscriminatorTrainConfig]:
    """A discriminator saved by ``humanscene train discriminator`` (no code runs)."""
    path = Path(path)
    data = read_torch_file(path)
    try:
        config = from_dict(DiscriminatorTrainConfig, json.loads(data["config"]))
        model = build_discriminator(config.model, data["deg"], int(data["node_dim"]))
        model.load_state_dict(data["state_dict"])
    except (
        KeyError,
        TypeError,
        RuntimeError,
        ValueError,
        json.JSONDecodeError,
    ) as error:
        raise InputError(
            f"{path}: not a discriminator checkpoint of this humanscene ({error})"
        ) from None
    return model.eval(), config
