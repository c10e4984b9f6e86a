"""Pictures of a Scene: meshes over the photo, top and side views (the paper's
Fig. 3), and rows comparing a reconstruction with its ground truth."""

from __future__ import annotations

import numpy as np
import torch
from PIL import Image

from humanscene.body import load_body_model
from humanscene.furniture import Furniture
from humanscene.geometry.boxes import BOX_FACES, Box3D
from humanscene.render.renderer import (
    Light,
    Renderer,
    RenderMesh,
    View,
    shared_renderer,
)
from humanscene.scene import Scene, SceneObject

CATEGORY_COLORS = {
    "chair": (0.95, 0.75, 0.1), "sofa": (0.9, 0.3, 0.3), "table": (0.3, 0.75, 0.95),
    "desk": (0.3, 0.45, 0.95), "bed": (0.75, 0.35, 0.95), "cabinet": (0.45, 0.9, 0.45),
    "shelf": (0.1, 0.7, 0.5),
}  # fmt: skip
HUMAN_COLOR = (0.95, 0.6, 0.45)
OTHER_COLOR = (0.7, 0.7, 0.7)
BACKGROUND = np.array([235, 235, 240], dtype=np.uint8)
LAYOUT_COLOR = (0.25, 0.25, 0.3)  # the room's outline in the views


def object_mesh(obj: SceneObject) -> tuple[np.ndarray, np.ndarray]:
    """World vertices and faces of an object: its own mesh, else the parts its
    params describe (synthetic furniture), else its box."""
    if obj.mesh_vertices is not None:
        return obj.mesh_vertices.numpy(), obj.mesh_faces.numpy()
    transform = np.eye(4)
    transform[:3, :3] = obj.box.rotation.double().numpy()
    transform[:3, 3] = obj.box.center.double().numpy()
    if obj.params.get("parts"):
        piece = Furniture.from_params(
            obj.category, obj.box.size.double().numpy(), obj.params
        )
        vertices, faces, _ = piece.mesh()
        return vertices @ transform[:3, :3].T + transform[:3, 3], faces
    return obj.box.corners().double().numpy(), BOX_FACES.numpy()


def scene_meshes(scene: Scene, body=None) -> list[RenderMesh]:
    """Render meshes of a scene's objects (instance = index) and humans
    (instances after the objects), coloured by category.

    Args:
        body: the humans' body model; loaded from their ``body_model`` name
            when None (anny needs no files).
    """
    meshes = []
    for i, obj in enumerate(scene.objects):
        vertices, faces = object_mesh(obj)
        color = np.asarray(CATEGORY_COLORS.get(obj.category, OTHER_COLOR))
        meshes.append(RenderMesh(vertices, faces, color, i))
    for j, (vertices, faces) in enumerate(_human_meshes(scene.humans, body)):
        meshes.append(
            RenderMesh(
                vertices.double().numpy(), faces.numpy(), np.asarray(HUMAN_COLOR),
                len(scene.objects) + j,
            )
        )  # fmt: skip
    return meshes


