"""A contact sheet of a dataset's frames with their boxes, for people to look at."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from humanscene.errors import InputError
from humanscene.files import write_atomic
from humanscene.scene import Scene

# One colour per category; the person in white.
_BOX_COLORS = {
    "chair": (255, 200, 0), "sofa": (255, 80, 80), "table": (80, 200, 255),
    "desk": (80, 120, 255), "bed": (200, 80, 255), "cabinet": (120, 255, 120),
    "shelf": (0, 180, 120), "person": (255, 255, 255),
}  # fmt: skip


def frame_folders(root: Path) -> list[Path]:
    """Every frame folder (holding a scene.json) under a dataset root, sorted."""
    return sorted(p.parent for p in Path(root).glob("room_*/frame_*/scene.json"))


def draw_boxes(image: np.ndarray, scene: Scene) -> np.ndarray:
    """The image with every object's and person's 2D box and label drawn."""
    canvas = Image.fromarray(image)
    draw = ImageDraw.Draw(canvas)
    items = [(o.category, o.box2d) for o in scene.objects]
    items += [(h.interaction or "person", h.box2d) for h in scene.humans]
    for label, box in items:
        color = _BOX_COLORS.get(label, _BOX_COLORS["person"])
        x0, y0, x1, y1 = box.tolist()
        draw.rectangle([x0, y0, x1 - 1, y1 - 1], outline=color, width=1)
        draw.text((x0 + 2, y0 + 1), label, fill=color)
    return np.asarray(canvas)


def write_preview(
    root: str | Path, out: str | Path | None = None, count: int = 16, columns: int = 4
) -> Path:
    """A grid of ``count`` frames spread over the dataset, boxes drawn, as PNG.

    Returns:
        The PNG path (default ``<root>/preview.png``).
    """
    root = Path(root)
    folders = frame_folders(root)
    if not folders:
        raise InputError(
            f"{root}: no frames found (expected room_*/frame_*/scene.json)"
        )
    picks = [
        folders[i]
        for i in np.linspace(0, len(folders) - 1, min(count, len(folders)))
        .round()
        .astype(int)
    ]
    tiles = []
    for folder in picks:
        scene = Scene.load(folder / "scene.json")
        image = np.asarray(Image.open(folder / "rgb.png").convert("RGB"))
        tiles.append(draw_boxes(image, scene))
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.zeros((rows * h, columns * w, 3), dtype=np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = tile
    buffer = io.BytesIO()
    Image.fromarray(sheet).save(buffer, format="PNG")
    path = Path(out) if out else root / "preview.png"
    write_atomic(path, buffer.getvalue())
    return path
