"""People in rooms: a random anny body in one interaction, placed so its contact
segments rest on their surfaces and nothing penetrates.

Placement puts the soles on the floor (standing, walking, touching a table), the
gluteus on a seat (chair, sofa, bed edge), the back on a mattress or sofa seat
(lying), and a hand on a table top (touching; both hands when leaning). The
contact points sink ``CONTACT_SINK`` into their surface so the strict contact of
docs/spec.md §9 holds; a placement is rejected when any vertex goes deeper than
``MAX_PENETRATION`` into furniture, walls or floor, when fewer than
``MIN_NON_COLLISION`` of the vertices are free, or when the person is not in
the camera's view.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree

from humanscene.constants import CONTACT_TOLERANCE_M, INTERACTIONS
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.rotations import rotation_z
from humanscene.geometry.sdf import box_signed_distance
from humanscene.geometry.transforms import project
from humanscene.scene import Camera
from humanscene.synth import poses
from humanscene.synth.furniture import Placed
from humanscene.synth.room import Room

CONTACT_SINK = 0.0005  # metres the contact points sink into their support
MAX_PENETRATION = 0.01  # metres: placements deeper into anything are rejected
MIN_NON_COLLISION = 0.99
MIN_IN_VIEW = 0.97  # share of body vertices that must project into the image
PERSON_GAP = 0.05  # metres: the least gap between two people of a frame
HAIR_NAPE = 0.03  # metres above the head's lowest vertex where hair starts behind
HAIR_CROWN = 0.05  # metres below the crown where it starts in front (the hairline)

_EDGE_NORMALS = np.array([[0, -1], [0, 1], [1, 0], [-1, 0]], float)
# What each interaction needs in the room (the rest need only the floor).
_NEEDS = {
    "sit_chair": ("chair",),
    "sit_sofa": ("sofa",),
    "sit_bed": ("bed",),
    "lie_bed": ("bed",),
    "lie_sofa": ("sofa",),
    "touch_table": ("table", "desk"),
    "lean_table": ("table", "desk"),
}


@dataclass
class Person:
    """A placed person.

    Attributes:
        pose: (24, 3, 3) rotations, ``pose[0]`` in the world.
        shape: (6,) anny phenotype values.
        transl: (3,) world root position.
        vertices: (V, 3) world vertices.
        interaction: a key of ``INTERACTIONS``.
        support: index of the supporting piece of furniture, or -1 for the floor.
        contact: per contact segment, whether it is within 2 cm of a surface.
    """

    pose: np.ndarray
    shape: np.ndarray
    transl: np.ndarray
    vertices: np.ndarray
    interaction: str
    support: int
    contact: dict[str, bool]


def feasible_interactions(placer: Placer) -> list[str]:
    """The interactions whose furniture the room has, in the camera's view."""
    return [name for name in INTERACTIONS if name not in _NEEDS or placer._pieces(name)]


def sample_shape(rng: np.random.Generator) -> np.ndarray:
    """Adult anny phenotypes: gender, age, muscle, weight, height, proportions."""
    low = np.array([0.0, 0.35, 0.2, 0.2, 0.2, 0.3])
    high = np.array([1.0, 0.9, 0.8, 0.8, 0.9, 0.7])
    return rng.uniform(low, high)


def _yaw_matrix(yaw: float) -> np.ndarray:
    """``Rz(yaw)`` as a float64 array."""
    return rotation_z(torch.tensor(float(yaw), dtype=torch.float64)).numpy()


