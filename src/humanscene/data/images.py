"""Image and mask files, read with one clear error per bad file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from humanscene.errors import InputError

MIN_IMAGE_PX = 32  # the least width and height of a photo to reconstruct


def read_rgb(path: str | Path) -> np.ndarray:
    """An image file as (H, W, 3) uint8 RGB; 16-bit greyscale is scaled down
    to 8 bits (not clipped), and images under ``MIN_IMAGE_PX`` a side or past
    Pillow's decompression-bomb limit are refused."""
    path = Path(path)
    try:
        with Image.open(path) as image:
            if image.mode in ("I", "I;16", "I;16B", "I;16L", "I;16N"):
                grey = np.asarray(image).astype(np.float64)
                scale = 257.0 if grey.max() > 255 else 1.0
                grey = np.clip(np.round(grey / scale), 0, 255).astype(np.uint8)
                rgb = np.repeat(grey[..., None], 3, axis=2)
            else:
                rgb = np.asarray(image.convert("RGB"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such image file") from None
    except Image.DecompressionBombError as error:
        raise InputError(f"{path}: too large to read safely ({error})") from None
    except (UnidentifiedImageError, OSError, ValueError) as error:
        raise InputError(f"{path}: not a readable image ({error})") from None
    height, width = rgb.shape[:2]
    if min(height, width) < MIN_IMAGE_PX:
        raise InputError(
            f"{path}: the image is {width}x{height}; it needs at least "
            f"{MIN_IMAGE_PX} px a side"
        )
    return rgb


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
