"""Reader for PROX (Hassan et al. 2019) with MOVER-style object boxes
(docs/spec.md §10).

Layout under the PROX root (the paths are in :class:`ProxLayout`)::

    recordings/<Scene>_<Subject>_<Seq>/Color/<frame>.jpg   1920x1080, mirrored
    cam2world/<Scene>.json                                  4x4 camera to world
    calibration/Color.json                                  {"camera_mtx": 3x3, ...}
    <fits>/<recording>/results/<frame>/000.pkl              SMPL-X fit, camera frame
    body_segments/<segment>.json                            {"verts_ind": [...]}
    bbox3d/<recording>/bbox3d.json                          object boxes

PROX's colour images are mirrored horizontally (its fitting flips them back),
so the reader flips each image; K and cam2world then apply as they are. A fit
(``global_orient``, ``body_pose`` (63 numbers), ``betas``, ``transl``; axis-angle
SMPL-X parameters in the colour camera's frame) becomes a world-frame Human
through :func:`humanscene.body.smplx_body.human_from_smpl`. Fits that hold only
a VPoser ``pose_embedding`` must be decoded to ``body_pose`` first.

``bbox3d.json`` holds a list of objects ``{"category" (or "class"), "centroid"
(3,), "basis" (3, 3; rows are the box axes), "coeffs" (3,; half sizes)}`` in the
world frame (Total3D's box parameterisation); the box axis closest to the world
z becomes the box's z axis and the box is made gravity-aligned. Categories
are NYU-40 names (Total3D's) mapped onto ours; other classes are left out.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from humanscene.body.smplx_body import human_from_smpl
from humanscene.constants import NYU40_CATEGORIES
from humanscene.data.images import read_rgb
from humanscene.data.synth import FrameSample
from humanscene.errors import InputError
from humanscene.geometry.boxes import BOX_FACES, Box3D
from humanscene.geometry.rotations import axis_angle_to_matrix
from humanscene.geometry.transforms import projected_box, world_to_camera
from humanscene.scene import Camera, Human, Scene, SceneObject

# The paper's split (docs/spec.md §10): these scenes are held out for testing.
PROX_TEST_SCENES = ("N3OpenArea", "MPH1Library", "MPH16")


@dataclass(frozen=True)
class ProxLayout:
    """Where PROX keeps each kind of file, relative to its root."""

    color: str = "recordings/{recording}/Color/{frame}.jpg"
    cam2world: str = "cam2world/{scene}.json"
    calibration: str = "calibration/Color.json"
    fit: str = "{fits}/{recording}/results/{frame}/000.pkl"
    segments: str = "body_segments"
    boxes: str = "bbox3d/{recording}/bbox3d.json"


def _read_json(path: Path, what: str):
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: missing ({what})") from None
    except json.JSONDecodeError as error:
        raise InputError(f"{path}: not valid JSON ({error.msg})") from None


def read_fit(path: Path) -> dict[str, np.ndarray]:
    """A PROX/SMPLify-X result pickle as float arrays."""
    try:
        with open(path, "rb") as f:
            data = pickle.load(f, encoding="latin1")
    except FileNotFoundError:
        raise InputError(f"{path}: missing (SMPL-X fit)") from None
    except (pickle.UnpicklingError, EOFError, AttributeError) as error:
        raise InputError(f"{path}: not a readable fit pickle ({error})") from None
    if "body_pose" not in data:
        raise InputError(
            f"{path}: the fit has no body_pose (only a VPoser pose_embedding?); "
            "decode it with VPoser first"
        )
    out = {}
    for key, size in (
        ("global_orient", 3),
        ("body_pose", 63),
        ("betas", None),
        ("transl", 3),
    ):
        if key not in data:
            raise InputError(f"{path}: the fit lacks {key!r}")
        value = np.asarray(data[key], dtype=np.float64).reshape(-1)
        if size is not None and value.size != size:
            raise InputError(
                f"{path}: {key} must hold {size} numbers; got {value.size}"
            )
        out[key] = value
    return out


def gravity_box(centroid, basis, coeffs) -> Box3D:
    """A Total3D/MOVER box (rows of ``basis`` are axes, ``coeffs`` half sizes) as
    a gravity-aligned Box3D: the axis nearest world z becomes the box's z."""
    basis = np.asarray(basis, float).reshape(3, 3)
    coeffs = np.asarray(coeffs, float).reshape(3)
    up = int(np.argmax(np.abs(basis[:, 2])))
    others = [i for i in range(3) if i != up]
    first = basis[others[0]].copy()
    first[2] = 0.0
    yaw = float(np.arctan2(first[1], first[0]))
    size = 2 * np.array([coeffs[others[0]], coeffs[others[1]], coeffs[up]])
    return Box3D.from_yaw(
        torch.tensor(np.asarray(centroid, float).reshape(3), dtype=torch.float32),
        torch.tensor(size, dtype=torch.float32),
        torch.tensor(yaw, dtype=torch.float32),
    )


