import math

import pytest
import torch
from torch_geometric.data import Batch

from humanscene.constants import CONTACT_SEGMENTS, NODE_TYPES
from humanscene.geometry import Box3D
from humanscene.graph import (
    build_scene_graph,
    build_scene_graphs,
    complete_edges,
    degree_histogram,
    frame_graphs,
    graph_from_scene,
    node_dim,
    node_type_ids,
)


def two_boxes() -> Box3D:
    # A: 2 m cube at the origin; B: 2 m cube at x = 3, turned 90 degrees
    return Box3D.from_yaw(
        torch.tensor([[0.0, 0, 0], [3.0, 0, 0]]),
        torch.full((2, 3), 2.0),
        torch.tensor([0.0, math.pi / 2]),
    )


def test_two_box_features_hand_computed():
    graph = build_scene_graph(two_boxes())
    assert graph.x.shape == (2, 24) and graph.edge_attr.shape == (2, 172)
    assert graph.edge_index.tolist() == [[0, 1], [1, 0]]  # row 0 source, row 1 target
    # centred on the mean corner (1.5, 0, 0): A's corner 0 (+,+,+) is (1, 1, 1)
    assert torch.allclose(graph.x[0, :3], torch.tensor([-0.5, 1.0, 1.0]))
    a_to_b = graph.edge_attr[0]
    # distances, row-major over (corner of A, corner of B)
    assert a_to_b[0 * 8 + 0] == pytest.approx(1.0)  # (1,1,1) to (2,1,1)
    assert a_to_b[6 * 8 + 0] == pytest.approx(math.sqrt(17))  # (-1,-1,-1) to (2,1,1)
    crosses = a_to_b[64:].reshape(6, 6, 3)
    # A's +x with B's +x (world +y): z; A's +y with B's +y (world -x): z
    assert torch.allclose(crosses[0, 0], torch.tensor([0.0, 0, 1]), atol=1e-6)
    assert torch.allclose(crosses[2, 2], torch.tensor([0.0, 0, 1]), atol=1e-6)
    assert torch.allclose(crosses[4, 4], torch.zeros(3), atol=1e-6)  # +z with +z
    assert torch.allclose(crosses[0, 2], torch.zeros(3), atol=1e-6)  # x with -x
    # the reverse edge swaps the roles of the boxes
    b_to_a = graph.edge_attr[1]
    assert torch.allclose(b_to_a[:64].reshape(8, 8), a_to_b[:64].reshape(8, 8).T)
    assert torch.allclose(
        b_to_a[64:].reshape(6, 6, 3), -crosses.transpose(0, 1), atol=1e-6
    )


def test_uncentred_features_are_the_raw_corners():
    graph = build_scene_graph(two_boxes(), center=False)
    assert torch.allclose(graph.x[1, :3], torch.tensor([2.0, 1.0, 1.0]), atol=1e-6)


def test_fast_batched_build_matches_one_by_one(rng):
    boxes = Box3D.from_yaw(
        torch.randn(5, 13, 3, generator=rng),
        torch.rand(5, 13, 3, generator=rng) + 0.1,
        torch.randn(5, 13, generator=rng),
    )
    types = torch.randint(len(NODE_TYPES), (13,), generator=rng)
    fast = build_scene_graphs(boxes, types)
    slow = Batch.from_data_list([build_scene_graph(boxes[b], types) for b in range(5)])
    for key in ("x", "edge_index", "edge_attr", "batch", "ptr"):
        assert torch.allclose(getattr(fast, key).float(), getattr(slow, key).float()), (
            key
        )
    assert fast.num_graphs == 5 and fast.x.shape == (65, 24 + len(NODE_TYPES))


def test_degree_histogram_and_edges():
    assert complete_edges(3).tolist() == [[0, 0, 1, 1, 2, 2], [1, 2, 0, 2, 0, 1]]
    graphs = [
        build_scene_graph(two_boxes()),
        build_scene_graph(Box3D.cat([two_boxes(), two_boxes()])),
    ]
    assert degree_histogram(graphs).tolist() == [0, 2, 0, 4]
    assert node_type_ids(["chair", "gluteus", "lamp"]).tolist() == [
        0,
        11,
        len(NODE_TYPES) - 1,
    ]


def test_graph_from_a_dataset_scene(synth_root, anny_body):
    from humanscene import Scene

    scene = Scene.load(next(synth_root.glob("room_*/frame_*/scene.json")))
    graph = graph_from_scene(scene, anny_body, node_type=True)
    assert graph.num_nodes == len(scene.objects) + 7
    assert graph.x.shape[1] == 24 + len(NODE_TYPES)


def test_frame_graphs_split_a_batch_by_frame(rng):
    objects = Box3D.from_yaw(
        torch.randn(5, 3, generator=rng),
        torch.rand(5, 3, generator=rng) + 0.2,
        torch.randn(5, generator=rng),
    )
    human = Box3D.from_yaw(
        torch.randn(2, 7, 3, generator=rng),
        torch.rand(2, 7, 3, generator=rng) + 0.1,
        torch.randn(2, 7, generator=rng),
    )
    frames = torch.tensor([0, 0, 1, 1, 1])
    categories = torch.tensor([0, 1, 2, 3, 4])
    graphs = frame_graphs(objects, frames, categories, human, node_type=True)
    assert [g.num_nodes for g in graphs] == [2 + 7, 3 + 7]
    alone = build_scene_graph(
        Box3D.cat([objects[2:], human[1]]),
        node_type_ids(["table", "desk", "bed", *CONTACT_SEGMENTS]),
    )
    assert torch.allclose(graphs[1].x, alone.x) and graphs[1].x.shape[1] == node_dim(
        True
    )
    assert torch.allclose(graphs[1].edge_attr, alone.edge_attr)
    assert node_dim() == 24
