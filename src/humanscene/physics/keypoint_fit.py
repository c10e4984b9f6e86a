"""Each person's root fitted to BlazePose's torso keypoints (docs/spec.md §13).

HumanNet's root rotation and position are what it gets most wrong on real
photos (a close portrait comes out small, far and turned). Before anything
reads them, each person BlazePose sees with at least ``min_points`` torso
keypoints (shoulders, hips, and the head as the midpoint of the ears) is
turned about its pelvis and moved so that the points BlazePose marks on it
(its torso joints moved by fixed offsets, ``LANDMARK_OFFSETS``) land on
them when projected: SMPLify's first stage (global orientation and
translation fitted to the torso joints), on the rigid body, by
Levenberg-Marquardt, with priors on the turn and the move. The limbs stay
out: their pose is the network's, and a wrong arm would turn the whole body.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from humanscene.geometry.rotations import axis_angle_to_matrix
from humanscene.geometry.transforms import project

TORSO = {11: 16, 12: 17, 23: 1, 24: 2}
"""BlazePose landmark -> body joint: shoulders and hips."""
EARS = (7, 8)
HEAD_JOINT = 15  # the head joint, between the ears
PELVIS = 0
LEFT_HIP, RIGHT_HIP, SPINE = 1, 2, 9
LANDMARK_OFFSETS = torch.tensor([
    [-0.019, 0.026, 0.006], [0.019, 0.026, 0.006],  # shoulders 11, 12
    [-0.025, 0.027, 0.025], [0.025, 0.027, 0.025],  # hips 23, 24
    [0.0, 0.017, 0.033],  # the ears' midpoint
])  # fmt: skip
"""Where BlazePose puts each landmark of the fit relative to its joint, in
the torso's frame (:func:`torso_frame`: metres towards the left hip, up the
spine, forward), fitted to BlazePose on the training rooms' true bodies
(``benchmarks/landmark_offsets.py``, 173 people of 30 rooms): its
shoulders and hips lie 2.5 cm above the skeleton's joints and 2 cm nearer
the midline, its hips 2.5 cm in front of them, the ears' midpoint 3 cm in
front of the head joint."""
SEATED_OFFSETS = torch.tensor([
    [-0.024, 0.028, 0.007], [0.024, 0.028, 0.007],
    [-0.026, 0.054, 0.044], [0.026, 0.054, 0.044],
    [0.0, 0.017, 0.032],
])  # fmt: skip
"""The same for seated people (the 58 of the 173 whose gluteus touches):
their hips' landmarks lie twice as high over the joints (5.4 cm) and 4.4 cm
in front (``benchmarks/landmark_offsets.py --seated``)."""
MIN_VISIBILITY = 0.5
MIN_DEPTH = 0.05  # metres
DIFFERENCE = 1e-5  # the central differences' step, radians and metres
CONVERGED = 1e-4  # the largest step (radians, metres) that ends the fit: 0.1 mm
DAMPING = 1.0  # the first damping (of the normal matrix's diagonal): cautious steps


@dataclass
class KeypointFitConfig:
    """The fit's priors and iterations."""

    min_points: int = 3
    """Torso keypoints a person needs to be fitted (three fix the six
    degrees of freedom with the priors)."""
    turn: float = 1.0
    """Prior scale of the turn, radians, for a unit of ``prior``."""
    move: float = 1.0
    """Prior scale of the move, metres, for a unit of ``prior``."""
    prior: float = 0.01
    """Weight of the priors against the mean squared image error over the
    box's longer side."""
    iterations: int = 20
    """Levenberg-Marquardt iterations at most (it stops earlier once no
    parameter moves by ``CONVERGED``)."""


@dataclass
class KeypointFit:
    """Per person (P): a rotation (3, 3) about the pelvis and a move (3,),
    both in the camera frame (identity and zero where not fitted), and whether
    it was fitted."""

    rotation: Tensor
    translation: Tensor
    fitted: Tensor

    def apply(self, points: Tensor, pelvis: Tensor) -> Tensor:
        """Points (P, N, 3) of the people moved by the fit about their pelvis
        (P, 3), camera frame."""
        return turned_and_moved(points, pelvis, self.rotation, self.translation)


def turned_and_moved(
    points: Tensor, pelvis: Tensor, rotation: Tensor, translation: Tensor
) -> Tensor:
    """Points (P, N, 3) turned by ``rotation`` (..., P, 3, 3) about ``pelvis``
    (P, 3) and moved by ``translation`` (..., P, 3): (..., P, N, 3)."""
    centred = points - pelvis[:, None]
    moved = centred @ rotation.transpose(-1, -2)
    return moved + (pelvis + translation)[..., None, :]


def torso_frame(joints: Tensor) -> Tensor:
    """(P, 3, 3) each body's torso axes, as columns, from its joints (P, J,
    3): towards the left hip from the right, up from the pelvis to the spine
    (made orthogonal to the first), and forward (their cross product)."""
    unit = torch.nn.functional.normalize
    left = unit(joints[:, LEFT_HIP] - joints[:, RIGHT_HIP], dim=-1)
    up = joints[:, SPINE] - joints[:, PELVIS]
    up = unit(up - (up * left).sum(-1, keepdim=True) * left, dim=-1)
    return torch.stack([left, up, torch.linalg.cross(left, up)], -1)


def landmark_points(joints: Tensor, offsets: Tensor = LANDMARK_OFFSETS) -> Tensor:
    """(P, T, 3) the body points that BlazePose's fit landmarks mark: the
    fit's joints (``TORSO``, then the head) moved by ``offsets`` ((T, 3), or
    (P, T, 3) one set per person) in each body's torso frame."""
    points = joints[:, [*TORSO.values(), HEAD_JOINT]]
    offsets = offsets.to(joints).expand(len(joints), *offsets.shape[-2:])
    return points + torch.einsum("pij,ptj->pti", torso_frame(joints), offsets)


