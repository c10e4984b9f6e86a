"""The one data model: a camera, objects and humans in one metric world frame.

Every stage speaks :class:`Scene`: dataset ground truth, predictions, the
reconstruct output and the evaluator's inputs. Its JSON form (``Scene.save`` /
``Scene.load``) is the interchange format on disk, versioned and validated.

Frames: camera frame OpenCV (x right, y down, z forward); world frame z up, the
floor at z = 0, metres. Tensors are float32 (masks bool, faces int64).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from humanscene.constants import (
    BODY_MODELS,
    BOX2D_SLACK_PX,
    MAX_IMAGE_SIDE,
    OBJECT_CATEGORIES,
    ROTATION_ATOL,
)
from humanscene.errors import SceneFormatError
from humanscene.files import write_atomic
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.rotations import rotation_error
from humanscene.geometry.transforms import (
    camera_to_world,
    invert_rigid,
    project,
    world_to_camera,
)

SCENE_FORMAT = "humanscene.scene"
SCHEMA_VERSION = 1


# ---------------------------------------------------------------- validation


def _tensor(value: Any, shape: tuple[int | None, ...], name: str) -> Tensor:
    """A finite float32 tensor of ``shape`` (None: any length) from a list or tensor."""
    try:
        tensor = torch.as_tensor(
            value.detach() if isinstance(value, Tensor) else value,
            dtype=torch.float32,
        )
    except (TypeError, ValueError) as error:
        raise SceneFormatError(f"{name} must be an array of numbers") from error
    if tensor.dim() != len(shape) or any(
        n is not None and n != m for n, m in zip(shape, tensor.shape, strict=False)
    ):
        want = "x".join("N" if n is None else str(n) for n in shape) or "a number"
        raise SceneFormatError(
            f"{name} must have shape {want}; got {tuple(tensor.shape)}"
        )
    if not _finite(tensor):
        raise SceneFormatError(f"{name} must be finite; it holds NaN or infinity")
    return tensor


def _finite(tensor: Tensor) -> bool:
    """Whether every value is finite (by numpy on the CPU: for the few values
    of a box or a pose, a tenth of torch's time)."""
    if tensor.device.type == "cpu":
        return bool(np.isfinite(tensor.numpy()).all())
    return bool(torch.isfinite(tensor).all())


def _rotation(value: Any, name: str) -> Tensor:
    rotation = _tensor(value, (3, 3), name)
    if rotation_error(rotation.double()) > ROTATION_ATOL:
        raise SceneFormatError(
            f"{name} must be a rotation matrix (orthonormal, det +1)"
        )
    return rotation


def _positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
        raise SceneFormatError(f"{name} must be a positive integer; got {value!r}")
    if value > MAX_IMAGE_SIDE:
        raise SceneFormatError(
            f"{name} must be at most {MAX_IMAGE_SIDE}; got {value!r}"
        )
    return int(value)


def _box2d(value: Any, name: str, width: int | None, height: int | None) -> Tensor:
    box = _tensor(value, (4,), name)
    x0, y0, x1, y1 = box.tolist()
    if not (x0 < x1 and y0 < y1):
        raise SceneFormatError(f"{name} must be (x0, y0, x1, y1) with x0 < x1, y0 < y1")
    if width is not None and height is not None:
        s = BOX2D_SLACK_PX
        if x0 < -s or y0 < -s or x1 > width + s or y1 > height + s:
            raise SceneFormatError(
                f"{name} {[round(v, 1) for v in (x0, y0, x1, y1)]} lies outside the "
                f"{width}x{height} image; clip it to the image"
            )
    return box


def _mask(value: Any, name: str, width: int | None, height: int | None) -> Tensor:
    mask = torch.as_tensor(value, dtype=torch.bool)
    if mask.dim() != 2 or (width is not None and tuple(mask.shape) != (height, width)):
        raise SceneFormatError(
            f"{name} must be a (height, width) = ({height}, {width}) mask; "
            f"got {tuple(mask.shape)}"
        )
    return mask


def _key(data: dict, key: str, where: str) -> Any:
    if not isinstance(data, dict):
        raise SceneFormatError(f"{where or 'scene'} must be a JSON object")
    if key not in data:
        raise SceneFormatError(f"{where + '.' if where else ''}{key} is missing")
    return data[key]


def _prefixed(error: SceneFormatError, prefix: str) -> SceneFormatError:
    return SceneFormatError(f"{prefix}{error}")


# ---------------------------------------------------------------- masks as RLE


def mask_to_rle(mask: Tensor | np.ndarray) -> dict:
    """COCO-style uncompressed RLE of a (H, W) mask, column-major, zeros first."""
    flat = np.asarray(mask, dtype=bool).flatten(order="F")
    changes = np.flatnonzero(np.diff(flat.astype(np.int8))) + 1
    bounds = np.concatenate([[0], changes, [flat.size]])
    counts = np.diff(bounds).tolist()
    if flat.size and flat[0]:
        counts = [0, *counts]
    return {"size": list(np.asarray(mask).shape), "counts": counts}


def mask_from_rle(rle: dict, name: str = "mask") -> Tensor:
    """Inverse of :func:`mask_to_rle`; raises SceneFormatError on a bad RLE."""
    try:
        height, width = (int(v) for v in rle["size"])
        counts = np.asarray(rle["counts"], dtype=np.int64)
    except (KeyError, TypeError, ValueError) as error:
        raise SceneFormatError(
            f"{name} must be an RLE {{'size': [h, w], 'counts': [...]}}"
        ) from error
    if counts.ndim != 1 or (counts < 0).any() or counts.sum() != height * width:
        raise SceneFormatError(
            f"{name}: RLE counts must be non-negative and sum to h*w = {height * width}"
        )
    values = np.arange(len(counts)) % 2 == 1
    flat = np.repeat(values, counts)
    return torch.from_numpy(flat.reshape((height, width), order="F").copy())


# ---------------------------------------------------------------- data model


@dataclass
class Camera:
    """A pinhole camera.

    Attributes:
        K: (3, 3) intrinsics.
        width, height: image size in pixels.
        world_from_camera: (4, 4) rigid transform, camera to world (PROX's cam2world).
    """

    K: Tensor
    width: int
    height: int
    world_from_camera: Tensor = field(default_factory=lambda: torch.eye(4))

    def __post_init__(self) -> None:
        self.K = check_intrinsics(self.K, "camera.K")
        self.width = _positive_int(self.width, "camera.width")
        self.height = _positive_int(self.height, "camera.height")
        transform = _tensor(self.world_from_camera, (4, 4), "camera.world_from_camera")
        _rotation(transform[:3, :3], "camera.world_from_camera[:3, :3]")
        if not torch.allclose(transform[3], torch.tensor([0.0, 0.0, 0.0, 1.0])):
            raise SceneFormatError("camera.world_from_camera last row must be 0 0 0 1")
        self.world_from_camera = transform

    @property
    def camera_from_world(self) -> Tensor:
        return invert_rigid(self.world_from_camera)

    def to_camera(self, points_world: Tensor) -> Tensor:
        """World points (..., N, 3) to the camera frame."""
        return world_to_camera(points_world, self.world_from_camera.to(points_world))

    def to_world(self, points_cam: Tensor) -> Tensor:
        """Camera-frame points (..., N, 3) to the world frame."""
        return camera_to_world(points_cam, self.world_from_camera.to(points_cam))

    def project(self, points_world: Tensor) -> Tensor:
        """World points (..., N, 3) to pixels (..., N, 2)."""
        return project(self.to_camera(points_world), self.K.to(points_world))

    def to_dict(self) -> dict:
        return {
            "K": self.K.tolist(),
            "width": self.width,
            "height": self.height,
            "world_from_camera": self.world_from_camera.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Camera:
        return cls(
            K=_key(data, "K", "camera"),
            width=_key(data, "width", "camera"),
            height=_key(data, "height", "camera"),
            world_from_camera=data.get("world_from_camera", torch.eye(4)),
        )

    @classmethod
    def load(cls, path: str | os.PathLike) -> Camera:
        """A camera file: ``{"K": 3x3, "width", "height", "world_from_camera":
        4x4 (optional)}``, as the ``camera`` entry of ``scene.json``."""
        return cls.read(path)[0]

    @classmethod
    def read(cls, path: str | os.PathLike) -> tuple[Camera, bool]:
        """:meth:`load`, and whether the file gives the pose
        (``world_from_camera``; without it the pose is the identity)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise SceneFormatError(f"{path}: no such camera file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise SceneFormatError(
                f"{path}: not a readable JSON file ({error})"
            ) from None
        if not isinstance(data, dict):
            raise SceneFormatError(f"{path}: expected a JSON object")
        try:
            return cls.from_dict(data), "world_from_camera" in data
        except SceneFormatError as error:
            raise SceneFormatError(f"{path}: {error}") from None


def check_intrinsics(value: Any, name: str) -> Tensor:
    """A pinhole K (3, 3): finite, focal lengths > 0, last row 0 0 1."""
    K = _tensor(value, (3, 3), name)
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise SceneFormatError(
            f"{name} must have positive focal lengths K[0][0], K[1][1]; got "
            f"{K[0, 0].item():g}, {K[1, 1].item():g}"
        )
    if K[1, 0] != 0 or not torch.allclose(K[2], torch.tensor([0.0, 0.0, 1.0])):
        raise SceneFormatError(
            f"{name} must be upper triangular with last row 0 0 1; got {K.tolist()}"
        )
    return K


def load_intrinsics(path: str | os.PathLike) -> Tensor:
    """Total3D's ``cam_K.txt``: the 3x3 intrinsics as text, one row per line."""
    path = Path(path)
    try:
        rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
        values = [[float(v) for v in row] for row in rows]
    except FileNotFoundError:
        raise SceneFormatError(f"{path}: no such intrinsics file") from None
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise SceneFormatError(
            f"{path}: not 3 lines of 3 numbers (Total3D's cam_K.txt; {error})"
        ) from None
    if [len(row) for row in values] != [3, 3, 3]:
        raise SceneFormatError(
            f"{path}: expected 3 lines of 3 numbers (Total3D's cam_K.txt)"
        )
    try:
        return check_intrinsics(values, "K")
    except SceneFormatError as error:
        raise SceneFormatError(f"{path}: {error}") from None


@dataclass
class SceneObject:
    """A piece of furniture.

    Attributes:
        category: object class, e.g. ``"chair"``.
        box: its gravity-aligned 3D box in the world frame (unbatched Box3D).
        box2d: (4,) image box ``(x0, y0, x1, y1)`` in pixels.
        mask: optional (H, W) bool instance mask (visible part).
        mesh_vertices, mesh_faces: optional mesh, (V, 3) world frame and (F, 3).
        params: parameters that rebuild the object (e.g. procedural parts).
    """

    category: str
    box: Box3D
    box2d: Tensor
    mask: Tensor | None = None
    mesh_vertices: Tensor | None = None
    mesh_faces: Tensor | None = None
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.category not in OBJECT_CATEGORIES:
            raise SceneFormatError(
                f"category must be one of {', '.join(OBJECT_CATEGORIES)}; "
                f"got {self.category!r}"
            )
        self.box = _object_box(self.box)
        self.box2d = _box2d(self.box2d, "box2d", None, None)
        if self.mask is not None:
            self.mask = _mask(self.mask, "mask", None, None)
        if (self.mesh_vertices is None) != (self.mesh_faces is None):
            raise SceneFormatError("mesh needs both vertices and faces")
        if self.mesh_vertices is not None:
            self.mesh_vertices = _tensor(self.mesh_vertices, (None, 3), "mesh.vertices")
            faces = torch.as_tensor(self.mesh_faces, dtype=torch.int64)
            if faces.dim() != 2 or faces.shape[1] != 3:
                raise SceneFormatError("mesh.faces must have shape Fx3")
            if faces.numel() and (
                faces.min() < 0 or faces.max() >= len(self.mesh_vertices)
            ):
                raise SceneFormatError("mesh.faces index vertices that do not exist")
            self.mesh_faces = faces
        if not isinstance(self.params, dict):
            raise SceneFormatError("params must be a JSON object")

    def part_boxes(self) -> Box3D | None:
        """(K,) float64 world boxes of its procedural parts
        (``params["parts"]``, centres in the object's frame), or None
        without parts."""
        parts = (self.params or {}).get("parts")
        if not parts:
            return None
        rotation = self.box.rotation.double()
        centers = torch.tensor([p["center"] for p in parts], dtype=torch.float64)
        sizes = torch.tensor([p["size"] for p in parts], dtype=torch.float64)
        return Box3D(
            centers @ rotation.T + self.box.center.double(),
            sizes,
            rotation.expand(len(parts), 3, 3),
        )

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
            "category": self.category,
            "box": _box_to_dict(self.box),
            "box2d": self.box2d.tolist(),
        }
        if self.mask is not None:
            out["mask"] = mask_to_rle(self.mask)
        if self.mesh_vertices is not None:
            out["mesh"] = {
                "vertices": self.mesh_vertices.tolist(),
                "faces": self.mesh_faces.tolist(),
            }
        if self.params:
            out["params"] = self.params
        return out

    @classmethod
    def from_dict(cls, data: dict) -> SceneObject:
        box = _key(data, "box", "")
        mesh = data.get("mesh")
        return cls(
            category=_key(data, "category", ""),
            box=Box3D(
                _tensor(_key(box, "center", "box"), (3,), "box.center"),
                _tensor(_key(box, "size", "box"), (3,), "box.size"),
                _tensor(_key(box, "rotation", "box"), (3, 3), "box.rotation"),
            ),
            box2d=_key(data, "box2d", ""),
            mask=mask_from_rle(data["mask"]) if data.get("mask") else None,
            mesh_vertices=_key(mesh, "vertices", "mesh") if mesh else None,
            mesh_faces=_key(mesh, "faces", "mesh") if mesh else None,
            params=data.get("params", {}),
        )


@dataclass
class Human:
    """A person, as body-model parameters in the world frame.

    Attributes:
        body_model: the body model's name (``"anny"``, ``"smpl"``, ``"smplx"``).
        pose: (J, 3, 3) rotations of the model's pose joints; ``pose[0]`` is the
            global orientation in the world frame.
        shape: (S,) shape parameters.
        transl: (3,) world position of the root joint (pelvis).
        box2d: (4,) image box in pixels.
        keypoints2d: optional (K, 3) pixel keypoints with confidence.
        mask: optional (H, W) bool person mask.
        interaction: optional label, e.g. ``"sit"``.
        contact: optional per contact segment flag, e.g. ``{"gluteus": True}``.
    """

    body_model: str
    pose: Tensor
    shape: Tensor
    transl: Tensor
    box2d: Tensor
    keypoints2d: Tensor | None = None
    mask: Tensor | None = None
    interaction: str | None = None
    contact: dict[str, bool] | None = None

    def __post_init__(self) -> None:
        if self.body_model not in BODY_MODELS:
            known = list(BODY_MODELS)
            raise SceneFormatError(
                f"body_model must be one of {known}; got {self.body_model!r}"
            )
        joints, shape_dim = BODY_MODELS[self.body_model]
        self.pose = _tensor(self.pose, (joints, 3, 3), "pose")
        worst = rotation_error(self.pose.double())
        if worst.max() > ROTATION_ATOL:
            joint = int(worst.argmax())
            raise SceneFormatError(f"pose[{joint}] must be a rotation matrix")
        self.shape = _tensor(self.shape, (shape_dim,), "shape")
        if len(self.shape) == 0:
            raise SceneFormatError("shape must hold at least one parameter")
        self.transl = _tensor(self.transl, (3,), "transl")
        self.box2d = _box2d(self.box2d, "box2d", None, None)
        if self.keypoints2d is not None:
            self.keypoints2d = _tensor(self.keypoints2d, (None, 3), "keypoints2d")
        if self.mask is not None:
            self.mask = _mask(self.mask, "mask", None, None)
        if self.interaction is not None and not isinstance(self.interaction, str):
            raise SceneFormatError("interaction must be a string")
        if self.contact is not None and not (
            isinstance(self.contact, dict)
            and all(isinstance(v, bool) for v in self.contact.values())
        ):
            raise SceneFormatError("contact must map segment names to true/false")

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
            "body_model": self.body_model,
            "pose": self.pose.tolist(),
            "shape": self.shape.tolist(),
            "transl": self.transl.tolist(),
            "box2d": self.box2d.tolist(),
        }
        if self.keypoints2d is not None:
            out["keypoints2d"] = self.keypoints2d.tolist()
        if self.mask is not None:
            out["mask"] = mask_to_rle(self.mask)
        if self.interaction is not None:
            out["interaction"] = self.interaction
        if self.contact is not None:
            out["contact"] = dict(self.contact)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Human:
        return cls(
            body_model=_key(data, "body_model", ""),
            pose=_key(data, "pose", ""),
            shape=_key(data, "shape", ""),
            transl=_key(data, "transl", ""),
            box2d=_key(data, "box2d", ""),
            keypoints2d=data.get("keypoints2d"),
            mask=mask_from_rle(data["mask"]) if data.get("mask") else None,
            interaction=data.get("interaction"),
            contact=data.get("contact"),
        )


