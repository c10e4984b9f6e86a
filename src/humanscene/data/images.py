"""Image and mask files, read with one clear error per bad file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from humanscene.errors import InputError


def read_rgb(path: str | Path) -> np.ndarray:
    """An image file as (H, W, 3) uint8 RGB."""
    path = Path(path)
    try:
        with Image.open(path) as image:
            return np.asarray(image.convert("RGB"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such image file") from None
    except (UnidentifiedImageError, OSError) as error:
        raise InputError(f"{path}: not a readable image ({error})") from None


def read_depth_mm(path: str | Path) -> np.ndarray:
    """A 16-bit depth PNG in millimetres as (H, W) float32 metres."""
    path = Path(path)
    try:
        with Image.open(path) as image:
            depth = np.asarray(image)
    except FileNotFoundError:
        raise InputError(f"{path}: no such depth file") from None
    except (UnidentifiedImageError, OSError) as error:
        raise InputError(f"{path}: not a readable depth image ({error})") from None
    if depth.ndim != 2 or depth.dtype not in (np.uint16, np.int32, np.uint8):
        raise InputError(f"{path}: expected a single-channel 16-bit depth PNG")
    return depth.astype(np.float32) / 1000.0
