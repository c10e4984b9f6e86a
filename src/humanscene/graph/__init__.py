"""Scenes as graphs of 3D boxes (docs/spec.md §4)."""

from humanscene.graph.scene_graph import (
    EDGE_DIM,
    NODE_DIM,
    build_scene_graph,
    build_scene_graphs,
    complete_edges,
    degree_histogram,
    edge_features,
    frame_graphs,
    graph_from_scene,
    node_dim,
    node_features,
    node_type_ids,
    scene_boxes,
)

__all__ = [
    "EDGE_DIM",
    "NODE_DIM",
    "build_scene_graph",
    "build_scene_graphs",
    "complete_edges",
    "degree_histogram",
    "edge_features",
    "frame_graphs",
    "graph_from_scene",
    "node_dim",
    "node_features",
    "node_type_ids",
    "scene_boxes",
]
