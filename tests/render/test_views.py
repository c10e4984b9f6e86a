import copy

import numpy as np
import torch

from humanscene import Scene
from humanscene.data.images import read_rgb
from humanscene.render import (
    View,
    comparison_row,
    object_mesh,
    overlay,
    scene_meshes,
    top_side_views,
)


def test_scene_views_and_overlay(synth_root):
    folder = next(synth_root.glob("room_*/frame_*"))
    scene = Scene.load(folder / "scene.json")
    meshes = scene_meshes(scene)
    assert len(meshes) == len(scene.objects) + 1
    image = read_rgb(folder / "rgb.png")
    drawn = overlay(image, meshes, View.from_camera(scene.camera))
    assert drawn.shape == image.shape
    # the person's box region changes, the image's top-left corner (wall) rarely does
    x0, y0, x1, y1 = scene.humans[0].box2d.int().tolist()
    assert np.abs(drawn[y0:y1, x0:x1].astype(int) - image[y0:y1, x0:x1]).mean() > 5
    views = top_side_views(scene, meshes, size=128)
    assert views.shape == (128, 256, 3)
    assert len(np.unique(views.reshape(-1, 3), axis=0)) > 20


def test_a_layout_is_outlined_in_the_views(synth_root):
    """The room's box drawn as its floor outline: four low bars along the
    bottom edges, dark in the top view."""
    from humanscene.geometry.boxes import Box3D
    from humanscene.render.views import LAYOUT_COLOR, layout_outline

    folder = next(synth_root.glob("room_*/frame_*"))
    scene = Scene.load(folder / "scene.json")
    layout = Box3D.from_yaw(torch.tensor([0.0, 0, 1.3]), torch.tensor([4.0, 3.0, 2.6]),
                            torch.tensor(0.3))  # fmt: skip
    bars = layout_outline(layout)
    assert len(bars) == 4 and all(b.vertices[:, 2].max() <= 0.031 for b in bars)
    points = np.concatenate([b.vertices for b in bars])[:, :2]
    c, s = np.cos(0.3), np.sin(0.3)
    local = points @ np.array([[c, -s], [s, c]])  # into the layout's axes
    assert np.allclose(local.max(0), [2.03, 1.53], atol=1e-3)  # half size + bar
    meshes = scene_meshes(scene)
    plain = top_side_views(scene, meshes, size=128)
    scene.layout = layout
    outlined = top_side_views(scene, meshes, size=128)
    dark = np.round(np.asarray(LAYOUT_COLOR) * 255)
    near = (np.abs(outlined[:, :128].astype(float) - dark) < 60).all(axis=2)
    assert near.sum() > 50 and not np.array_equal(plain, outlined)


def test_objects_keep_their_parts_and_boxes_stand_in(synth_root):
    scene = Scene.load(next(synth_root.glob("room_*/frame_*/scene.json")))
    piece = scene.objects[0]
    vertices, faces = object_mesh(piece)
    assert len(faces) == 12 * len(piece.params["parts"])  # one box per part
    corners = piece.box.corners().double().numpy()
    assert np.allclose(vertices.min(0), corners.min(0), atol=1e-5)
    plain = copy.deepcopy(piece)
    plain.params = {}
    vertices, faces = object_mesh(plain)
    assert len(vertices) == 8 and len(faces) == 12


def test_a_comparison_row_holds_four_tiles(synth_root, anny_body):
    folder = next(synth_root.glob("room_*/frame_*"))
    truth = Scene.load(folder / "scene.json")
    pred = copy.deepcopy(truth)
    pred.humans[0].transl = pred.humans[0].transl + torch.tensor([0.3, 0.0, 0.0])
    image = read_rgb(folder / "rgb.png")
    row = comparison_row(image, pred, truth, anny_body, height=80)
    width = round(image.shape[1] * 80 / image.shape[0])
    assert row.shape == (80, 2 * width + 2 * 160, 3)  # image, overlay, 2 x (top|side)
    assert not np.array_equal(row[:, 2 * width : 2 * width + 160],
                              row[:, 2 * width + 160 :])  # fmt: skip