class Placer:
    """Places people in one room; keeps the room's collision geometry.

    Args:
        body: the anny body model (``load_body_model("anny")``).
        room: the room, with its camera.
        rng: random numbers.
    """

    def __init__(self, body, room: Room, rng: np.random.Generator) -> None:
        self.body, self.room, self.rng = body, room, rng
        self.segments = {k: v.numpy() for k, v in body.segments.items()}
        self.soles = np.concatenate([self.segments["L_Leg"], self.segments["R_Leg"]])
        self.groups = vertex_groups(body)
        self.solids = Box3D.cat([room.furniture_parts(), room.wall_boxes()])
        self.attempts = 0
        self.rejections: Counter[str] = Counter()  # why attempts failed
        self._spots: dict[int, list[tuple[int, float]]] = {}
        self.others: list[np.ndarray] = []  # vertices of people already in the frame

    # ------------------------------------------------------------ body

    def _pose_batch(self, locals_: list[np.ndarray], yaw_rotation: np.ndarray, shape):
        """Vertices (K, V, 3) and joints (K, 24, 3) at transl 0 for K local poses."""
        pose = torch.tensor(np.stack(locals_), dtype=torch.float32)
        pose[:, 0] = torch.tensor(yaw_rotation, dtype=torch.float32)
        k = len(locals_)
        with torch.no_grad():
            out = self.body(
                pose,
                torch.tensor(shape, dtype=torch.float32).expand(k, -1),
                torch.zeros(k, 3),
            )
        return out.vertices.double().numpy(), out.joints.double().numpy(), pose.numpy()

    def _rest_joints(self, shape: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            out = self.body(
                torch.eye(3).repeat(1, 24, 1, 1),
                torch.tensor(shape, dtype=torch.float32)[None],
                torch.zeros(1, 3),
            )
        return out.joints[0].double().numpy()

    # ------------------------------------------------------------ checks

    def signed_distance(self, vertices: np.ndarray) -> np.ndarray:
        """(V,) distance to furniture, walls and floor (union), in float32
        (plenty for the millimetre tolerances here)."""
        points = torch.from_numpy(vertices).float()
        near = self._near(vertices).to(torch.float32)
        distance = points[:, 2].clone()
        if near.batch_shape[0]:
            distance = torch.minimum(
                distance, box_signed_distance(points, near).amin(dim=-1)
            )
        return distance.numpy()

    def _near(self, vertices: np.ndarray) -> Box3D:
        """The solids whose boxes come within 0.3 m of the body's bounding box."""
        low, high = vertices.min(0) - 0.3, vertices.max(0) + 0.3
        corners = self.solids.corners().numpy()
        overlap = (corners.max(1) >= low).all(1) & (corners.min(1) <= high).all(1)
        return self.solids[torch.from_numpy(overlap)]

    def _in_view(self, vertices: np.ndarray, camera: Camera) -> bool:
        cam = camera.to_camera(torch.from_numpy(vertices).float())
        u, v = project(cam, camera.K).numpy().T
        inside = (
            (cam[:, 2].numpy() > 0.3)
            & (u >= 0)
            & (u < camera.width)
            & (v >= 0)
            & (v < camera.height)
        )
        return inside.mean() >= MIN_IN_VIEW

    def _rejection(
        self, vertices: np.ndarray, camera: Camera | None = None
    ) -> str | None:
        """Why a placed body is not acceptable, or None when it is: it must not
        penetrate, must come no nearer than ``PERSON_GAP`` to the people in
        ``others`` and must be in view of ``camera`` (the room's when None)."""
        distance = self.signed_distance(vertices)
        if distance.min() < -MAX_PENETRATION:
            return "penetration"
        if (distance > 0).mean() < MIN_NON_COLLISION:
            return "collision"
        if self.others and _nearest(vertices, self.others) < PERSON_GAP:
            return "crowded"
        if not self._in_view(vertices, self.room.camera if camera is None else camera):
            return "out of view"
        return None

    def _fail(self, reason: str) -> None:
        """Record why a placement could not be made; returns None."""
        self.rejections[reason] += 1

    def contact_labels(self, vertices: np.ndarray) -> dict[str, bool]:
        distance = self.signed_distance(vertices)
        return {
            name: bool((distance[idx] <= CONTACT_TOLERANCE_M).any())
            for name, idx in self.segments.items()
        }

    # ------------------------------------------------------------ placement

    def place(
        self, interaction: str, max_attempts: int = 20, camera: Camera | None = None
    ) -> Person | None:
        """A person in ``interaction``, or None when every attempt was rejected
        (in view of ``camera``, the room's when None)."""
        for _ in range(max_attempts):
            self.attempts += 1
            shape = sample_shape(self.rng)
            placed = getattr(self, f"_{INTERACTIONS[interaction]}")(interaction, shape)
            if placed is None:
                continue  # the method recorded why
            vertices, pose, transl, support = placed
            reason = self._rejection(vertices, camera)
            if reason is not None:
                self._fail(reason)
                continue
            return Person(
                pose, shape, transl, vertices, interaction, support,
                self.contact_labels(vertices),
            )  # fmt: skip
        return None

    def _table_spots(self, index: int) -> list[tuple[int, float]]:
        """Free places to stand at a table or desk: (edge, offset along it).

        An edge is named by its outward normal in the piece's frame
        (``_EDGE_NORMALS``); a desk is only stood at from the front.
        """
        if index in self._spots:
            return self._spots[index]
        piece = self.room.furniture[index]
        half = piece.furniture.size[:2] / 2
        spots = []
        for edge in [0] if piece.furniture.category == "desk" else range(4):
            n = _EDGE_NORMALS[edge]
            t = np.array([-n[1], n[0]])  # along the edge
            span = max(np.abs(t) @ half - 0.25, 0.0)
            for offset in np.linspace(-span, span, 7):
                corners = [
                    n * (np.abs(n) @ half + d) + t * (offset + a)
                    for d in (0.1, 0.7)
                    for a in (-0.25, 0.25)
                ]
                footprint = piece.to_world(np.c_[corners, np.zeros(4)])[
                    [0, 1, 3, 2], :2
                ]
                if self.room.free(footprint):
                    spots.append((edge, float(offset)))
        self._spots[index] = spots
        return spots

    def _pick(self, interaction: str) -> tuple[int, Placed]:
        """A random piece for an interaction, with its index in the room."""
        pieces = self._pieces(interaction)
        index = pieces[self.rng.integers(len(pieces))]
        return index, self.room.furniture[index]

    def _pieces(self, interaction: str) -> list[int]:
        """Pieces for an interaction whose centre the camera sees."""
        return [
            i
            for i, p in enumerate(self.room.furniture)
            if p.furniture.category in _NEEDS[interaction]
            and self._column_in_view(np.array([p.x, p.y]), 1.2)
            and (INTERACTIONS[interaction] != "touch" or self._table_spots(i))
        ]

    def _finish(self, vertices, joints, pose, shift, support):
        return vertices + shift, pose, joints[0] + shift, support

    def _floor_point(self, margin: float = 0.4) -> np.ndarray:
        """A floor point in the room where a standing person would be in view."""
        half = np.array([self.room.width, self.room.depth]) / 2 - margin
        for _ in range(100):
            point = self.rng.uniform(-half, half)
            spot = point + np.array(
                [[0.3, 0.3], [-0.3, 0.3], [-0.3, -0.3], [0.3, -0.3]]
            )
            if self._column_in_view(point) and self.room.free(spot):
                return point
        return self.rng.uniform(-half, half)

    def _column_in_view(self, xy: np.ndarray, height: float = 1.75) -> bool:
        """Whether a vertical segment up from the floor at ``xy`` is in the image."""
        camera = self.room.camera
        ends = torch.tensor(
            [[xy[0], xy[1], 0.0], [xy[0], xy[1], height]], dtype=torch.float32
        )
        cam = camera.to_camera(ends)
        if (cam[:, 2] < 1.0).any():
            return False
        uv = camera.project(ends)
        w, h = camera.width, camera.height
        return bool(
            (
                (uv[:, 0] > 0.1 * w)
                & (uv[:, 0] < 0.9 * w)
                & (uv[:, 1] > 0.02 * h)
                & (uv[:, 1] < 0.98 * h)
            ).all()
        )

    def _stand(self, interaction: str, shape):
        rest = self._rest_joints(shape)
        template = (poses.walk if interaction == "walk" else poses.stand)(self.rng)
        local = poses.perturb(poses.solve_pose(template, rest), self.rng, 0.04)
        yaw = _yaw_matrix(self.rng.uniform(-np.pi, np.pi))
        vertices, joints, pose = self._pose_batch([local], yaw, shape)
        soles = self.soles
        xy = self._floor_point()
        shift = np.array(
            [*(xy - joints[0, 0, :2]), -vertices[0, soles, 2].min() - CONTACT_SINK]
        )
        return self._finish(vertices[0], joints[0], pose[0], shift, -1)

    def _sit(self, interaction: str, shape):
        index, piece = self._pick(interaction)
        seat = piece.furniture.surface(
            "mattress" if interaction == "sit_bed" else "seat"
        )
        rest = self._rest_joints(shape)
        knees = [-0.35, -0.15, 0.0, 0.2, 0.45, 0.8]
        style = poses.sit_style(self.rng)
        locals_ = [
            poses.perturb(
                poses.solve_pose(poses.sit(self.rng, k, style), rest), self.rng, 0.03
            )
            for k in knees
        ]
        side = float(self.rng.choice([1.0, -1.0]))  # bed: sit on the +x or -x side
        if interaction == "sit_bed":  # facing out across that side
            body_yaw = piece.yaw + side * np.pi / 2
        else:
            body_yaw = piece.yaw
        body_yaw += self.rng.normal(0, 0.08)
        yaw = _yaw_matrix(body_yaw)
        vertices, joints, pose = self._pose_batch(locals_, yaw, shape)
        # into the piece's frame
        local = piece.to_local(vertices)
        soles = self.soles
        floor_z = -piece.furniture.size[2] / 2
        # where the gluteus goes on the seat, in the piece's frame
        if interaction == "sit_bed":
            target_x = side * (seat.size[0] / 2 - self.rng.uniform(0.1, 0.18))
            target_y = seat.center[1] + self.rng.uniform(-0.3, 0.3) * seat.size[1]
        else:
            free = seat.size[0] / 2 - 0.3
            target_x = self.rng.uniform(-free, free) if free > 0 else 0.0
            back_edge = seat.center[1] + seat.size[1] / 2 - self.rng.uniform(0.01, 0.04)
            front_edge = seat.center[1] - seat.size[1] / 2
        shins = self.groups["lower_legs"]
        candidates = []  # (how far the feet stay above the floor, k, shift)
        for k in range(len(knees)):
            v = local[k]
            glute = v[self.segments["gluteus"]].mean(0)
            shift = np.zeros(3)
            if interaction == "sit_bed":
                shift[:2] = [target_x - glute[0], target_y - glute[1]]
            else:
                # back against the backrest, or further forward if the shins
                # would not clear the seat's front otherwise
                shift[0] = target_x - glute[0]
                shift[1] = min(
                    back_edge - v[:, 1].max(), front_edge - 0.01 - v[shins, 1].max()
                )
                if glute[1] + shift[1] < front_edge + 0.08:
                    continue  # the gluteus would slide off the seat
            shift[2] = seat.center[2] - v[self.groups["seat"], 2].min() - CONTACT_SINK
            feet = v[soles, 2].min() + shift[2] - floor_z
            if feet > -0.002:  # the floor may not push the feet up
                candidates.append((feet, k, shift))
        if not candidates:
            return self._fail("seat does not fit")
        # feet nearest the floor first; the first that fits the room wins
        for _, k, shift_local in sorted(candidates, key=lambda c: c[0]):
            shift = piece.turn_to_world(shift_local)
            placed = self._finish(vertices[k], joints[k], pose[k], shift, index)
            reason = self._rejection(placed[0])
            if reason is None:
                return placed
        return self._fail(reason)

    def _lie(self, interaction: str, shape):
        index, piece = self._pick(interaction)
        surface = piece.furniture.surface(
            "mattress" if interaction == "lie_bed" else "seat"
        )
        rest = self._rest_joints(shape)
        on_sofa = interaction == "lie_sofa"
        bends = [0.0, 0.3, 0.6, 0.9, 1.2, 1.5] if on_sofa else [0.0]
        seed = int(self.rng.integers(2**32))  # the same random details for every bend
        locals_ = []
        for bend in bends:
            draw = np.random.default_rng(seed)
            template = poses.lie(draw, bend, hands_on_belly=on_sofa)
            locals_.append(poses.perturb(poses.solve_pose(template, rest), draw, 0.03))
        # body up (+z) along the piece's long axis, front (-y) to the ceiling
        if interaction == "lie_bed":
            head_dir = np.array([0.0, 1.0, 0.0])  # toward the headboard
        else:
            head_dir = np.array([self.rng.choice([1.0, -1.0]), 0.0, 0.0])
        down = np.array([0.0, 0.0, -1.0])  # where the body's +y (its back) goes
        lying = np.stack([np.cross(down, head_dir), down, head_dir], axis=1)
        rotation = _yaw_matrix(piece.yaw) @ lying
        vertices, joints, pose = self._pose_batch(locals_, rotation, shape)
        axis = 1 if interaction == "lie_bed" else 0
        lengths = np.ptp(piece.to_local(vertices)[..., axis], axis=1)
        fits = np.flatnonzero(lengths <= surface.size[axis] - 0.04)
        if not len(fits):
            return self._fail("too long to lie there")
        k = int(fits[0])  # the straightest pose that fits
        vertices, joints, pose = vertices[k : k + 1], joints[k : k + 1], pose[k : k + 1]
        v = piece.to_local(vertices[0])
        shift = np.zeros(3)
        other = 1 - axis
        if interaction == "lie_bed":
            head_end = (
                surface.center[1] + surface.size[1] / 2 - self.rng.uniform(0.05, 0.2)
            )
            shift[1] = head_end - v[:, 1].max()
        else:
            shift[axis] = (
                surface.center[axis] - (v[:, axis].max() + v[:, axis].min()) / 2
            )
        span = surface.size[other] / 2 - 0.35
        target = surface.center[other] + (
            self.rng.uniform(-span, span) if span > 0 else 0.0
        )
        shift[other] = target - v[self.segments["back"], other].mean()
        shift[2] = surface.center[2] - v[:, 2].min() - CONTACT_SINK
        shift = piece.turn_to_world(shift)
        return self._finish(vertices[0], joints[0], pose[0], shift, index)

    def _touch(self, interaction: str, shape):
        index, piece = self._pick(interaction)
        top = piece.furniture.surface("top")
        both = interaction == "lean_table"
        side = "both" if both else str(self.rng.choice(["left", "right"]))
        first_lean = (
            self.rng.uniform(0.25, 0.6) if both else self.rng.uniform(0.0, 0.15)
        )
        lean = first_lean
        base = poses.stand(self.rng)

        def reaching(height: float) -> np.ndarray:
            return poses.solve_pose(poses.reach(base, side, height, lean), rest)

        spots = self._table_spots(index)
        if not spots:
            return self._fail("no free table edge")
        edge, offset = spots[self.rng.integers(len(spots))]
        normal = _EDGE_NORMALS[edge]
        rest = self._rest_joints(shape)
        facing = -normal  # the person looks across the edge into the top
        body_yaw = (
            piece.yaw + np.arctan2(facing[0], -facing[1]) + self.rng.normal(0, 0.05)
        )
        yaw = _yaw_matrix(body_yaw)
        floor_z = -piece.furniture.size[2] / 2
        soles = self.soles
        hands = {
            "left": self.segments["L_Hand"],
            "right": self.segments["R_Hand"],
            "both": np.concatenate([self.segments["L_Hand"], self.segments["R_Hand"]]),
        }[side]

        def hand_gap(heights):
            """Posed batch and the lowest hand point's height over the top."""
            vertices, joints, pose = self._pose_batch(
                [reaching(h) for h in heights], yaw, shape
            )
            local = piece.to_local(vertices)
            lift = (
                floor_z - local[:, soles, 2].min(1) - CONTACT_SINK
            )  # soles on the floor
            gap = local[:, hands, 2].min(1) + lift - top.center[2]
            return vertices, joints, pose, local, lift, gap

        heights = np.linspace(-0.9, 0.6, 8)
        for extra in (0.0, 0.25, 0.5):  # lean further when the arm alone cannot reach
            lean = first_lean + extra
            vertices, joints, pose, local, lift, gap = hand_gap(heights)
            if gap.min() <= 0 <= gap.max():
                break
        else:
            return self._fail("hand cannot reach the top")
        above, below = np.flatnonzero(gap > 0), np.flatnonzero(gap <= 0)
        i, j = above[np.argmin(gap[above])], below[np.argmax(gap[below])]
        # refine the arm height between the two bracketing ones
        height = heights[i] + (heights[j] - heights[i]) * gap[i] / (gap[i] - gap[j])
        vertices, joints, pose, local, lift, gap = hand_gap([height])
        if gap[0] > 0.005:
            return self._fail("hand hovers over the top")
        v = local[0]
        hand_point = v[hands][np.argmin(v[hands, 2])]
        # slide the body so that point lies just inside the edge, anywhere along it
        axis = 1 if edge < 2 else 0
        along = 1 - axis
        shift = np.zeros(3)
        shift[axis] = normal[axis] * (top.size[axis] / 2 - self.rng.uniform(0.05, 0.15))
        shift[axis] -= hand_point[axis]
        tangent = np.array([-normal[1], normal[0]])
        shift[along] = tangent[along] * offset - hand_point[along]
        shift[2] = lift[0]
        shift = piece.turn_to_world(shift)
        return self._finish(vertices[0], joints[0], pose[0], shift, -1)


def _nearest(vertices: np.ndarray, others: list[np.ndarray]) -> float:
    """The least distance from ``vertices`` (V, 3) to the vertices of others."""
    tree = cKDTree(np.concatenate(others))
    return float(tree.query(vertices, k=1)[0].min())


def vertex_groups(body) -> dict[str, np.ndarray]:
    """anny vertices by body region, from each vertex's dominant skinning bone.

    Returns:
        ``skin`` (head, neck, hands), ``hair`` (the back and top of the head,
        in the rest pose: a front/back cue, as a face is against hair),
        ``torso`` (trunk and arms), ``legs`` (hips to ankles), ``feet``,
        ``lower_legs`` (shins and feet) and ``seat`` (pelvis, lower spine,
        thighs: what rests on a seat) index arrays.
    """
    model = body.model
    strongest = model.vertex_bone_weights.argmax(1, keepdim=True)
    dominant = model.vertex_bone_indices.gather(1, strongest)[:, 0].numpy()
    labels = list(model.bone_labels)

    def starting(*prefixes: str) -> np.ndarray:
        bones = [i for i, name in enumerate(labels) if name.startswith(prefixes)]
        return np.flatnonzero(np.isin(dominant, bones))

    head = starting("head")
    rest = model.template_vertices.reshape(-1, 3)[head].numpy()  # z up, facing -y
    centre, top = rest.mean(0), rest[:, 2].max()
    behind = (rest[:, 1] > centre[1]) & (rest[:, 2] > rest[:, 2].min() + HAIR_NAPE)
    hair = head[behind | (rest[:, 2] > top - HAIR_CROWN)]
    return {
        "skin": starting("head", "neck", "eye", "wrist", "finger", "metacarpal"),
        "hair": hair,
        "torso": starting(
            "root", "spine", "clavicle", "shoulder", "upperarm", "lowerarm"
        ),
        "legs": starting("pelvis", "upperleg", "lowerleg"),
        "feet": starting("foot", "toe"),
        "lower_legs": starting("lowerleg", "foot", "toe"),
        "seat": starting("root", "pelvis", "spine05", "spine04", "upperleg"),
    }
