"""2D detections a reconstruction starts from, and their JSON file.

```json
{
  "objects": [
    {"category": "chair", "box": [x0, y0, x1, y1], "mask": "chair_mask.png"},
    {"category": "table", "box": [x0, y0, x1, y1]}
  ],
  "people": [{"box": [x0, y0, x1, y1], "mask": {"size": [H, W], "counts": [...]}}]
}
```

Boxes are pixels in the image. A mask is optional: a PNG path (relative to the
JSON file; non-zero = inside) or COCO-style RLE as in ``scene.json``. Object
masks are amodal where the detector gives them so; without one, the box
stands in (minus the person, as docs/spec.md §6 says for inference).

Total3D's and Implicit3DUnderstanding's ``detections.json`` is read too: a
list of ``{"bbox": [x1, y1, x2, y2], "class": NAME}`` with NYU-40 class names,
mapped by ``NYU40_CATEGORIES`` (``"person"`` gives a person); the classes
without a counterpart are left out and listed in ``Detections.skipped``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from PIL import Image, UnidentifiedImageError
from torch import Tensor

from humanscene.constants import MIN_BOX_PX, NYU40_CATEGORIES, OBJECT_CATEGORIES
from humanscene.errors import InputError, SceneFormatError
from humanscene.geometry.boxes2d import box_size
from humanscene.scene import Scene, mask_from_rle


@dataclass
class Detection:
    """One detected element: category (``"person"`` for people), box, mask,
    for people found by BlazePose (:mod:`humanscene.data.detect`) its 33
    keypoints, and a detector's score."""

    category: str
    box2d: Tensor  # (4,)
    mask: Tensor | None = None  # (H, W) bool
    keypoints: Tensor | None = None  # (33, 3) pixels and visibility
    score: float | None = None


@dataclass
class Detections:
    """A frame's detected objects and people, and the class names of the
    detections left out (categories without a counterpart here)."""

    objects: list[Detection] = field(default_factory=list)
    people: list[Detection] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)

    @classmethod
    def load(cls, path: str | Path, width: int, height: int) -> Detections:
        """Read and check a detections file for an image of ``width`` x ``height``."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise InputError(f"{path}: no such detections file") from None
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as error:
            raise InputError(f"{path}: not valid JSON ({error})") from None
        except OSError as error:
            raise InputError(f"{path}: cannot read it ({error.strerror})") from None
        if isinstance(data, list):
            return _total3d(data, path, width, height)
        if not isinstance(data, dict):
            raise InputError(
                f"{path}: expected an object with 'objects' and 'people', or "
                "Total3D's list of {'bbox', 'class'}"
            )
        unknown = set(data) - {"objects", "people"}
        if unknown:
            raise InputError(f"{path}: unknown keys {sorted(unknown)}")
        out = cls()
        for kind in ("objects", "people"):
            items = data.get(kind, [])
            if not isinstance(items, list):
                raise InputError(f"{path}: '{kind}' must be a list")
            for i, item in enumerate(items):
                where = f"{path}: {kind}[{i}]"
                getattr(out, kind).append(
                    _detection(item, kind, where, path.parent, width, height)
                )
        return out

    @classmethod
    def from_scene(
        cls, scene: Scene, amodal: Tensor | None = None, visible: Tensor | None = None
    ) -> Detections:
        """A Scene's true detections (the evaluation protocol's input): its 2D
        boxes and, given the frame's masks (K, H, W) for the scene's objects
        then its people (as ``masks.npz`` holds them), each object's amodal
        mask and each person's visible mask."""
        count = len(scene.objects)
        objects = [
            Detection(o.category, o.box2d, None if amodal is None else amodal[k])
            for k, o in enumerate(scene.objects)
        ]
        people = [
            Detection(
                "person", h.box2d, None if visible is None else visible[count + j]
            )
            for j, h in enumerate(scene.humans)
        ]
        return cls(objects, people)


