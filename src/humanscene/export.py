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
from humanscene.render import View
from humanscene.render.views import mesh_names, overlay, scene_meshes, top_side_views
from humanscene.scene import Scene

FLOOR_MARGIN = 0.5  # metres of floor around the meshes in scene.glb
FLOOR_COLOR = (0.75, 0.73, 0.70)
WALL_COLOR = (0.88, 0.87, 0.85)


PNG_LEVEL = 1  # zlib's fastest, as OpenCV writes PNGs: a third of level 6's time


def png_bytes(image: np.ndarray) -> bytes:
    """An image (H, W, 3) uint8 as PNG bytes (``PNG_LEVEL``: a photo-sized
    overlay about 15% larger than at zlib's default)."""
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", compress_level=PNG_LEVEL)
    return buffer.getvalue()


def _part(vertices, faces, material: str, colour) -> trimesh.Trimesh:
    """A mesh with a named PBR material of one colour (RGB in [0, 1])."""
    rgba = [*np.clip(np.asarray(colour, float), 0, 1).tolist(), 1.0]
    visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(
            name=material, baseColorFactor=rgba, metallicFactor=0.0,
            roughnessFactor=0.9, doubleSided=True,
        )
    )  # fmt: skip
    return trimesh.Trimesh(vertices, faces, visual=visual, process=False)


def glb_bytes(meshes, names: list[str] | None = None, layout=None) -> bytes:
    """A binary glTF of render meshes, one named node each (``names``, e.g.
    ``chair_0``, ``person_0``; the material is the name without its number)
    and a floor under them (z = 0); with a ``layout`` box, its floor and its
    four walls instead."""
    names = names or [f"mesh_{i}" for i in range(len(meshes))]
    scene = trimesh.Scene()
    for mesh, name in zip(meshes, names, strict=True):
        material = name.rsplit("_", 1)[0]
        scene.add_geometry(
            _part(mesh.vertices, mesh.faces, material, mesh.color),
            node_name=name, geom_name=name,
        )  # fmt: skip
    quad = [[0, 1, 2], [0, 2, 3]]
    if layout is not None:
        corners = layout.corners().double().numpy()  # top face, then bottom
        top, bottom = corners[:4], corners[4:]
        floor = bottom
        for k in range(4):
            wall = np.stack([bottom[k], bottom[(k + 1) % 4], top[(k + 1) % 4], top[k]])
            scene.add_geometry(
                _part(wall, quad, "wall", WALL_COLOR),
                node_name=f"wall_{k}", geom_name=f"wall_{k}",
            )  # fmt: skip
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
        _part(floor, quad, "floor", FLOOR_COLOR), node_name="floor", geom_name="floor"
    )
    return scene.export(file_type="glb")


def export_scene(
    scene: Scene,
    image: np.ndarray | None,
    out: str | Path,
    body=None,
    meshes: list | None = None,
) -> list[Path]:
    """Write scene.json, scene.glb, views.png and (with the image) overlay.png.

    Args:
        meshes: the scene's :func:`scene_meshes` where the caller made them
            (``body`` is then not used).

    Returns:
        The written paths.
    """
    out = Path(out)
    meshes = scene_meshes(scene, body) if meshes is None else meshes
    files = {
        "scene.glb": glb_bytes(meshes, mesh_names(scene), scene.layout),
        "views.png": png_bytes(top_side_views(scene, meshes)),
    }
    if image is not None:
        view = View.from_camera(scene.camera)
        files["overlay.png"] = png_bytes(overlay(image, meshes, view))
    return write_all_atomic(out, {"scene.json": scene.to_json(indent=1), **files})