def _human_meshes(humans: list, body=None) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Each human's posed vertices and the faces, the humans of one body
    model posed in one call (``body``, else loaded by their names)."""
    out: list = [None] * len(humans)
    for name in sorted({h.body_model for h in humans}):
        model = body if body is not None else load_body_model(name)
        index = [j for j, h in enumerate(humans) if h.body_model == name]
        with torch.no_grad():
            posed = model(
                torch.stack([humans[j].pose for j in index]),
                torch.stack([humans[j].shape for j in index]),
                torch.stack([humans[j].transl for j in index]),
            )
        for k, j in enumerate(index):
            out[j] = (posed.vertices[k], model.faces)
    return out


def mesh_names(scene: Scene) -> list[str]:
    """Names of :func:`scene_meshes`' meshes in their order: ``chair_0``, ...,
    then ``person_0``, ... (scene.glb's nodes, the viewer's)."""
    objects = [f"{o.category}_{i}" for i, o in enumerate(scene.objects)]
    return objects + [f"person_{j}" for j in range(len(scene.humans))]


def overlay(
    image: np.ndarray,
    meshes: list[RenderMesh],
    view: View,
    alpha: float = 0.6,
    renderer: Renderer | None = None,
) -> np.ndarray:
    """Meshes drawn over an image, half transparent.

    Args:
        image: (H, W, 3) uint8 of the view's size.

    Returns:
        (H, W, 3) uint8.
    """
    renderer = renderer or shared_renderer(view.width, view.height)
    out = renderer.render(meshes, view, Light(ambient=0.5))
    drawn = (out.depth > 0)[..., None]
    blend = (1 - alpha) * image.astype(np.float32) + alpha * out.color.astype(
        np.float32
    )
    return np.where(drawn, blend, image).round().astype(np.uint8)


def layout_outline(layout: Box3D, width: float = 0.06) -> list[RenderMesh]:
    """The layout box's floor edges as four low bars (3 cm high): the room's
    outline in the top and side views, where walls would hide the inside."""
    bottom = layout.corners().double()[4:]  # the bottom face, counter-clockwise
    bars = []
    for k in range(4):
        a, b = bottom[k], bottom[(k + 1) % 4]
        direction = b - a
        yaw = torch.atan2(direction[1], direction[0])
        size = torch.tensor([float(direction.norm()) + width, width, 0.03])
        center = (a + b) / 2
        center[2] = 0.015
        bar = Box3D.from_yaw(center, size.double(), yaw)
        color = np.asarray(LAYOUT_COLOR)
        bars.append(RenderMesh(bar.corners().numpy(), BOX_FACES.numpy(), color, -1))
    return bars


def _floor(center: np.ndarray, half: float) -> RenderMesh:
    corners = center + np.array(
        [[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]]
    )
    corners[:, 2] = 0.0
    return RenderMesh(
        corners, np.array([[0, 1, 2], [0, 2, 3]]), np.full(3, 0.85), -1, "tiles", 1.0
    )


def top_side_views(
    scene: Scene, meshes: list[RenderMesh], size: int = 384, margin: float = 0.4
) -> np.ndarray:
    """Top and side views of the meshes, side by side on a floor grid (with
    the scene's layout, its outline on the floor).

    Both look across the camera's heading: the top view from above with the
    camera's forward up the image, the side view from the camera's right with
    the forward direction to the right of the image.

    Returns:
        (size, 2 * size, 3) uint8.
    """
    if scene.layout is not None:
        meshes = [*meshes, *layout_outline(scene.layout)]
    points = (
        np.concatenate([m.vertices for m in meshes]) if meshes else np.zeros((1, 3))
    )
    low, high = points.min(0), points.max(0)
    center = (low + high) / 2
    extent = float(max((high - low).max(), 1.0)) + 2 * margin
    forward = scene.camera.world_from_camera[:3, 2].double().numpy()
    forward[2] = 0.0
    norm = np.linalg.norm(forward)
    forward = forward / norm if norm > 1e-6 else np.array([0.0, 1.0, 0.0])
    right = np.array([forward[1], -forward[0], 0.0])
    floor = _floor(center, extent)
    renderer = shared_renderer(size, size)
    top = View.orthographic_view(
        center, [0.0, 0.0, -1.0], right, (extent, extent), size, size
    )
    side = View.orthographic_view(center, -right, forward, (extent, extent), size, size)
    light = Light(np.array([0.3, 0.4, -1.0]), ambient=0.45)
    images = []
    for view in (top, side):
        out = renderer.render([floor, *meshes], view, light)
        images.append(np.where((out.depth > 0)[..., None], out.color, BACKGROUND))
    return np.concatenate(images, axis=1).astype(np.uint8)


def comparison_row(
    image: np.ndarray, pred: Scene, truth: Scene, body=None, height: int = 160
) -> np.ndarray:
    """One row of a qualitative sheet, ``height`` pixels tall: the image, the
    prediction over it, the prediction's top and side views, the truth's.

    Returns:
        (height, W, 3) uint8.
    """
    meshes = scene_meshes(pred, body)
    view = View.from_camera(pred.camera)
    tiles = [
        image,
        overlay(image, meshes, view),
        top_side_views(pred, meshes),
        top_side_views(truth, scene_meshes(truth, body)),
    ]
    resized = []
    for tile in tiles:
        width = round(tile.shape[1] * height / tile.shape[0])
        resized.append(np.asarray(Image.fromarray(tile).resize((width, height))))
    return np.concatenate(resized, axis=1)
