import torch

from humanscene.geometry.boxes2d import (
    box_centre,
    box_size,
    focal_length,
    from_principal_point,
)


def test_centres_sizes_and_the_principal_point():
    boxes = torch.tensor([[10.0, 20, 50, 100], [0, 0, 4, 2]])
    assert box_centre(boxes).tolist() == [[30, 60], [2, 1]]
    assert box_size(boxes).tolist() == [[40, 80], [4, 2]]
    K = torch.tensor([[[300.0, 0, 160], [0, 310, 120], [0, 0, 1]]]).expand(2, 3, 3)
    assert focal_length(K).tolist() == [305.0, 305.0]
    assert from_principal_point(box_centre(boxes), K).tolist() == [
        [-130, -60],
        [-158, -119],
    ]
