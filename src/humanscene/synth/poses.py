"""Pose templates for the synthetic people, built by aiming limbs.

A template says where limbs point in the body's canonical frame (z up, facing
-y, left = +x): the thigh (hip to knee), shin (knee to ankle), upper arm
(shoulder to elbow) and forearm (elbow to wrist), plus fixed turns of the
spine, neck and head. :func:`solve_pose` turns it into the 24 local joint
rotations of the body models, walking SMPL's kinematic tree: each aimed joint
gets the smallest rotation that points its bone from the rest pose's direction
to the target, given the rotations of its parents.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from humanscene.constants import SMPL_JOINT_NAMES, SMPL_PARENTS

J = {name: i for i, name in enumerate(SMPL_JOINT_NAMES)}
# An aimed joint turns the bone from it to this child joint.
AIM_CHILD = {
    J["left_hip"]: J["left_knee"],
    J["right_hip"]: J["right_knee"],
    J["left_knee"]: J["left_ankle"],
    J["right_knee"]: J["right_ankle"],
    J["left_shoulder"]: J["left_elbow"],
    J["right_shoulder"]: J["right_elbow"],
    J["left_elbow"]: J["left_wrist"],
    J["right_elbow"]: J["right_wrist"],
}


def axis_angle(vector) -> np.ndarray:
    """Rotation matrix of a rotation vector (radians)."""
    vector = np.asarray(vector, float)
    angle = np.linalg.norm(vector)
    if angle < 1e-12:
        return np.eye(3)
    k = vector / angle
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


def aim(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction ``source`` to ``target``."""
    a = source / np.linalg.norm(source)
    b = target / np.linalg.norm(target)
    axis = np.cross(a, b)
    sin, cos = np.linalg.norm(axis), float(a @ b)
    if sin < 1e-9:
        if cos > 0:
            return np.eye(3)
        helper = np.eye(3)[np.argmin(np.abs(a))]
        axis = np.cross(a, helper)
        return axis_angle(np.pi * axis / np.linalg.norm(axis))
    return axis_angle(np.arctan2(sin, cos) * axis / sin)


def direction(forward: float = 0.0, side: float = 0.0, up: float = -1.0) -> np.ndarray:
    """A body-frame direction from forward (-y), sideways (+x) and up (+z) parts."""
    return np.array([side, -forward, up], float)


@dataclass
class Template:
    """A pose: aimed limbs and fixed local turns (rotation vectors), body frame.

    Attributes:
        aims: joint name -> target direction of its bone (see ``AIM_CHILD``).
        turns: joint name -> local rotation vector (radians), e.g. the spine.
    """

    aims: dict[str, np.ndarray] = field(default_factory=dict)
    turns: dict[str, np.ndarray] = field(default_factory=dict)


def solve_pose(template: Template, rest_joints: np.ndarray) -> np.ndarray:
    """The (24, 3, 3) local rotations of a template (``pose[0]`` is identity).

    Args:
        template: the pose.
        rest_joints: (24, 3) joints of the body in its rest pose.
    """
    local = np.tile(np.eye(3), (24, 1, 1))
    world = np.tile(np.eye(3), (24, 1, 1))
    aims = {J[name]: np.asarray(v, float) for name, v in template.aims.items()}
    for name, vector in template.turns.items():
        local[J[name]] = axis_angle(vector)
    for j in range(24):
        parent = SMPL_PARENTS[j]
        parent_world = world[parent] if parent >= 0 else np.eye(3)
        if j in aims:
            bone = rest_joints[AIM_CHILD[j]] - rest_joints[j]
            # the bone's direction once its parents have turned, in their frame
            local[j] = aim(bone, parent_world.T @ aims[j])
        world[j] = parent_world @ local[j]
    return local


def perturb(pose: np.ndarray, rng: np.random.Generator, sigma: float) -> np.ndarray:
    """Small random turns (std ``sigma`` radians per axis) on joints 1..23."""
    noisy = pose.copy()
    for j in range(1, 24):
        noisy[j] = noisy[j] @ axis_angle(rng.normal(0.0, sigma, 3))
    return noisy


