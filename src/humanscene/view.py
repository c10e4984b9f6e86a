"""``humanscene view OUT/``: a reconstruction in an interactive 3D page in the
browser, served by viser (its web client comes inside its wheel; nothing is
fetched): the people and furniture with labels, the floor, the camera's
frustum with the photo in it, and the true scene beside the prediction where
``OUT/truth.json`` exists (a toggle switches them).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

from humanscene.errors import InputError
from humanscene.render.views import mesh_names, scene_meshes
from humanscene.scene import Scene

DEFAULT_PORT = 8080
FRUSTUM_SCALE = 0.3  # metres from the camera centre to the image plane


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    return np.array([w, x, y, z])


def add_scene(server, scene: Scene, root: str, body=None) -> list[str]:
    """The scene's meshes and labels under ``root`` (e.g. ``/prediction``);
    returns the node names added."""
    names = []
    meshes = scene_meshes(scene, body)
    labels = [o.category for o in scene.objects]
    labels += [f"person {j}" for j in range(len(scene.humans))]
    for mesh, name, label in zip(meshes, mesh_names(scene), labels, strict=True):
        node = f"{root}/{name}"
        server.scene.add_mesh_simple(
            node, vertices=mesh.vertices.astype(np.float32),
            faces=mesh.faces.astype(np.uint32),
            color=tuple(int(c * 255) for c in np.clip(mesh.color, 0, 1)),
            flat_shading=False,
        )  # fmt: skip
        top = mesh.vertices[mesh.vertices[:, 2].argmax()]
        server.scene.add_label(f"{node}/label", text=label, position=tuple(top))
        names.append(node)
    return names


def add_camera(server, scene: Scene, image: np.ndarray | None) -> str:
    """The camera's frustum at its pose, the photo on its image plane."""
    camera = scene.camera
    K = camera.K.double().numpy()
    pose = camera.world_from_camera.double().numpy()
    fov = 2 * np.arctan(camera.height / 2 / K[1, 1])
    server.scene.add_camera_frustum(
        "/camera", fov=float(fov), aspect=camera.width / camera.height,
        scale=FRUSTUM_SCALE, image=image, wxyz=_wxyz(pose[:3, :3]),
        position=tuple(pose[:3, 3]),
    )  # fmt: skip
    return "/camera"


def _photo(folder: Path, scene: Scene) -> np.ndarray | None:
    for path in (scene.image, folder / "overlay.png"):
        if path and Path(path).is_file():
            with Image.open(path) as photo:
                return np.asarray(photo.convert("RGB"))
    return None


@dataclass
class Viewer:
    """A running viewer: its viser server, the URL it serves, the scene
    nodes it shows."""

    server: object
    url: str
    nodes: list[str]

    def stop(self) -> None:
        self.server.stop()


def serve(folder: str | os.PathLike, port: int = DEFAULT_PORT, host="127.0.0.1"):
    """Start the viewer on a reconstruction folder (viser moves to the next
    free port when ``port`` is taken; the URL says the one it got)."""
    import viser  # its server starts threads; loaded only to view

    folder = Path(folder)
    path = folder / "scene.json" if folder.is_dir() else folder
    if not path.is_file():
        raise InputError(f"{folder}: no scene.json in it; give a reconstruct --out")
    scene = Scene.load(path)
    truth_path = path.with_name("truth.json")
    truth = Scene.load(truth_path) if truth_path.is_file() else None
    server = viser.ViserServer(host=host, port=port, verbose=False)
    server.scene.set_up_direction("+z")
    server.scene.add_grid("/floor", width=20, height=20, plane="xy")
    shown = server.scene.add_frame("/prediction", show_axes=False)
    nodes = add_scene(server, scene, "/prediction")
    nodes.append(add_camera(server, scene, _photo(path.parent, scene)))
    if truth is not None:
        hidden = server.scene.add_frame("/truth", show_axes=False, visible=False)
        nodes += add_scene(server, truth, "/truth")
        toggle = server.gui.add_checkbox("show the true scene", initial_value=False)

        @toggle.on_update
        def _(_event) -> None:
            hidden.visible, shown.visible = toggle.value, not toggle.value

    return Viewer(server, f"http://{host}:{server.get_port()}", nodes)