@dataclass
class Scene:
    """One frame: a camera, its objects and its people.

    Attributes:
        camera: the camera.
        objects: the furniture.
        humans: the people.
        image: optional path of the colour image (as given; relative paths are
            relative to the scene file's folder).
        meta: free JSON-able information (source, how it was made, ...).
        layout: optional room layout: one gravity-aligned box (floor at its
            bottom, walls its sides), world frame.
    """

    camera: Camera
    objects: list[SceneObject] = field(default_factory=list)
    humans: list[Human] = field(default_factory=list)
    image: str | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    layout: Box3D | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.camera, Camera):
            raise SceneFormatError("camera must be a Camera")
        w, h = self.camera.width, self.camera.height
        for kind, items in (("objects", self.objects), ("humans", self.humans)):
            for i, item in enumerate(items):
                try:
                    _box2d(item.box2d, "box2d", w, h)
                    if item.mask is not None:
                        _mask(item.mask, "mask", w, h)
                except SceneFormatError as error:
                    raise _prefixed(error, f"{kind}[{i}].") from None
        if not isinstance(self.meta, dict):
            raise SceneFormatError("meta must be a JSON object")
        if self.layout is not None:
            try:
                self.layout = _object_box(self.layout)
            except SceneFormatError as error:
                raise _prefixed(error, "layout.") from None

    def object_boxes(self) -> Box3D:
        """All object boxes as one Box3D of batch shape (N,)."""
        return Box3D.stack([o.box for o in self.objects])

    # ------------------------------------------------------------ JSON

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
            "format": SCENE_FORMAT,
            "version": SCHEMA_VERSION,
            "camera": self.camera.to_dict(),
            "objects": [o.to_dict() for o in self.objects],
            "humans": [h.to_dict() for h in self.humans],
        }
        if self.image is not None:
            out["image"] = self.image
        if self.meta:
            out["meta"] = self.meta
        if self.layout is not None:
            out["layout"] = _box_to_dict(self.layout)
        return out

    @classmethod
    def from_dict(cls, data: dict, source: str = "scene") -> Scene:
        """Build and validate a Scene; errors name ``source`` and the field."""
        try:
            return cls._from_dict(data)
        except SceneFormatError as error:
            raise SceneFormatError(f"{source}: {error}") from None

    @classmethod
    def _from_dict(cls, data: dict) -> Scene:
        if not isinstance(data, dict):
            raise SceneFormatError("a scene must be a JSON object")
        if data.get("format") != SCENE_FORMAT:
            raise SceneFormatError(
                f"format must be {SCENE_FORMAT!r}; got {data.get('format')!r} "
                "(is this a humanscene scene file?)"
            )
        version = data.get("version")
        if version != SCHEMA_VERSION:
            raise SceneFormatError(
                f"version {version!r} is not supported; this humanscene reads "
                f"version {SCHEMA_VERSION}"
            )
        camera = Camera.from_dict(_key(data, "camera", ""))
        parsed: dict[str, list] = {}
        for kind, item_cls in (("objects", SceneObject), ("humans", Human)):
            items = data.get(kind, [])
            if not isinstance(items, list):
                raise SceneFormatError(f"{kind} must be a list")
            parsed[kind] = []
            for i, item in enumerate(items):
                try:
                    parsed[kind].append(item_cls.from_dict(item))
                except SceneFormatError as error:
                    raise _prefixed(error, f"{kind}[{i}].") from None
        image = data.get("image")
        if image is not None and not isinstance(image, str):
            raise SceneFormatError("image must be a path string")
        layout = data.get("layout")
        if layout is not None:
            layout = Box3D(
                _tensor(_key(layout, "center", "layout"), (3,), "layout.center"),
                _tensor(_key(layout, "size", "layout"), (3,), "layout.size"),
                _tensor(_key(layout, "rotation", "layout"), (3, 3), "layout.rotation"),
            )
        return cls(
            camera, parsed["objects"], parsed["humans"], image, data.get("meta", {}),
            layout,
        )  # fmt: skip

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str, source: str = "scene") -> Scene:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise SceneFormatError(
                f"{source}: not valid JSON ({error.msg} at line {error.lineno}, "
                f"column {error.colno})"
            ) from None
        except (RecursionError, ValueError) as error:  # nested too deep, huge numbers
            raise SceneFormatError(
                f"{source}: not a readable scene ({error})"
            ) from None
        try:
            return cls.from_dict(data, source)
        except (RecursionError, OverflowError, TypeError, ValueError) as error:
            if isinstance(error, SceneFormatError):
                raise
            raise SceneFormatError(f"{source}: not a valid scene ({error})") from None

    def save(self, path: str | os.PathLike) -> Path:
        """Write the scene as JSON, atomically."""
        return write_atomic(path, self.to_json(indent=1))

    @classmethod
    def load(cls, path: str | os.PathLike) -> Scene:
        """Read and validate a scene file."""
        path = Path(path)
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise SceneFormatError(f"{path}: no such file") from None
        except (OSError, UnicodeDecodeError) as error:
            raise SceneFormatError(f"{path}: cannot read it ({error})") from None
        return cls.from_json(text, source=str(path))


def _object_box(box: Box3D) -> Box3D:
    if not isinstance(box, Box3D) or box.batch_shape != ():
        raise SceneFormatError("box must be one (unbatched) Box3D")
    center = _tensor(box.center, (3,), "box.center")
    size = _tensor(box.size, (3,), "box.size")
    if (size <= 0).any():
        raise SceneFormatError(f"box.size must be positive; got {size.tolist()}")
    rotation = _rotation(box.rotation, "box.rotation")
    if rotation[2, :2].abs().max() > ROTATION_ATOL or abs(rotation[2, 2] - 1) > (
        ROTATION_ATOL
    ):
        raise SceneFormatError(
            "box.rotation must turn about z only (object boxes are gravity-aligned)"
        )
    return Box3D(center, size, rotation)


def _box_to_dict(box: Box3D) -> dict:
    return {
        "center": box.center.tolist(),
        "size": box.size.tolist(),
        "rotation": box.rotation.tolist(),
    }