def _arms_down(rng: np.random.Generator, forward: float = 0.1) -> dict[str, np.ndarray]:
    out = {}
    for side, sign in (("left", 1), ("right", -1)):
        spread = rng.uniform(0.08, 0.2)
        out[f"{side}_shoulder"] = direction(rng.uniform(-0.1, 0.15), sign * spread)
        out[f"{side}_elbow"] = direction(
            forward + rng.uniform(0.0, 0.4), sign * spread * 0.5
        )
    return out


def stand(rng: np.random.Generator) -> Template:
    aims = _arms_down(rng)
    for side, sign in (("left", 1), ("right", -1)):
        aims[f"{side}_hip"] = direction(
            rng.uniform(-0.05, 0.05), sign * rng.uniform(0.0, 0.1)
        )
        aims[f"{side}_knee"] = direction(rng.uniform(-0.08, 0.0), 0.0)
    turns = {"head": [rng.uniform(-0.2, 0.2), 0.0, rng.uniform(-0.5, 0.5)]}
    return Template(aims, turns)


def walk(rng: np.random.Generator) -> Template:
    stride = rng.uniform(0.25, 0.45)
    lead = rng.choice([1, -1])
    aims = {}
    for side, sign in (("left", 1), ("right", -1)):
        front = sign == lead
        aims[f"{side}_hip"] = direction(stride if front else -0.6 * stride, 0.03 * sign)
        aims[f"{side}_knee"] = direction(0.1, 0.0) if front else direction(-0.6, 0.0)
        swing = -0.5 * stride if front else 0.5 * stride
        aims[f"{side}_shoulder"] = direction(swing, 0.12 * sign)
        aims[f"{side}_elbow"] = direction(swing + 0.3, 0.05 * sign)
    return Template(aims, {"spine1": [0.05, 0.0, 0.0]})


@dataclass(frozen=True)
class SitStyle:
    """How a person sits, kept over the knee angles tried for one seat.

    Attributes:
        lean: spine turn, radians; > 0 forward (on the edge), < 0 back.
        cross: ``"left"`` or ``"right"``: that leg crosses over the other;
            ``""``: side by side.
        hands: ``"lap"``, ``"knees"``, ``"thighs"`` (arms down, hands on the
            thighs or armrests) or ``"crossed"`` (arms folded).
    """

    lean: float = 0.0
    cross: str = ""
    hands: str = "lap"


def sit_style(rng: np.random.Generator) -> SitStyle:
    """Upright, leaning back or on the edge; legs crossed one time in three;
    hands in the lap, on the knees, on the thighs or folded."""
    posture = rng.choice(3, p=[0.5, 0.25, 0.25])
    lean = [rng.uniform(-0.15, 0.05), rng.uniform(-0.45, -0.2), rng.uniform(0.1, 0.35)]
    cross = str(rng.choice(["", "left", "right"], p=[0.66, 0.17, 0.17]))
    kinds = ["lap", "knees", "thighs", "crossed"]
    hands = str(rng.choice(kinds, p=[0.4, 0.2, 0.25, 0.15]))
    return SitStyle(float(lean[posture]), cross, hands)


def _sitting_arms(rng: np.random.Generator, hands: str) -> dict[str, np.ndarray]:
    aims = {}
    for side, sign in (("left", 1), ("right", -1)):
        if hands == "knees":
            upper = direction(rng.uniform(0.5, 0.8), sign * 0.1)
            fore = direction(1.0, sign * rng.uniform(-0.05, 0.1), -0.7)
        elif hands == "thighs":
            upper = direction(rng.uniform(-0.05, 0.15), sign * rng.uniform(0.1, 0.25))
            down = rng.uniform(-0.5, -0.2)
            fore = direction(1.0, sign * rng.uniform(0.0, 0.15), down)
        elif hands == "crossed":
            upper = direction(rng.uniform(0.2, 0.4), sign * 0.12)
            fore = direction(0.35, -sign * 1.0, 0.2)
        else:  # lap
            upper = direction(rng.uniform(0.2, 0.5), sign * 0.12)
            fore = direction(1.0, sign * rng.uniform(-0.1, 0.1), -0.9)
        aims[f"{side}_shoulder"], aims[f"{side}_elbow"] = upper, fore
    return aims


