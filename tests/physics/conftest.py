import pytest
import torch

from humanscene.furniture import template_furniture
from humanscene.geometry.boxes import Box3D
from humanscene.scene import SceneObject


@pytest.fixture
def chair():
    """A template chair 0.5 x 0.5 x 0.88 m at (x, 2, z), turned by yaw."""

    def make(x: float, z: float = 0.44, yaw: float = 0.0) -> SceneObject:
        box = Box3D.from_yaw(torch.tensor([x, 2.0, z]), torch.tensor([0.5, 0.5, 0.88]),
                             torch.tensor(yaw))  # fmt: skip
        piece = template_furniture("chair", box.size.double().numpy())
        return SceneObject("chair", box, torch.tensor([0.0, 0, 10, 10]),
                           params=piece.params())  # fmt: skip

    return make
