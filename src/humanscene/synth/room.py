"""Rooms: floor at z = 0, four walls, 3-8 pieces of furniture, a static
PROX-like camera, and handheld cameras like people's photos.

The room spans ``[-W/2, W/2] x [-D/2, D/2]``. Beds, sofas, cabinets, shelves
and desks stand with their backs to a wall; tables stand free; chairs stand
at tables or desks, facing them, leaving one long side of each table free for
people to stand at. Footprints never overlap (shapely, with a
margin). The camera stands near a wall, 1.2-2.0 m high, pitched 10-35 degrees
down, looking into the room; its focal length is PROX's colour camera's
(1060.5 px at 1920 wide) scaled to the image width. The pitch is capped so that
the top of the view still shows the head of a 1.85 m person 2.5 m away (a low
camera cannot look steeply down and see standing people whole): about 16
degrees at 1.2 m, 31 at 2.0 m.

A handheld camera (:func:`handheld_camera`) is drawn per frame for a placed
person instead: 1.0-1.8 m high, level or pitched a little, a phone's field of
view (55-75 degrees across), in front of or beside the person at the distance
where their body fills from a fifth of the image height to three times it
(half bodies and, one time in five, portraits down to head and shoulders: the
head kept in view, the rest cut off).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
import torch

from humanscene.constants import WALL_HEIGHT
from humanscene.furniture import make_furniture
from humanscene.geometry.boxes import Box3D
from humanscene.scene import Camera
from humanscene.synth.furniture import Placed

WALL_THICKNESS = 0.1
PROX_FOCAL_PX = 1060.5
PROX_WIDTH_PX = 1920
PLACEMENT_MARGIN = 0.08  # free space kept between footprints, metres
FLOOR_COLORS = [
    (0.55, 0.40, 0.25),
    (0.70, 0.56, 0.38),
    (0.50, 0.50, 0.50),
    (0.75, 0.70, 0.60),
    (0.32, 0.26, 0.20),
    (0.35, 0.40, 0.50),
    (0.60, 0.58, 0.55),
]

# Room kinds and the furniture they hold: (category, against a wall, count range).
ROOM_KINDS: dict[str, list[tuple[str, bool, tuple[int, int]]]] = {
    "bedroom": [
        ("bed", True, (1, 1)),
        ("cabinet", True, (0, 2)),
        ("shelf", True, (0, 1)),
        ("desk", True, (0, 1)),
        ("chair", False, (0, 1)),
        ("sofa", True, (0, 1)),
    ],
    "living": [
        ("sofa", True, (1, 2)),
        ("table", False, (1, 1)),
        ("chair", False, (1, 3)),
        ("shelf", True, (0, 1)),
        ("cabinet", True, (0, 1)),
    ],
    "office": [
        ("desk", True, (1, 2)),
        ("chair", False, (1, 2)),
        ("shelf", True, (0, 2)),
        ("cabinet", True, (0, 1)),
        ("sofa", True, (0, 1)),
    ],
    "dining": [
        ("table", False, (1, 1)),
        ("chair", False, (2, 4)),
        ("cabinet", True, (0, 2)),
        ("shelf", True, (0, 1)),
        ("sofa", True, (0, 1)),
    ],
}


@dataclass
class Room:
    """A synthetic room.

    Attributes:
        width, depth: floor extents along x and y, metres.
        kind: a key of ``ROOM_KINDS``.
        furniture: the placed pieces.
        camera: the room's static camera.
        floor_color, wall_color: RGB in [0, 1].
        light: (3,) direction the main light shines along.
        ambient: the light's ambient share.
        light_color: (3,) RGB gain of the light: its warmth and brightness.
    """

    width: float
    depth: float
    kind: str
    furniture: list[Placed] = field(default_factory=list)
    camera: Camera | None = None
    floor_color: list[float] = field(default_factory=lambda: [0.6, 0.55, 0.5])
    wall_color: list[float] = field(default_factory=lambda: [0.85, 0.85, 0.8])
    floor_pattern: str = "tiles"
    light: np.ndarray = field(default_factory=lambda: np.array([0.3, 0.5, -1.0]))
    ambient: float = 0.35
    light_color: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])

    def wall_boxes(self) -> Box3D:
        """The four walls as solid boxes just outside the floor, float64."""
        w, d, t, h = self.width, self.depth, WALL_THICKNESS, WALL_HEIGHT
        centers = [[0, d / 2 + t / 2, h / 2], [0, -d / 2 - t / 2, h / 2],
                   [w / 2 + t / 2, 0, h / 2], [-w / 2 - t / 2, 0, h / 2]]  # fmt: skip
        sizes = [[w + 2 * t, t, h], [w + 2 * t, t, h], [t, d, h], [t, d, h]]
        return Box3D(
            torch.tensor(centers, dtype=torch.float64),
            torch.tensor(sizes, dtype=torch.float64),
            torch.eye(3, dtype=torch.float64).expand(4, 3, 3),
        )

    def furniture_parts(self) -> Box3D:
        """Every part of every piece as world boxes, batch shape (P,), float64."""
        return Box3D.cat([piece.part_boxes() for piece in self.furniture])

    def free(self, footprint: np.ndarray) -> bool:
        """Whether a (4, 2) footprint lies in the room clear of all furniture."""
        polygon = shapely.Polygon(footprint)
        inside = shapely.box(
            -self.width / 2, -self.depth / 2, self.width / 2, self.depth / 2
        )
        if not inside.contains(polygon):
            return False
        return not any(
            polygon.intersects(shapely.Polygon(p.footprint(PLACEMENT_MARGIN)))
            for p in self.furniture
        )


def _against_wall(room: Room, piece, rng: np.random.Generator) -> Placed | None:
    """A placement with the piece's back (+y) to a random wall."""
    w, d = piece.size[:2]
    walls = [  # (yaw, the wall's coordinate along its normal, along-wall extent)
        (0.0, "y", room.depth / 2, room.width),
        (np.pi, "y", -room.depth / 2, room.width),
        (np.pi / 2, "x", -room.width / 2, room.depth),
        (-np.pi / 2, "x", room.width / 2, room.depth),
    ]
    yaw, axis, coord, length = walls[rng.integers(4)]
    if length < w + 0.1:
        return None
    along = rng.uniform(-(length - w) / 2, (length - w) / 2)
    inward = coord - np.sign(coord) * (d / 2 + 0.02)
    x, y = (along, inward) if axis == "y" else (inward, along)
    return Placed(piece, float(x), float(y), float(yaw + rng.normal(0, 0.02)))


