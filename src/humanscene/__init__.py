"""humanscene: physically plausible 3D human and scene reconstruction from one image.

The names below load on first use (a module ``__getattr__``), so importing the
package, or running ``humanscene --help``, loads no torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

_EXPORTS = {
    "Box3D": "humanscene.geometry.boxes",
    "Camera": "humanscene.scene",
    "Human": "humanscene.scene",
    "Scene": "humanscene.scene",
    "SceneObject": "humanscene.scene",
    "InputError": "humanscene.errors",
    "SceneFormatError": "humanscene.errors",
    "Detection": "humanscene.data.detections",
    "Detections": "humanscene.data.detections",
    "Reconstructor": "humanscene.infer",
    "load_body_model": "humanscene.body",
}

__all__ = [
    "Box3D",
    "Camera",
    "Detection",
    "Detections",
    "Human",
    "InputError",
    "Reconstructor",
    "Scene",
    "SceneFormatError",
    "SceneObject",
    "__version__",
    "load_body_model",
]

if TYPE_CHECKING:
    from humanscene.body import load_body_model
    from humanscene.data.detections import Detection, Detections
    from humanscene.errors import InputError, SceneFormatError
    from humanscene.geometry.boxes import Box3D
    from humanscene.infer import Reconstructor
    from humanscene.scene import Camera, Human, Scene, SceneObject


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'humanscene' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
