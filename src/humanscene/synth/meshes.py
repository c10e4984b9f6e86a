"""Render meshes of rooms, furniture and people, with their colours and patterns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from humanscene.furniture import Furniture
from humanscene.render.renderer import RenderMesh
from humanscene.synth.room import WALL_HEIGHT, Room

_MATERIAL_PATTERN = {"frame": ("wood", 5.0), "soft": ("fabric", 3.0)}
SKIN_TONES = [
    (0.96, 0.80, 0.69),
    (0.88, 0.68, 0.55),
    (0.76, 0.57, 0.42),
    (0.55, 0.38, 0.26),
    (0.36, 0.24, 0.16),
]
CLOTHES = [
    (0.15, 0.2, 0.45),
    (0.6, 0.1, 0.12),
    (0.2, 0.45, 0.25),
    (0.85, 0.85, 0.85),
    (0.1, 0.1, 0.1),
    (0.55, 0.5, 0.4),
    (0.8, 0.6, 0.2),
    (0.35, 0.25, 0.5),
]

HAIR = [
    (0.08, 0.06, 0.05),
    (0.25, 0.15, 0.08),
    (0.45, 0.3, 0.15),
    (0.8, 0.65, 0.4),
    (0.6, 0.6, 0.6),
]


def furniture_meshes(
    furniture: Furniture, transform: np.ndarray, instance: int
) -> list[RenderMesh]:
    """One mesh per material of a piece, placed by ``transform`` (object to world)."""
    vertices, faces, owner = furniture.mesh()
    vertices = vertices @ transform[:3, :3].T + transform[:3, 3]
    materials = np.array([furniture.parts[o].material for o in owner])
    out = []
    for material in np.unique(materials):
        pattern, scale = _MATERIAL_PATTERN.get(str(material), ("plain", 1.0))
        color = furniture.colors.get(str(material), [0.6, 0.6, 0.6])
        out.append(
            RenderMesh(
                vertices,
                faces[materials == material],
                np.asarray(color),
                instance,
                pattern,
                scale,
            )
        )
    return out


def room_meshes(room: Room) -> list[RenderMesh]:
    """Floor, ceiling and walls (background, instance -1) and every piece
    (instance = its index in ``room.furniture``)."""
    hw, hd, h = room.width / 2, room.depth / 2, WALL_HEIGHT
    quad = np.array([[0, 1, 2], [0, 2, 3]])

    def rectangle(corners) -> np.ndarray:
        return np.asarray(corners, dtype=float)

    floor_scale = 2.0 if room.floor_pattern == "tiles" else 4.0
    floor = [[-hw, -hd, 0], [hw, -hd, 0], [hw, hd, 0], [-hw, hd, 0]]
    ceiling = [[-hw, -hd, h], [hw, -hd, h], [hw, hd, h], [-hw, hd, h]]
    meshes = [
        RenderMesh(
            rectangle(floor),
            quad,
            np.asarray(room.floor_color),
            -1,
            room.floor_pattern,
            floor_scale,
        ),
        RenderMesh(rectangle(ceiling), quad, np.full(3, 0.92), -1, "plaster", 0.7),
    ]
    walls = [
        [[-hw, hd, 0], [hw, hd, 0], [hw, hd, h], [-hw, hd, h]],
        [[-hw, -hd, 0], [hw, -hd, 0], [hw, -hd, h], [-hw, -hd, h]],
        [[hw, -hd, 0], [hw, hd, 0], [hw, hd, h], [hw, -hd, h]],
        [[-hw, -hd, 0], [-hw, hd, 0], [-hw, hd, h], [-hw, -hd, h]],
    ]
    for corners in walls:
        meshes.append(
            RenderMesh(
                rectangle(corners),
                quad,
                np.asarray(room.wall_color),
                -1,
                "plaster",
                1.0,
            )
        )
    for i, piece in enumerate(room.furniture):
        meshes += furniture_meshes(piece.furniture, piece.transform, i)
    return meshes


@dataclass
class Outfit:
    """How a person looks: a colour per region and a pattern per garment.

    Attributes:
        colors: region (``skin``, ``hair``, ``torso``, ``legs``, ``feet``) -> RGB.
        patterns: region -> (renderer pattern, repeats per metre); regions not
            named are plain.
    """

    colors: dict[str, list[float]]
    patterns: dict[str, tuple[str, float]]


# shirts: a plain weave, stripes or checks; trousers mostly plain
_GARMENT_PATTERNS = {
    "torso": (("fabric", 0.55), ("stripes", 0.25), ("checks", 0.2)),
    "legs": (("fabric", 0.85), ("stripes", 0.05), ("checks", 0.1)),
}


def person_outfit(rng: np.random.Generator) -> Outfit:
    """Random skin, hair, shirt, trousers and shoes, with the clothes' patterns."""

    def pick(palette) -> list[float]:
        base = np.asarray(palette[rng.integers(len(palette))])
        return np.clip(base * rng.uniform(0.9, 1.1), 0, 1).tolist()

    colors = {"skin": pick(SKIN_TONES), "torso": pick(CLOTHES), "legs": pick(CLOTHES),
              "feet": pick(CLOTHES[4:6]), "hair": pick(HAIR)}  # fmt: skip
    patterns = {"feet": ("fabric", 6.0), "hair": ("fabric", 12.0)}
    for region, choices in _GARMENT_PATTERNS.items():
        names, odds = zip(*choices, strict=True)
        name = str(names[rng.choice(len(names), p=odds)])
        scale = 6.0 if name == "fabric" else float(rng.uniform(5.0, 14.0))
        patterns[region] = (name, scale)
    return Outfit(colors, patterns)


def face_groups(
    faces: np.ndarray, groups: dict[str, np.ndarray]
) -> dict[str, np.ndarray]:
    """The body's faces by region (``skin``, ``hair``, ``torso``, ``legs``, ``feet``).

    Args:
        faces: (F, 3). groups: ``people.vertex_groups`` of the body model.
    """
    label = np.full(faces.max() + 1, "torso", dtype=object)
    names = ("skin", "hair", "torso", "legs", "feet")
    for name in ("legs", "feet", "skin", "hair"):
        label[groups[name]] = name
    first = label[faces[:, 0]]
    return {name: faces[first == name] for name in names}


def person_meshes(
    vertices: np.ndarray,
    faces_by_region: dict[str, np.ndarray],
    outfit: Outfit,
    instance: int,
) -> list[RenderMesh]:
    """A clothed person: skin plain, clothes patterned as ``outfit`` says.

    Args:
        vertices: (V, 3) world vertices.
        faces_by_region: :func:`face_groups`.
        outfit: :func:`person_outfit`.
    """
    return [
        RenderMesh(vertices, faces, np.asarray(outfit.colors[name]), instance,
                   *outfit.patterns.get(name, ("plain", 1.0)))
        for name, faces in faces_by_region.items()
        if len(faces)
    ]  # fmt: skip