class ProxDataset(torch.utils.data.Dataset):
    """PROX frames with a fit, as (image, Scene) samples.

    Args:
        root: the PROX root folder.
        body: an SMPL-X :class:`~humanscene.body.smplx_body.SmplxBody` (licensed
            files from the user); build it with ``segments_dir=<root>/body_segments``
            to use PROX's contact segments.
        split: ``"train"`` (all but the test scenes), ``"test"`` or ``"all"``.
        fits: the fits folder, ``"PROXD"`` or ``"MoSh"`` style.
        layout: the file layout.
    """

    def __init__(
        self,
        root: str | Path,
        body,
        split: str = "test",
        fits: str = "PROXD",
        layout: ProxLayout | None = None,
    ) -> None:
        self.root, self.body, self.fits = Path(root), body, fits
        self.layout = layout or ProxLayout()
        if split not in ("train", "test", "all"):
            raise InputError(
                f"PROX split must be 'train', 'test' or 'all'; got {split!r}"
            )
        recordings_dir = self.root / "recordings"
        if not recordings_dir.is_dir():
            raise InputError(
                f"{self.root}: no recordings/ folder; is this the PROX root?"
            )
        self.frames: list[tuple[str, str]] = []
        for recording in sorted(p.name for p in recordings_dir.iterdir() if p.is_dir()):
            scene = recording.split("_")[0]
            held_out = scene in PROX_TEST_SCENES
            if (split == "test" and not held_out) or (split == "train" and held_out):
                continue
            for image in sorted((recordings_dir / recording / "Color").glob("*.jpg")):
                fit = self._path("fit", recording=recording, frame=image.stem)
                if fit.exists():
                    self.frames.append((recording, image.stem))
        if not self.frames:
            raise InputError(f"{self.root}: no {split} frames with a fit in {fits}/")
        calibration = _read_json(self._path("calibration"), "colour camera calibration")
        try:
            self.K = torch.tensor(calibration["camera_mtx"], dtype=torch.float32)
        except (KeyError, TypeError, ValueError):
            raise InputError(
                f"{self._path('calibration')}: needs a 3x3 'camera_mtx'"
            ) from None

    def _path(self, kind: str, **fields) -> Path:
        return self.root / getattr(self.layout, kind).format(fits=self.fits, **fields)

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, index: int) -> FrameSample:
        recording, frame = self.frames[index]
        scene_name = recording.split("_")[0]
        image_path = self._path("color", recording=recording, frame=frame)
        image = read_rgb(image_path)[:, ::-1].copy()  # PROX colour frames are mirrored
        cam2world = _read_json(
            self._path("cam2world", scene=scene_name), "camera to world"
        )
        camera = Camera(
            self.K,
            image.shape[1],
            image.shape[0],
            torch.tensor(cam2world, dtype=torch.float32),
        )
        human = self._human(self._path("fit", recording=recording, frame=frame), camera)
        objects = self._objects(self._path("boxes", recording=recording), camera)
        scene = Scene(
            camera, objects, [human] if human else [], image=str(image_path),
            meta={"dataset": "PROX", "recording": recording, "frame": frame,
                  "fits": self.fits},
        )  # fmt: skip
        return FrameSample(
            torch.from_numpy(image), None, None, None, scene, image_path.parent
        )

    def _human(self, fit_path: Path, camera: Camera) -> Human | None:
        fit = read_fit(fit_path)
        dtype = torch.float32
        global_orient = axis_angle_to_matrix(
            torch.tensor(fit["global_orient"], dtype=dtype)
        )
        body_pose = axis_angle_to_matrix(
            torch.tensor(fit["body_pose"], dtype=dtype).reshape(21, 3)
        )
        betas = torch.tensor(fit["betas"], dtype=dtype)[: self.body.shape_dim]
        pose, transl = human_from_smpl(
            self.body, global_orient, body_pose, betas,
            torch.tensor(fit["transl"], dtype=dtype), camera.world_from_camera,
        )  # fmt: skip
        with torch.no_grad():
            vertices = self.body(pose[None], betas[None], transl[None]).vertices[0]
        box = self._image_box(vertices, self.body.faces, camera)
        if box is None:
            return None
        return Human(self.body.name, pose, betas, transl, box)

    def _objects(self, path: Path, camera: Camera) -> list[SceneObject]:
        if not path.exists():
            return []
        objects = []
        for i, item in enumerate(_read_json(path, "object boxes")):
            try:
                category = item.get("category", item.get("class"))
                box = gravity_box(item["centroid"], item["basis"], item["coeffs"])
            except (KeyError, TypeError, ValueError, AttributeError) as error:
                raise InputError(
                    f"{path}: object {i} needs category, centroid, basis and "
                    f"coeffs ({error})"
                ) from None
            ours = NYU40_CATEGORIES.get(str(category).lower())
            box2d = self._image_box(box.corners(), BOX_FACES, camera)
            if ours is not None and box2d is not None:
                objects.append(SceneObject(ours, box, box2d))
        return objects

    @staticmethod
    def _image_box(vertices_world, faces, camera: Camera):
        cam = world_to_camera(vertices_world.float(), camera.world_from_camera)
        return projected_box(cam, faces, camera.K, camera.width, camera.height)