def _free_standing(room: Room, piece, rng: np.random.Generator) -> Placed:
    # room to walk around it: a person stands up to 0.8 m off its edges
    half = np.array([room.width, room.depth]) / 2 - max(piece.size[:2]) / 2 - 0.8
    half = np.maximum(half, 0.1)
    x, y = rng.uniform(-half, half)
    yaw = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2]) + rng.normal(0, 0.15)
    return Placed(piece, float(x), float(y), float(yaw))


def _at_table(room: Room, piece, rng: np.random.Generator) -> Placed | None:
    """A chair at a random table or desk, facing it across one of its edges."""
    tables = [p for p in room.furniture if p.furniture.category in ("table", "desk")]
    if not tables:
        return _free_standing(room, piece, rng)
    table = tables[rng.integers(len(tables))]
    tw, td = table.furniture.size[:2]
    # sides of the table in its own frame (outward normals below); a table's
    # back long side (+y) stays free, a desk is only sat at from the front
    side = int(rng.choice([0, 2, 3])) if table.furniture.category == "table" else 0
    normal = np.array([[0, -1], [0, 1], [1, 0], [-1, 0]][side], float)
    along = (tw if side < 2 else td) / 2
    reach = (td if side < 2 else tw) / 2
    offset = rng.uniform(-0.6, 0.6) * max(along - 0.3, 0.0)
    drawers = [q for q in table.furniture.parts if q.name == "drawers"]
    if drawers and side == 0:  # knee space only where the drawer block is not
        low = -along + piece.size[0] / 2
        high = drawers[0].center[0] - drawers[0].size[0] / 2 - piece.size[0] / 2 - 0.05
        if high < low:
            return None
        offset = rng.uniform(low, high)
    gap = piece.size[1] / 2 + rng.uniform(0.02, 0.15)
    local = normal * (reach + gap) + np.array([-normal[1], normal[0]]) * offset
    c, s = np.cos(table.yaw), np.sin(table.yaw)
    xy = np.array([[c, -s], [s, c]]) @ local + [table.x, table.y]
    # the chair faces the table: its front (-y) points along -normal
    facing = -(np.array([[c, -s], [s, c]]) @ normal)
    yaw = np.arctan2(facing[0], -facing[1]) + rng.normal(0, 0.1)
    return Placed(piece, float(xy[0]), float(xy[1]), float(yaw))