def sit(
    rng: np.random.Generator, knee: float = 0.0, style: SitStyle | None = None
) -> Template:
    """Sitting; ``knee`` > 0 swings the shins forward (feet out), < 0 back;
    ``style`` (:func:`sit_style`) sets the lean, legs and hands (upright, side
    by side, hands in the lap by default)."""
    style = style or SitStyle(rng.uniform(-0.15, 0.05))
    aims = _sitting_arms(rng, style.hands)
    for side, sign in (("left", 1), ("right", -1)):
        spread = rng.uniform(0.05, 0.2)
        if side == style.cross:  # thigh over the other one, shin hanging across
            aims[f"{side}_hip"] = direction(1.0, -sign * 0.2, rng.uniform(0.2, 0.35))
            aims[f"{side}_knee"] = direction(knee * 0.5 + 0.15, -sign * 0.25)
            continue
        aims[f"{side}_hip"] = direction(1.0, sign * spread, rng.uniform(-0.05, 0.1))
        aims[f"{side}_knee"] = direction(
            knee + rng.uniform(-0.05, 0.05), sign * spread * 0.3
        )
    turns = {
        "spine1": [0.6 * style.lean, 0.0, 0.0],
        "spine2": [0.4 * style.lean, 0.0, 0.0],
        "head": [rng.uniform(0, 0.2) - 0.3 * style.lean, 0, rng.uniform(-0.3, 0.3)],
    }
    return Template(aims, turns)


def lie(
    rng: np.random.Generator, bend: float = 0.0, hands_on_belly: bool = False
) -> Template:
    """Lying on the back (the placement turns the body); ``bend`` in [0, 1]
    draws the knees up; ``hands_on_belly`` folds the forearms over the belly."""
    aims = {}
    for side, sign in (("left", 1), ("right", -1)):
        aims[f"{side}_hip"] = direction(
            bend + rng.uniform(-0.05, 0.1), sign * rng.uniform(0.0, 0.12)
        )
        aims[f"{side}_knee"] = direction(-0.6 * bend + rng.uniform(0.0, 0.1), 0.0)
        if hands_on_belly:
            aims[f"{side}_shoulder"] = direction(0.25, sign * 0.15)
            aims[f"{side}_elbow"] = direction(0.5, -sign * 0.8, 0.3)
        else:
            aims[f"{side}_shoulder"] = direction(0.0, sign * rng.uniform(0.12, 0.3))
            aims[f"{side}_elbow"] = direction(rng.uniform(-0.05, 0.1), sign * 0.15)
    return Template(aims, {"head": [rng.uniform(-0.2, 0.1), 0, rng.uniform(-0.4, 0.4)]})


def reach(base: Template, side: str, height: float, lean: float = 0.0) -> Template:
    """``base`` with one arm (or both, ``side="both"``) reaching forward and down.

    ``height`` in [-1, 1] raises the reaching arm from pointing down to
    horizontal; ``lean`` bends the spine forward (radians).
    """
    template = Template(dict(base.aims), dict(base.turns))
    for s, sign in (("left", 1), ("right", -1)):
        if side in (s, "both"):
            angle = (0.5 + 0.5 * height) * (np.pi / 2)
            template.aims[f"{s}_shoulder"] = direction(
                np.sin(angle), 0.08 * sign, -np.cos(angle)
            )
            template.aims[f"{s}_elbow"] = direction(
                np.sin(angle) + 0.3, 0.0, -np.cos(angle)
            )
    template.turns["spine1"] = [lean, 0.0, 0.0]
    template.turns["spine2"] = [lean / 2, 0.0, 0.0]
    return template
