"""Files a person can open: ``scene.json``, ``scene.glb`` (body, objects and
floor for any glTF viewer), ``overlay.png`` (meshes over the photo) and
``views.png`` (top and side views, like the paper's Fig. 3). Every file is
written atomically: a failed export leaves no half-written file."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from humanscene.files import write_all_atomic
from humanscene.render import Renderer, View
from humanscene.render.views import overlay, scene_meshes, top_side_views
from humanscene.scene import Scene

FLOOR_MARGIN = 0.5  # metres of floor around the meshes in scene.glb


def png_bytes(image: np.ndarray) -> bytes:
    """An image (H, W, 3) uint8 as PNG bytes."""
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return buffer.getvalue()


def glb_bytes(meshes, layout=None) -> bytes:
    """A binary glTF of render meshes (their colours as vertex colours) and a
    floor under them (z = 0); with a ``layout`` box, its floor and its four
    walls instead."""
    scene = trimesh.Scene()
    for i, mesh in enumerate(meshes):
        colour = np.append(np.clip(mesh.color, 0, 1) * 255, 255).astype(np.uint8)
        scene.add_geometry(
            trimesh.Trimesh(
                mesh.vertices,
                mesh.faces,
                vertex_colors=np.tile(colour, (len(mesh.vertices), 1)),
                process=False,
            ),
            node_name=f"mesh_{i}",
        )
    if layout is not None:
        corners = layout.corners().double().numpy()  # top face, then bottom
        top, bottom = corners[:4], corners[4:]
        floor = bottom
        for k in range(4):
            wall = np.stack([bottom[k], bottom[(k + 1) % 4], top[(k + 1) % 4], top[k]])
            scene.add_geometry(
                trimesh.Trimesh(wall, [[0, 1, 2], [0, 2, 3]], process=False),
                node_name=f"wall_{k}",
            )
    else:
        points = (
            np.concatenate([m.vertices for m in meshes]) if meshes else np.zeros((1, 3))
        )
        low, high = points.min(0) - FLOOR_MARGIN, points.max(0) + FLOOR_MARGIN
        floor = np.array(
            [[low[0], low[1], 0], [high[0], low[1], 0], [high[0], high[1], 0],
             [low[0], high[1], 0]]
        )  # fmt: skip
    scene.add_geometry(
        trimesh.Trimesh(floor, [[0, 1, 2], [0, 2, 3]], process=False),
        node_name="floor",
    )
    return scene.export(file_type="glb")


def export_scene(
    scene: Scene, image: np.ndarray | None, out: str | Path, body=None
) -> list[Path]:
    """Write scene.json, scene.glb, views.png and (with the image) overlay.png.

    Returns:
        The written paths.
    """
    out = Path(out)
    meshes = scene_meshes(scene, body)
    files = {
        "scene.glb": glb_bytes(meshes, scene.layout),
        "views.png": png_bytes(top_side_views(scene, meshes)),
    }
    if image is not None:
        view = View.from_camera(scene.camera)
        renderer = Renderer(scene.camera.width, scene.camera.height)
        files["overlay.png"] = png_bytes(
            overlay(image, meshes, view, renderer=renderer)
        )
    return write_all_atomic(out, {"scene.json": scene.to_json(indent=1), **files})
