import numpy as np
import pytest

from humanscene.constants import OBJECT_CATEGORIES, SIZE_PRIORS
from humanscene.furniture import Furniture, make_furniture, template_furniture


@pytest.mark.parametrize("category", OBJECT_CATEGORIES)
def test_parts_fill_the_box_exactly(category):
    rng = np.random.default_rng(0)
    for _ in range(50):
        piece = make_furniture(category, rng)
        vertices, faces, owner = piece.mesh()
        assert np.allclose(vertices.min(0), -piece.size / 2, atol=1e-9)
        assert np.allclose(vertices.max(0), piece.size / 2, atol=1e-9)
        assert all((p.size > 0).all() for p in piece.parts)
        assert len(owner) == len(faces) == 12 * len(piece.parts)


@pytest.mark.parametrize("category", OBJECT_CATEGORIES)
def test_sizes_follow_the_priors(category):
    rng = np.random.default_rng(1)
    sizes = np.stack([make_furniture(category, rng).size for _ in range(300)])
    prior = np.asarray(SIZE_PRIORS[category])
    assert np.all(np.abs(np.median(sizes, 0) / prior - 1) < 0.2)
    assert sizes.std(0).max() > 0.01  # they vary


@pytest.mark.parametrize(
    ("category", "kind"),
    [
        ("chair", "seat"),
        ("sofa", "seat"),
        ("bed", "mattress"),
        ("table", "top"),
        ("desk", "top"),
    ],
)
def test_support_surfaces_lie_on_a_part_top(category, kind):
    rng = np.random.default_rng(2)
    for _ in range(20):
        piece = make_furniture(category, rng)
        surface = piece.surface(kind)
        tops = [p.center[2] + p.size[2] / 2 for p in piece.parts]
        assert min(abs(surface.center[2] - t) for t in tops) < 1e-9
        assert (
            np.abs(surface.center[:2]) + surface.size / 2 <= piece.size[:2] / 2 + 1e-9
        ).all()
        floor_height = surface.center[2] + piece.size[2] / 2
        assert 0.3 < floor_height < 0.9


def test_params_rebuild_the_same_piece():
    piece = make_furniture("sofa", np.random.default_rng(3))
    again = Furniture.from_params("sofa", piece.size, piece.params())
    assert np.allclose(again.mesh()[0], piece.mesh()[0], atol=1e-6)
    assert again.surface("seat").size == pytest.approx(
        piece.surface("seat").size, abs=1e-6
    )


def test_a_template_fills_the_box_it_is_given():
    size = np.array([0.7, 0.6, 1.1])
    piece = template_furniture("chair", size)
    vertices, _, _ = piece.mesh()
    assert np.allclose(vertices.max(0) - vertices.min(0), size, atol=1e-9)
    assert piece.surface("seat") is not None
    again = template_furniture("chair", size)
    assert np.allclose(again.mesh()[0], vertices)  # the same template every time
    plain = template_furniture("lamp", size)  # no template: the box itself
    assert [p.name for p in plain.parts] == ["box"]