def torso_targets(keypoints: Tensor) -> tuple[Tensor, Tensor]:
    """Per person (P, 33, 3 keypoints) the image targets (P, T, 2) of the
    fit's landmarks (``TORSO``'s, then the ears' midpoint) and whether each
    is seen (P, T)."""
    landmarks = torch.tensor(list(TORSO))
    ears = keypoints[:, list(EARS)]
    targets = torch.cat([keypoints[:, landmarks, :2], ears[..., :2].mean(1, True)], 1)
    visibility = torch.cat(
        [keypoints[:, landmarks, 2], ears[..., 2].amin(1, keepdim=True)], 1
    )
    return targets, visibility >= MIN_VISIBILITY


def _residuals(
    x: Tensor,
    points: Tensor,
    pelvis: Tensor,
    targets: Tensor,
    root_weight: Tensor,
    side: Tensor,
    K: Tensor,
    config: KeypointFitConfig,
) -> Tensor:
    """The fit's residuals (..., P, 2T + 6) for turns and moves ``x`` (..., P,
    6): image errors over the box's side, each scaled by the root of its
    keypoint's share of the seen ones, then the priors; their squares sum to
    the fit's energy."""
    turn, move = x[..., :3], x[..., 3:]
    moved = turned_and_moved(points, pelvis, axis_angle_to_matrix(turn), move)
    moved = torch.cat([moved[..., :2], moved[..., 2:].clamp_min(MIN_DEPTH)], -1)
    error = (project(moved, K) - targets) / side[:, None, None]
    data = (error * root_weight[..., None]).flatten(-2)
    prior = config.prior**0.5 * torch.cat([turn / config.turn, move / config.move], -1)
    return torch.cat([data, prior], -1)


def fit_to_keypoints(
    joints_cam: Tensor,
    keypoints: Tensor,
    boxes: Tensor,
    K: Tensor,
    config: KeypointFitConfig | None = None,
    seated: Tensor | None = None,
) -> KeypointFit:
    """Fit each person's rigid turn and move (see the module docstring).

    Levenberg-Marquardt over the six parameters of each person, all people at
    once (damping per person; Jacobians by central differences, every
    person's 13 evaluations in one batched call with the trial point's,
    which are the next Jacobian's once the step is taken; float64).

    Args:
        joints_cam: (P, J, 3) the bodies' joints, camera frame.
        keypoints: (P, 33, 3) BlazePose's pixels and visibility (all zero for
            a person it did not see).
        boxes: (P, 4) the people's 2D boxes (the image error's scale).
        K: (3, 3) intrinsics.
        seated: (P,) bool, the people taken as seated (``SEATED_OFFSETS``
            for their landmarks), or None for none.
    """
    config = config or KeypointFitConfig()
    count = len(joints_cam)
    targets, seen = torso_targets(keypoints.float())
    fitted = seen.sum(1) >= config.min_points
    rotation = torch.eye(3).expand(count, 3, 3).clone()
    translation = torch.zeros(count, 3)
    if not fitted.any():
        return KeypointFit(rotation, translation, fitted)
    chosen = fitted.nonzero()[:, 0]
    f64 = torch.float64
    offsets = LANDMARK_OFFSETS
    if seated is not None:
        offsets = torch.where(seated[chosen, None, None], SEATED_OFFSETS, offsets)
    weight = seen[chosen].to(f64)
    side = (boxes[chosen, 2:] - boxes[chosen, :2]).amax(-1).to(f64).clamp_min(1.0)
    data = (
        landmark_points(joints_cam[chosen].detach().to(f64), offsets),
        joints_cam[chosen, PELVIS].detach().to(f64),
        targets[chosen].to(f64),
        (weight / weight.sum(1, keepdim=True)).sqrt(),
        side,
        K.to(f64),
        config,
    )
    x = torch.zeros(len(chosen), 6, dtype=f64)
    step = DIFFERENCE * torch.eye(6, dtype=f64)
    probes = torch.cat([torch.zeros(1, 6, dtype=f64), step, -step])[:, None]
    damping = torch.full((len(chosen), 1, 1), DAMPING, dtype=f64)
    residuals = _residuals(x + probes, *data)  # (13, P, R): at x, then probes
    for _ in range(config.iterations):
        jacobian = (residuals[1:7] - residuals[7:]) / (2 * DIFFERENCE)
        jacobian = jacobian.permute(1, 2, 0)  # (P, R, 6)
        normal = jacobian.transpose(1, 2) @ jacobian  # (P, 6, 6)
        gradient = jacobian.transpose(1, 2) @ residuals[0, ..., None]
        damped = normal + damping * torch.diag_embed(normal.diagonal(0, 1, 2) + 1e-12)
        delta = -torch.linalg.solve(damped, gradient)[..., 0]
        trial = x + delta
        # the trial point's residuals and its probes' in one call: they are
        # the next Jacobian's wherever the step is taken (nearly always)
        at_trial = _residuals(trial + probes, *data)
        better = at_trial[0].square().sum(-1) < residuals[0].square().sum(-1)
        x = torch.where(better[:, None], trial, x)
        residuals = torch.where(better[None, :, None], at_trial, residuals)
        damping = torch.where(better[:, None, None], damping / 10, damping * 10)
        damping = damping.clamp(1e-9, 1e9)
        if float(delta.abs().amax()) < CONVERGED:
            break
    rotation[chosen] = axis_angle_to_matrix(x[:, :3]).float()
    translation[chosen] = x[:, 3:].float()
    return KeypointFit(rotation, translation, fitted)