def light_color(rng: np.random.Generator) -> list[float]:
    """A lamp's or window's colour: warm to cool, dim to bright."""
    warmth = rng.uniform(-1.0, 1.0)
    gain = np.array([1.0 + 0.12 * warmth, 1.0, 1.0 - 0.12 * warmth])
    return (gain * rng.uniform(0.8, 1.25)).tolist()


def make_room(rng: np.random.Generator, max_objects: int = 8) -> Room:
    """A random room with 3-8 placed pieces (fewer only if they do not fit)."""
    kind = list(ROOM_KINDS)[rng.integers(len(ROOM_KINDS))]
    room = Room(
        width=float(rng.uniform(3.8, 6.5)),
        depth=float(rng.uniform(3.8, 6.5)),
        kind=kind,
        floor_color=np.clip(
            np.asarray(FLOOR_COLORS[rng.integers(len(FLOOR_COLORS))])
            * rng.uniform(0.85, 1.15),
            0,
            1,
        ).tolist(),
        wall_color=np.clip(
            rng.uniform(0.7, 0.95) + rng.normal(0, 0.04, 3), 0, 1
        ).tolist(),
        floor_pattern=str(rng.choice(["tiles", "wood"])),
        light=np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), -1.0]),
        ambient=float(rng.uniform(0.2, 0.55)),
        light_color=light_color(rng),
    )
    wanted = []
    for category, wall, (low, high) in ROOM_KINDS[kind]:
        wanted += [(category, wall)] * int(rng.integers(low, high + 1))
    # seats go last so they can find their tables
    wanted.sort(key=lambda item: item[0] == "chair")
    for category, wall in wanted[:max_objects]:
        piece = make_furniture(category, rng)
        for _ in range(30):
            if category == "chair":
                placed = _at_table(room, piece, rng)
            elif wall:
                placed = _against_wall(room, piece, rng)
            else:
                placed = _free_standing(room, piece, rng)
            if placed is not None and room.free(placed.footprint()):
                room.furniture.append(placed)
                break
    while len(room.furniture) < 3:  # top up small rooms with wall pieces
        piece = make_furniture(str(rng.choice(["cabinet", "shelf", "chair"])), rng)
        placed = _against_wall(room, piece, rng)
        if placed is not None and room.free(placed.footprint()):
            room.furniture.append(placed)
    return room


def prox_intrinsics(width: int, height: int) -> torch.Tensor:
    """PROX colour-camera intrinsics scaled to the image (centred principal point)."""
    return focal_intrinsics(PROX_FOCAL_PX * width / PROX_WIDTH_PX, width, height)


def focal_intrinsics(focal: float, width: int, height: int) -> torch.Tensor:
    """K of a focal length in pixels with the principal point at the centre."""
    return torch.tensor(
        [[focal, 0.0, width / 2], [0.0, focal, height / 2], [0.0, 0.0, 1.0]]
    )


def look_camera(
    position: np.ndarray,
    yaw: float,
    pitch: float,
    width: int,
    height: int,
    K: torch.Tensor | None = None,
) -> Camera:
    """A level camera at ``position`` looking along ``yaw``, pitched down by ``pitch``.

    ``yaw`` is the heading of the optical axis in the world (0: +y); ``K``
    the intrinsics (PROX's scaled to the image by default).
    """
    forward = np.array(
        [np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), -np.sin(pitch)]
    )
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    world_from_camera = np.eye(4)
    world_from_camera[:3, :3] = np.stack([right, down, forward], axis=1)
    world_from_camera[:3, 3] = position
    return Camera(
        prox_intrinsics(width, height) if K is None else K,
        width,
        height,
        torch.tensor(world_from_camera, dtype=torch.float32),
    )


