import math

import torch

from humanscene.models.relation import RelationNet, box_relations, sinusoid_encoding


def boxes(k, rng):
    out = torch.rand(k, 4, generator=rng) * 100
    out[:, 2:] += out[:, :2] + 10
    return out


def test_box_relations_hand_computed():
    b = torch.tensor([[0.0, 0, 10, 20], [10.0, 0, 30, 20]])
    rel = box_relations(b)
    # from box 0 to box 1: centre moves 15 px = 1.5 widths of box 0; twice as wide
    assert torch.allclose(
        rel[0, 1], torch.tensor([1.5, 0.0, torch.log(torch.tensor(2.0)), 0.0])
    )
    assert torch.allclose(rel[1, 1], torch.zeros(4))
    enc = sinusoid_encoding(torch.zeros(2, 4))
    assert enc.shape == (2, 64) and torch.allclose(
        enc.view(2, 4, 16)[..., 8:], torch.ones(2, 4, 8)
    )


def test_relations_stay_within_a_frame(rng):
    net = RelationNet(256, heads=16, key_dim=8).eval()
    features = torch.randn(5, 256, generator=rng)
    b = boxes(5, rng)
    groups = torch.tensor([0, 0, 0, 1, 1])
    out = net(features, b, groups)
    changed = features.clone()
    changed[4] += 1.0  # an object of frame 1
    again = net(changed, b, groups)
    assert torch.allclose(out[:3], again[:3], atol=1e-6) and not torch.allclose(
        out[3:], again[3:]
    )
    order = torch.tensor([2, 0, 1, 4, 3])
    assert torch.allclose(
        net(features[order], b[order], groups[order]), out[order], atol=1e-5
    )


def test_an_element_alone_in_its_frame_attends_to_itself(rng):
    """With one element in a frame, the softmax over it is 1: its output is the
    grouped 1x1 map of its own features, whatever the geometry says."""
    net = RelationNet(64, heads=4, key_dim=8).eval()
    features = torch.randn(3, 64, generator=rng)
    out = net(features, boxes(3, rng), torch.tensor([0, 1, 1]))
    alone = net.output(features[:1, :, None])[:, :, 0]
    assert torch.allclose(out[:1], alone, atol=1e-6)


def test_sinusoid_frequencies():
    enc = sinusoid_encoding(torch.tensor([[1.0]]))  # (1, 16): 8 sines, 8 cosines
    frequencies = torch.exp(-2 * torch.arange(8) * math.log(1e4) / 16)
    assert torch.allclose(enc[0, :8], torch.sin(frequencies))
    assert torch.allclose(enc[0, 8:], torch.cos(frequencies))
