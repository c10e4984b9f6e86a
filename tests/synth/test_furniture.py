import numpy as np
import pytest

from humanscene.furniture import make_furniture
from humanscene.synth.furniture import Placed


def test_placed_parts_match_the_placed_mesh():
    placed = Placed(make_furniture("chair", np.random.default_rng(4)), 1.0, -2.0, 0.7)
    vertices, _, _ = placed.mesh()
    corners = placed.part_boxes().corners().numpy().reshape(-1, 3)
    assert np.allclose(np.sort(vertices, 0), np.sort(corners, 0), atol=1e-6)
    box = placed.box()
    assert float(box.yaw) == pytest.approx(0.7, abs=1e-6)
    assert float(box.center[2]) == pytest.approx(placed.furniture.size[2] / 2, abs=1e-6)