def place_camera(
    room: Room, rng: np.random.Generator, width: int, height: int
) -> Camera:
    """A PROX-like camera near a wall, looking into the room past its centre."""
    for _ in range(100):
        wall = rng.integers(4)
        t = rng.uniform(-0.35, 0.35)
        inset = rng.uniform(0.15, 0.45)
        hw, hd = room.width / 2, room.depth / 2
        spots = [
            (t * room.width, -hd + inset),
            (t * room.width, hd - inset),
            (-hw + inset, t * room.depth),
            (hw - inset, t * room.depth),
        ]
        x, y = spots[wall]
        clear = np.array(
            [
                [x + 0.3, y + 0.3],
                [x - 0.3, y + 0.3],
                [x - 0.3, y - 0.3],
                [x + 0.3, y - 0.3],
            ]
        )
        if not all(
            not shapely.Polygon(clear).intersects(shapely.Polygon(p.footprint()))
            for p in room.furniture
        ):
            continue
        # look at the furniture people use (seats, beds, tables), as PROX does
        used = [(p.x, p.y) for p in room.furniture if p.furniture.surfaces]
        target = np.mean(used, axis=0) if used else np.zeros(2)
        target = target + rng.normal(0.0, 0.3, 2)
        yaw = np.arctan2(target[0] - x, target[1] - y) + rng.normal(0, 0.08)
        camera_height = rng.uniform(1.2, 2.0)
        half_fov = np.degrees(
            np.arctan(height / 2 / prox_intrinsics(width, height)[1, 1].item())
        )
        steepest = half_fov + np.degrees(np.arctan((camera_height - 1.85) / 2.5))
        pitch = rng.uniform(10.0, float(np.clip(steepest, 10.0, 35.0)))
        return look_camera(
            np.array([x, y, camera_height]),
            float(yaw),
            float(np.radians(pitch)),
            width,
            height,
        )
    raise RuntimeError("no free spot for the camera")  # rooms are re-drawn on this


HANDHELD_HEIGHT = (1.0, 1.8)  # metres
HANDHELD_FOV = (55.0, 75.0)  # degrees across the image
HANDHELD_FILL = (0.2, 1.6)  # body height over image height; past 1 cuts it off
HANDHELD_PORTRAIT = (1.6, 3.0)  # head and shoulders to half a body
HANDHELD_PORTRAIT_SHARE = 0.2
HANDHELD_MAX_PITCH = 30.0  # degrees up or down
HANDHELD_MIN_DISTANCE = 0.6  # metres from the body's axis


def handheld_camera(
    room: Room,
    vertices: np.ndarray,
    facing: np.ndarray,
    rng: np.random.Generator,
    width: int,
    height: int,
    attempts: int = 40,
) -> Camera | None:
    """A photo of the person with world ``vertices`` (V, 3) facing along
    ``facing`` (2,): taken from within 80 degrees of their front (from
    anywhere one time in five), by a camera standing in the room clear of
    the furniture; None when no spot is found."""
    hfov = np.radians(rng.uniform(*HANDHELD_FOV))
    focal = width / 2 / np.tan(hfov / 2)
    K = focal_intrinsics(float(focal), width, height)
    low, high = float(vertices[:, 2].min()), float(vertices[:, 2].max())
    span = high - low
    centre = vertices[:, :2].mean(0)
    front = np.arctan2(facing[0], facing[1])
    for _ in range(attempts):
        portrait = rng.random() < HANDHELD_PORTRAIT_SHARE
        fill = rng.uniform(*(HANDHELD_PORTRAIT if portrait else HANDHELD_FILL))
        distance = max(span * focal / (fill * height), HANDHELD_MIN_DISTANCE)
        spread = np.pi if rng.random() < 0.2 else np.radians(80)
        azimuth = front + rng.uniform(-spread, spread)
        eye_xy = centre + distance * np.array([np.sin(azimuth), np.cos(azimuth)])
        spot = eye_xy + np.array([[0.2, 0.2], [-0.2, 0.2], [-0.2, -0.2], [0.2, -0.2]])
        if not room.free(spot):
            continue
        eye_z = rng.uniform(*HANDHELD_HEIGHT)
        # aim at the middle of what the frame holds: the whole body, or from
        # the head down as far as the frame reaches
        shown = span / max(fill, 1.0)
        target_z = high + 0.04 * shown - shown / 2 if fill > 1 else (low + high) / 2
        to_target = centre - eye_xy
        pitch = np.arctan2(eye_z - target_z, np.linalg.norm(to_target))
        pitch += np.radians(rng.normal(0.0, 2.0))
        if abs(np.degrees(pitch)) > HANDHELD_MAX_PITCH:
            continue
        yaw = np.arctan2(to_target[0], to_target[1]) + rng.normal(0.0, 0.04)
        return look_camera(
            np.array([*eye_xy, eye_z]), float(yaw), float(pitch), width, height, K
        )
    return None
