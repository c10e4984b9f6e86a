import torch
from torch_geometric.data import Batch

from humanscene.config import DiscriminatorConfig
from humanscene.geometry import Box3D
from humanscene.graph import build_scene_graph, degree_histogram, scene_boxes
from humanscene.models.discriminator import GraphDiscriminator, build_discriminator


def test_node_permutation_permutes_the_graph(rng):
    boxes = Box3D.from_yaw(
        torch.randn(6, 3, generator=rng),
        torch.rand(6, 3, generator=rng) + 0.2,
        torch.randn(6, generator=rng),
    )
    order = torch.randperm(6, generator=rng)
    graph, permuted = build_scene_graph(boxes), build_scene_graph(boxes[order])
    assert torch.allclose(permuted.x, graph.x[order])
    edges = {
        tuple(e): a
        for e, a in zip(graph.edge_index.T.tolist(), graph.edge_attr, strict=True)
    }
    for (s, t), attr in zip(
        permuted.edge_index.T.tolist(), permuted.edge_attr, strict=True
    ):
        assert torch.allclose(attr, edges[(int(order[s]), int(order[t]))])
    model = GraphDiscriminator(degree_histogram([graph])).eval()
    assert torch.allclose(
        model(Batch.from_data_list([graph])),
        model(Batch.from_data_list([permuted])),
        atol=1e-4,
    )


def test_gradients_reach_body_vertices_and_box_yaw(anny_body):
    pose = torch.eye(3).repeat(1, 24, 1, 1).requires_grad_()
    vertices = anny_body(
        pose, torch.full((1, 6), 0.5), torch.tensor([[0.0, 0.0, 0.9]])
    ).vertices[0]
    yaw = torch.tensor([0.3, -1.0], requires_grad=True)
    objects = Box3D.from_yaw(
        torch.tensor([[1.0, 0, 0.4], [0, 1.5, 0.45]]),
        torch.tensor([[0.5, 0.5, 0.8], [1.2, 0.8, 0.9]]),
        yaw,
    )
    boxes = scene_boxes(objects, vertices, anny_body.segments)
    assert boxes.batch_shape == (9,)
    graph = build_scene_graph(boxes)
    model = GraphDiscriminator(degree_histogram([graph])).eval()
    model(Batch.from_data_list([graph])).sum().backward()
    for tensor in (pose, yaw):
        assert torch.isfinite(tensor.grad).all() and tensor.grad.abs().sum() > 0


def test_batches_of_scenes_of_different_sizes(rng):
    graphs = [
        build_scene_graph(
            Box3D.from_yaw(
                torch.randn(p, 3, generator=rng),
                torch.rand(p, 3, generator=rng) + 0.2,
                torch.randn(p, generator=rng),
            )
        )
        for p in (8, 13, 10)
    ]
    batch = Batch.from_data_list(graphs)
    assert batch.edge_attr.shape == (8 * 7 + 13 * 12 + 10 * 9, 172)
    model = GraphDiscriminator(degree_histogram(graphs)).eval()
    together = model(batch)
    alone = torch.cat([model(Batch.from_data_list([g])) for g in graphs])
    assert together.shape == (3,) and torch.allclose(together, alone, atol=1e-4)


def test_build_discriminator_takes_the_config_widths():
    graph = build_scene_graph(
        Box3D.from_yaw(torch.zeros(3, 3), torch.ones(3, 3), torch.zeros(3))
    )
    config = DiscriminatorConfig(hidden=20, layers=2, towers=4, head=(8,))
    model = build_discriminator(config, degree_histogram([graph]))
    assert len(model.convs) == 2 and model.encoder.out_features == 20
    assert [m.out_features for m in model.head if hasattr(m, "out_features")] == [8, 1]
    assert model(Batch.from_data_list([graph, graph])).shape == (2,)
