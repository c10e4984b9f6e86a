"""Scenes as graphs of 3D boxes (docs/spec.md §4), for the plausibility discriminator.

Nodes are the N objects, then the 7 contact segments of the human (P = N + 7).
A node's features are its box's 8 corners (24 numbers), centred on the mean of
all the scene's corners by default. Edges join every ordered pair (l, k), l != k,
in row-major order of (l, k); ``edge_index[0]`` is the source l and
``edge_index[1]`` the target k. An edge's 172 features are the 64 corner
distances ``||corner_i(l) - corner_j(k)||`` (i, j row-major), then the 36 cross
products ``n_i(l) x n_j(k)`` of the face normals (i, j row-major, 3 numbers
each). Everything is differentiable from box parameters and body vertices.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor
from torch_geometric.data import Batch, Data
from torch_geometric.utils import degree

from humanscene.body.segments import segment_boxes
from humanscene.constants import CONTACT_SEGMENTS, NODE_TYPES, OBJECT_CATEGORIES
from humanscene.geometry.boxes import Box3D

NODE_DIM = 24
EDGE_DIM = 172


def node_dim(node_type: bool = False) -> int:
    """Node feature size: 24, plus the one-hot of ``NODE_TYPES`` with ``node_type``."""
    return NODE_DIM + (len(NODE_TYPES) if node_type else 0)


def complete_edges(count: int, device=None) -> Tensor:
    """(2, P(P-1)) directed edges of the complete graph without self loops,
    row-major in (source, target)."""
    source, target = torch.meshgrid(
        torch.arange(count, device=device),
        torch.arange(count, device=device),
        indexing="ij",
    )
    keep = source != target
    return torch.stack([source[keep], target[keep]])


def node_features(boxes: Box3D, center: bool = True) -> Tensor:
    """(..., P, 24) flattened corners, optionally centred on the scene's mean corner.

    Args:
        boxes: batch shape (..., P).
    """
    corners = boxes.corners()  # (..., P, 8, 3)
    if center:
        corners = corners - corners.mean(dim=(-3, -2), keepdim=True)
    return corners.flatten(-2)


def edge_features(boxes: Box3D) -> Tensor:
    """(..., P(P-1), 172) features of every directed edge (see the module docstring).

    Args:
        boxes: batch shape (..., P).
    """
    count = boxes.batch_shape[-1]
    source, target = complete_edges(count, boxes.center.device)
    corners = boxes.corners()  # (..., P, 8, 3)
    normals = boxes.face_normals()  # (..., P, 6, 3)
    a, b = corners[..., source, :, None, :], corners[..., target, None, :, :]
    distances = torch.linalg.vector_norm(a - b, dim=-1).flatten(-2)  # (..., E, 64)
    n, m = normals[..., source, :, None, :], normals[..., target, None, :, :]
    n, m = torch.broadcast_tensors(n, m)
    crosses = torch.linalg.cross(n, m, dim=-1).flatten(-3)  # (..., E, 108)
    return torch.cat([distances, crosses], dim=-1)


def node_type_ids(names: Sequence[str]) -> Tensor:
    """Indices into ``constants.NODE_TYPES`` (unknown names map to "other")."""
    other = NODE_TYPES.index("other")
    return torch.tensor(
        [NODE_TYPES.index(n) if n in NODE_TYPES else other for n in names]
    )


def _one_hot(types: Tensor) -> Tensor:
    return torch.nn.functional.one_hot(types, len(NODE_TYPES)).float()


def build_scene_graph(
    boxes: Box3D, node_types: Tensor | None = None, center: bool = True
) -> Data:
    """One scene as a graph.

    Args:
        boxes: the P boxes, batch shape (P,) (objects, then contact segments).
        node_types: optional (P,) indices into ``NODE_TYPES``; appended to the
            node features as a one-hot (docs/spec.md §4 option).
        center: centre the corners on the scene's mean corner (the spec's default).

    Returns:
        ``Data`` with ``x`` (P, 24 [+ types]), ``edge_index`` (2, P(P-1)) and
        ``edge_attr`` (P(P-1), 172).
    """
    if len(boxes.batch_shape) != 1:
        shape = tuple(boxes.batch_shape)
        raise ValueError(f"build_scene_graph takes boxes of shape (P,); got {shape}")
    x = node_features(boxes, center)
    if node_types is not None:
        x = torch.cat([x, _one_hot(node_types).to(x)], dim=-1)
    return Data(
        x=x,
        edge_index=complete_edges(len(boxes), x.device),
        edge_attr=edge_features(boxes),
        num_nodes=len(boxes),
    )


def build_scene_graphs(
    boxes: Box3D, node_types: Tensor | None = None, center: bool = True
) -> Batch:
    """Many scenes with the same number of boxes as one batched graph, built in
    one vectorised pass (the fast path for training).

    Args:
        boxes: batch shape (B, P).
        node_types: optional (B, P) or (P,) indices into ``NODE_TYPES``.

    Returns:
        A ``Batch`` equal to ``Batch.from_data_list`` of the B scene graphs.
    """
    if len(boxes.batch_shape) != 2:
        shape = tuple(boxes.batch_shape)
        raise ValueError(f"build_scene_graphs takes boxes of shape (B, P); got {shape}")
    count, size = boxes.batch_shape
    device = boxes.center.device
    x = node_features(boxes, center)  # (B, P, 24)
    if node_types is not None:
        x = torch.cat([x, _one_hot(node_types.expand(count, size)).to(x)], dim=-1)
    edges = complete_edges(size, device)
    offsets = (torch.arange(count, device=device) * size)[:, None, None]
    edge_index = (edges[None] + offsets).transpose(0, 1).reshape(2, -1)
    batch = Batch(
        x=x.reshape(count * size, -1),
        edge_index=edge_index,
        edge_attr=edge_features(boxes).reshape(-1, EDGE_DIM),
        batch=torch.arange(count, device=device).repeat_interleave(size),
        ptr=torch.arange(count + 1, device=device) * size,
    )
    batch._num_graphs = count
    return batch


def scene_boxes(
    object_boxes: Box3D,
    body_vertices: Tensor,
    segments: dict[str, Tensor],
    method: str = "plane",
) -> Box3D:
    """A scene's P = N + 7 boxes: objects, then the human's contact segments.

    Args:
        object_boxes: batch shape (..., N).
        body_vertices: (..., V, 3).
    """
    human = segment_boxes(body_vertices, segments, method).to(object_boxes.center.dtype)
    return Box3D.cat([object_boxes, human], dim=len(object_boxes.batch_shape) - 1)


def graph_from_scene(
    scene, body, center: bool = True, node_type: bool = False, method: str = "plane"
) -> Data:
    """A Scene with one human as a graph (objects, then the human's segments).

    Args:
        scene: a :class:`humanscene.Scene` with exactly one human.
        body: the human's body model.
    """
    if len(scene.humans) != 1:
        raise ValueError(
            f"graph_from_scene needs one human; the scene has {len(scene.humans)}"
        )
    human = scene.humans[0]
    out = body(human.pose[None], human.shape[None], human.transl[None])
    boxes = scene_boxes(
        scene.object_boxes(), out.vertices[0].float(), body.segments, method
    )
    types = None
    if node_type:
        types = node_type_ids(
            [o.category for o in scene.objects] + list(CONTACT_SEGMENTS)
        )
    return build_scene_graph(boxes, types, center)


def frame_graphs(
    objects: Box3D,
    frames: Tensor,
    categories: Tensor,
    human: Box3D,
    center: bool = True,
    node_type: bool = False,
) -> list[Data]:
    """One scene graph per frame of a batch: its objects and its person's 7
    segments (as :func:`build_scene_graph`).

    Args:
        objects: (K,) boxes of all frames' objects.
        frames: (K,) frame index of each object.
        categories: (K,) category indices of the objects.
        human: (B, 7) each frame's contact-segment boxes.
        center, node_type: as :func:`build_scene_graph`.
    """
    out = []
    segment_names = list(CONTACT_SEGMENTS)
    for b in range(len(human)):
        chosen = frames == b
        boxes = Box3D.cat([objects[chosen], human[b]])
        names = [
            OBJECT_CATEGORIES[c] for c in categories[chosen].tolist()
        ] + segment_names
        types = node_type_ids(names) if node_type else None
        out.append(build_scene_graph(boxes, types, center))
    return out


def degree_histogram(graphs: Sequence[Data] | Data) -> Tensor:
    """PNA's in-degree histogram: ``deg[d]`` is the number of nodes of in-degree d."""
    if isinstance(graphs, Data):  # one graph, or a Batch of them
        graphs = [graphs]
    counts = [degree(g.edge_index[1], g.num_nodes, dtype=torch.long) for g in graphs]
    return torch.bincount(torch.cat(counts))