def category_ids(names) -> Tensor:
    """Indices into ``OBJECT_CATEGORIES``; raises ValueError on unknown names."""
    unknown = sorted({n for n in names if n not in OBJECT_CATEGORIES})
    if unknown:
        raise ValueError(
            f"categories {unknown} have no size prior; known: {OBJECT_CATEGORIES}"
        )
    return torch.tensor([OBJECT_CATEGORIES.index(n) for n in names], dtype=torch.long)


def clip_box(box: Tensor, width: int, height: int) -> Tensor:
    """A (4,) box cut to a ``width`` x ``height`` image."""
    limit = torch.tensor([width, height, width, height], dtype=box.dtype)
    return torch.minimum(box.clamp_min(0), limit)


def _detection(item, kind, where, folder: Path, width, height) -> Detection:
    if not isinstance(item, dict):
        raise InputError(f"{where}: expected an object")
    category = "person" if kind == "people" else item.get("category")
    if kind == "objects" and category not in OBJECT_CATEGORIES:
        raise InputError(
            f"{where}: category must be one of {list(OBJECT_CATEGORIES)}; "
            f"got {category!r}"
        )
    box = _box(item.get("box"), where, width, height)
    mask = item.get("mask")
    if mask is not None:
        mask = _mask(mask, where, folder, width, height)
    return Detection(category, box, mask)


def _total3d(items: list, path: Path, width, height) -> Detections:
    """Total3D's detections list: NYU-40 classes onto ours (see module doc)."""
    out = Detections()
    for i, item in enumerate(items):
        where = f"{path}: [{i}]"
        if not isinstance(item, dict) or not {"bbox", "class"} <= set(item):
            raise InputError(f"{where}: expected {{'bbox': [x1, y1, x2, y2], 'class'}}")
        name = item["class"]
        if not isinstance(name, str):
            raise InputError(f"{where}: class must be a string; got {name!r}")
        box = _box(item["bbox"], where, width, height)
        if name == "person":
            out.people.append(Detection("person", box))
        elif name in NYU40_CATEGORIES:
            out.objects.append(Detection(NYU40_CATEGORIES[name], box))
        else:
            out.skipped.append(name)
    return out


def _box(value, where, width, height) -> Tensor:
    """A checked (4,) pixel box, cut to the image."""
    try:
        box = torch.tensor(value, dtype=torch.float32)
    except (TypeError, ValueError):
        raise InputError(f"{where}: box must be 4 numbers [x0, y0, x1, y1]") from None
    if box.shape != (4,) or not torch.isfinite(box).all():
        raise InputError(f"{where}: box must be 4 finite numbers [x0, y0, x1, y1]")
    x0, y0, x1, y1 = box.tolist()
    if not (x1 > x0 and y1 > y0):
        raise InputError(
            f"{where}: box {box.tolist()} is empty (need x1 > x0, y1 > y0)"
        )
    if x1 <= 0 or y1 <= 0 or x0 >= width or y0 >= height:
        raise InputError(
            f"{where}: box {box.tolist()} lies outside the {width}x{height} image"
        )
    box = clip_box(box, width, height)
    if (box_size(box) < MIN_BOX_PX).any():
        raise InputError(
            f"{where}: box {value} keeps less than {MIN_BOX_PX} px a side inside "
            f"the {width}x{height} image"
        )
    return box


def _mask(value, where, folder: Path, width, height) -> Tensor:
    if isinstance(value, str):
        path = folder / value
        try:
            with Image.open(path) as image:
                array = np.asarray(image.convert("L")) > 0
        except FileNotFoundError:
            raise InputError(f"{where}: mask file {path} does not exist") from None
        except (UnidentifiedImageError, OSError):
            raise InputError(f"{where}: mask file {path} is not an image") from None
        mask = torch.from_numpy(array.copy())
    else:
        try:
            mask = mask_from_rle(value)
        except (SceneFormatError, TypeError, KeyError, ValueError) as error:
            raise InputError(f"{where}: mask is not valid RLE ({error})") from None
    if tuple(mask.shape) != (height, width):
        raise InputError(
            f"{where}: mask is {mask.shape[1]}x{mask.shape[0]}, "
            f"the image {width}x{height}"
        )
    return mask
