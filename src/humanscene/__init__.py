"""humanscene: physically plausible 3D human and scene reconstruction from one image."""

from humanscene.errors import InputError, SceneFormatError
from humanscene.geometry.boxes import Box3D
from humanscene.scene import Camera, Human, Scene, SceneObject

__version__ = "0.1.0"

__all__ = [
    "Box3D",
    "Camera",
    "Human",
    "InputError",
    "Scene",
    "SceneFormatError",
    "SceneObject",
    "__version__",
]
