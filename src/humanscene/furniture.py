"""Procedural part-based furniture: the synthetic rooms' pieces and the
category templates a reconstruction fits into its predicted boxes.

Every piece is a union of axis-aligned box parts in its own frame: origin at the
centre of its bounding box, x across (width), y front to back (the front faces
-y, like a body in its rest pose), z up; the parts fill the box exactly, so the
object's box is the tight box of its mesh. The parts give an exact signed
distance (the minimum over the parts' analytic box distances); support
surfaces are the horizontal rectangles a person sits, lies or leans on.
Sizes come from ``constants.SIZE_PRIORS``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from humanscene.constants import SIZE_PRIORS, SIZE_SPREAD
from humanscene.geometry.boxes import BOX_FACES, CORNER_SIGNS


@dataclass
class Part:
    """An axis-aligned box part in the object frame.

    Attributes:
        name: e.g. ``"seat"``, ``"leg"``.
        center, size: (3,) centre and full extents, metres.
        material: ``"frame"`` or ``"soft"`` (picks colour and pattern).
    """

    name: str
    center: np.ndarray
    size: np.ndarray
    material: str = "frame"

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "center": [round(float(v), 6) for v in self.center],
            "size": [round(float(v), 6) for v in self.size],
            "material": self.material,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Part:
        return cls(
            data["name"],
            np.asarray(data["center"], float),
            np.asarray(data["size"], float),
            data.get("material", "frame"),
        )


@dataclass
class Surface:
    """A horizontal support rectangle in the object frame.

    Attributes:
        kind: ``"seat"``, ``"top"`` (table/desk top) or ``"mattress"``.
        center: (3,) centre of the rectangle; ``center[2]`` is its height.
        size: (2,) extents along the object's x and y.
    """

    kind: str
    center: np.ndarray
    size: np.ndarray

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "center": [round(float(v), 6) for v in self.center],
            "size": [round(float(v), 6) for v in self.size],
        }

    @classmethod
    def from_dict(cls, data: dict) -> Surface:
        return cls(
            data["kind"],
            np.asarray(data["center"], float),
            np.asarray(data["size"], float),
        )


@dataclass
class Furniture:
    """A piece of furniture in its own frame (see the module docstring).

    Attributes:
        category: one of ``constants.OBJECT_CATEGORIES``.
        size: (3,) the box's full extents.
        parts: the box parts, filling the box.
        surfaces: support surfaces.
        colors: RGB in [0, 1] per material.
    """

    category: str
    size: np.ndarray
    parts: list[Part]
    surfaces: list[Surface] = field(default_factory=list)
    colors: dict[str, list[float]] = field(default_factory=dict)

    def params(self) -> dict:
        """JSON-able parameters that rebuild the piece (``SceneObject.params``)."""
        return {
            "parts": [p.to_dict() for p in self.parts],
            "surfaces": [s.to_dict() for s in self.surfaces],
            "colors": {
                k: [round(float(c), 4) for c in v] for k, v in self.colors.items()
            },
        }

    @classmethod
    def from_params(cls, category: str, size: np.ndarray, params: dict) -> Furniture:
        return cls(
            category,
            np.asarray(size, float),
            [Part.from_dict(p) for p in params["parts"]],
            [Surface.from_dict(s) for s in params.get("surfaces", [])],
            params.get("colors", {}),
        )

    def surface(self, kind: str) -> Surface | None:
        return next((s for s in self.surfaces if s.kind == kind), None)

    def mesh(self) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """Concatenated part meshes in the object frame.

        Returns:
            vertices (8P, 3), faces (12P, 3), and the part index of each face.
        """
        signs, triangles = CORNER_SIGNS.numpy(), BOX_FACES.numpy()
        vertices = [p.center + signs * p.size / 2 for p in self.parts]
        faces = [triangles + 8 * i for i in range(len(self.parts))]
        owner = [i for i in range(len(self.parts)) for _ in range(len(triangles))]
        return np.concatenate(vertices), np.concatenate(faces), owner


# ---------------------------------------------------------------- generators


def _draw_size(category: str, rng: np.random.Generator) -> np.ndarray:
    prior = np.asarray(SIZE_PRIORS[category])
    spread = SIZE_SPREAD[category]
    return prior * (1 + spread * np.clip(rng.standard_normal(3), -2, 2))


def _box_part(name: str, lo, hi, material: str = "frame") -> Part:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Part(name, (lo + hi) / 2, hi - lo, material)


def _four_legs(
    half_x: float, y0: float, y1: float, z0: float, z1: float, t: float
) -> list[Part]:
    """Square legs of side t inside the corners of [-half_x, half_x] x [y0, y1]."""
    return [
        _box_part("leg", [x, y, z0], [x + t, y + t, z1])
        for x in (half_x - t, -half_x)
        for y in (y1 - t, y0)
    ]


def make_chair(rng: np.random.Generator) -> Furniture:
    w, d, h = _draw_size("chair", rng)
    h = max(h, 0.75)
    seat_h = rng.uniform(0.42, 0.48)  # seat top above the floor
    hw, hd, hh = w / 2, d / 2, h / 2
    z0 = -hh
    seat_t, back_t, leg_t = 0.05, rng.uniform(0.04, 0.07), 0.04
    seat_top = z0 + seat_h
    parts = [
        _box_part("seat", [-hw, -hd, seat_top - seat_t], [hw, hd, seat_top], "soft"),
        _box_part("back", [-hw, hd - back_t, seat_top], [hw, hd, hh], "frame"),
        *_four_legs(hw, -hd, hd, z0, seat_top - seat_t, leg_t),
    ]
    if rng.random() < 0.3:  # armrests
        arm_z = seat_top + rng.uniform(0.18, 0.25)
        arm_z = min(arm_z, hh)
        for sx in (1, -1):
            parts.append(
                _box_part(
                    "arm",
                    [min(sx * hw, sx * (hw - 0.05)), -hd, arm_z - 0.04],
                    [max(sx * hw, sx * (hw - 0.05)), hd - back_t, arm_z],
                )
            )
    seat_depth = d - back_t
    surfaces = [
        Surface(
            "seat",
            np.array([0.0, -hd + seat_depth / 2, seat_top]),
            np.array([w, seat_depth]),
        )
    ]
    return Furniture("chair", np.array([w, d, h]), parts, surfaces)


def make_sofa(rng: np.random.Generator) -> Furniture:
    w, d, h = _draw_size("sofa", rng)
    w, d = max(w, 1.5), max(d, 0.75)
    hw, hd, hh = w / 2, d / 2, h / 2
    z0 = -hh
    seat_h = rng.uniform(0.40, 0.46)
    arm_w = rng.uniform(0.12, 0.22)
    arm_h = min(rng.uniform(0.55, 0.68), h - 0.05)
    back_t = rng.uniform(0.15, 0.25)
    cushion = 0.12
    seat_top = z0 + seat_h
    inner = hw - arm_w
    parts = [
        _box_part("base", [-inner, -hd, z0], [inner, hd - back_t, seat_top - cushion]),
        _box_part(
            "cushion",
            [-inner, -hd, seat_top - cushion],
            [inner, hd - back_t, seat_top],
            "soft",
        ),
        _box_part("back", [-inner, hd - back_t, z0], [inner, hd, hh], "soft"),
        _box_part("arm", [inner, -hd, z0], [hw, hd, z0 + arm_h], "soft"),
        _box_part("arm", [-hw, -hd, z0], [-inner, hd, z0 + arm_h], "soft"),
    ]
    seat_depth = d - back_t
    surfaces = [
        Surface(
            "seat",
            np.array([0.0, -hd + seat_depth / 2, seat_top]),
            np.array([2 * inner, seat_depth]),
        )
    ]
    return Furniture("sofa", np.array([w, d, h]), parts, surfaces)


def _top_with_legs(category: str, rng: np.random.Generator) -> Furniture:
    w, d, h = _draw_size(category, rng)
    h = float(np.clip(h, 0.70, 0.80))
    hw, hd, hh = w / 2, d / 2, h / 2
    top_t = rng.uniform(0.03, 0.05)
    parts = [_box_part("top", [-hw, -hd, hh - top_t], [hw, hd, hh])]
    if category == "desk" and rng.random() < 0.6:
        # side panels, and a drawer block under one side
        t = 0.03
        parts += [
            _box_part("panel", [hw - t, -hd, -hh], [hw, hd, hh - top_t]),
            _box_part("panel", [-hw, -hd, -hh], [-hw + t, hd, hh - top_t]),
            _box_part(
                "drawers",
                [hw - t - 0.4, -hd + 0.02, -hh + 0.1],
                [hw - t, hd, hh - top_t],
            ),
        ]
    else:
        # legs inset under the top, which alone spans the footprint
        parts += _four_legs(hw - 0.02, -hd + 0.02, hd - 0.02, -hh, hh - top_t, 0.05)
    surfaces = [Surface("top", np.array([0.0, 0.0, hh]), np.array([w, d]))]
    return Furniture(category, np.array([w, d, h]), parts, surfaces)


def make_table(rng: np.random.Generator) -> Furniture:
    return _top_with_legs("table", rng)


def make_desk(rng: np.random.Generator) -> Furniture:
    return _top_with_legs("desk", rng)


def make_bed(rng: np.random.Generator) -> Furniture:
    w, d, h = _draw_size("bed", rng)
    w, d = float(np.clip(w, 1.0, 2.0)), float(np.clip(d, 1.9, 2.3))
    h = float(np.clip(h, 0.8, 1.2))
    hw, hd, hh = w / 2, d / 2, h / 2
    z0 = -hh
    head_t = rng.uniform(0.05, 0.1)
    base_h = rng.uniform(0.25, 0.35)
    mattress_h = rng.uniform(0.18, 0.25)
    top = z0 + base_h + mattress_h
    parts = [
        _box_part("base", [-hw, -hd, z0], [hw, hd - head_t, z0 + base_h]),
        _box_part(
            "mattress",
            [-hw + 0.02, -hd + 0.02, z0 + base_h],
            [hw - 0.02, hd - head_t, top],
            "soft",
        ),
        _box_part("headboard", [-hw, hd - head_t, z0], [hw, hd, hh]),
    ]
    surfaces = [
        Surface(
            "mattress",
            np.array([0.0, (-hd + 0.02 + hd - head_t) / 2, top]),
            np.array([w - 0.04, d - head_t - 0.02]),
        )
    ]
    return Furniture("bed", np.array([w, d, h]), parts, surfaces)


def make_cabinet(rng: np.random.Generator) -> Furniture:
    w, d, h = _draw_size("cabinet", rng)
    hw, hd, hh = w / 2, d / 2, h / 2
    plinth, door_t = 0.08, 0.02
    parts = [
        _box_part(
            "plinth", [-hw + 0.03, -hd + 0.05, -hh], [hw - 0.03, hd, -hh + plinth]
        ),
        _box_part("body", [-hw, -hd + door_t, -hh + plinth], [hw, hd, hh]),
    ]
    doors = 1 if w < 0.6 else 2
    gap = 0.01
    door_w = (w - (doors + 1) * gap) / doors
    for i in range(doors):
        x0 = -hw + gap + i * (door_w + gap)
        parts.append(
            _box_part(
                "door",
                [x0, -hd, -hh + plinth + gap],
                [x0 + door_w, -hd + door_t, hh - gap],
                "soft",
            )
        )
    return Furniture("cabinet", np.array([w, d, h]), parts, [])


def make_shelf(rng: np.random.Generator) -> Furniture:
    w, d, h = _draw_size("shelf", rng)
    hw, hd, hh = w / 2, d / 2, h / 2
    t = 0.025
    parts = [
        _box_part("side", [hw - t, -hd, -hh], [hw, hd, hh]),
        _box_part("side", [-hw, -hd, -hh], [-hw + t, hd, hh]),
        _box_part("back", [-hw + t, hd - 0.01, -hh], [hw - t, hd, hh]),
    ]
    boards = int(rng.integers(3, 6))
    for z in np.linspace(-hh, hh - t, boards + 1):
        parts.append(_box_part("board", [-hw + t, -hd, z], [hw - t, hd - 0.01, z + t]))
    return Furniture("shelf", np.array([w, d, h]), parts, [])


MAKERS: dict[str, Callable[[np.random.Generator], Furniture]] = {
    "chair": make_chair,
    "sofa": make_sofa,
    "table": make_table,
    "desk": make_desk,
    "bed": make_bed,
    "cabinet": make_cabinet,
    "shelf": make_shelf,
}

_FRAME_COLORS = [
    (0.55, 0.38, 0.22),
    (0.35, 0.24, 0.15),
    (0.75, 0.62, 0.45),
    (0.25, 0.25, 0.27),
    (0.85, 0.85, 0.82),
    (0.6, 0.2, 0.15),
]
_SOFT_COLORS = [
    (0.2, 0.3, 0.55),
    (0.55, 0.15, 0.15),
    (0.3, 0.5, 0.3),
    (0.7, 0.65, 0.55),
    (0.45, 0.45, 0.5),
    (0.8, 0.55, 0.2),
    (0.9, 0.9, 0.92),
]


def make_furniture(category: str, rng: np.random.Generator) -> Furniture:
    """A random piece of a category, with its colours."""
    piece = MAKERS[category](rng)

    def pick(palette: list) -> list[float]:
        base = np.asarray(palette[rng.integers(len(palette))])
        return np.clip(base * rng.uniform(0.85, 1.15), 0, 1).tolist()

    piece.colors = {"frame": pick(_FRAME_COLORS), "soft": pick(_SOFT_COLORS)}
    return piece


@functools.cache
def _template_piece(category: str, seed: int) -> Furniture:
    """The category's template piece at its drawn size (made once per process;
    callers copy what they keep)."""
    return make_furniture(category, np.random.default_rng(seed))


def template_furniture(category: str, size, seed: int = 0) -> Furniture:
    """The category's template piece stretched to fill a box of ``size`` (the
    mesh a reconstruction gives a predicted box). Unknown categories get a
    plain box."""
    size = np.asarray(size, float)
    if category not in MAKERS:
        return Furniture(category, size, [Part("box", np.zeros(3), size)])
    piece = _template_piece(category, seed)
    factor = size / piece.size
    return Furniture(
        category,
        size,
        [
            Part(p.name, p.center * factor, p.size * factor, p.material)
            for p in piece.parts
        ],
        [
            Surface(s.kind, s.center * factor, s.size * factor[:2])
            for s in piece.surfaces
        ],
        {k: list(v) for k, v in piece.colors.items()},
    )
