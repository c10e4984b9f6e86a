"""Each person's root fitted to BlazePose's torso keypoints (docs/spec.md §13).

HumanNet's root rotation and position are what it gets most wrong on real
photos (a close portrait comes out small, far and turned). Before anything
reads them, each person BlazePose sees with at least ``min_points`` torso
keypoints (shoulders, hips, and the head as the midpoint of the ears) is
turned about its pelvis and moved so that its projected torso joints land on
them: SMPLify's first stage (global orientation and translation fitted to the
torso joints), on the rigid body, by L-BFGS, with priors on the turn and the
move. The limbs stay out: their pose is the network's, and a wrong arm would
turn the whole body.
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
MIN_VISIBILITY = 0.5
MIN_DEPTH = 0.05  # metres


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
    iterations: int = 50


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
    """Points (P, N, 3) turned by ``rotation`` (P, 3, 3) about ``pelvis``
    (P, 3) and moved by ``translation`` (P, 3)."""
    centred = points - pelvis[:, None]
    return centred @ rotation.transpose(1, 2) + (pelvis + translation)[:, None]


def torso_targets(keypoints: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """The fit's joints (T,), and per person (P, 33, 3 keypoints) their image
    targets (P, T, 2) and whether each is seen (P, T)."""
    landmarks = torch.tensor(list(TORSO))
    joints = torch.tensor([*TORSO.values(), HEAD_JOINT])
    ears = keypoints[:, list(EARS)]
    targets = torch.cat([keypoints[:, landmarks, :2], ears[..., :2].mean(1, True)], 1)
    visibility = torch.cat(
        [keypoints[:, landmarks, 2], ears[..., 2].amin(1, keepdim=True)], 1
    )
    return joints, targets, visibility >= MIN_VISIBILITY


def fit_to_keypoints(
    joints_cam: Tensor,
    keypoints: Tensor,
    boxes: Tensor,
    K: Tensor,
    config: KeypointFitConfig | None = None,
) -> KeypointFit:
    """Fit each person's rigid turn and move (see the module docstring).

    Args:
        joints_cam: (P, J, 3) the bodies' joints, camera frame.
        keypoints: (P, 33, 3) BlazePose's pixels and visibility (all zero for
            a person it did not see).
        boxes: (P, 4) the people's 2D boxes (the image error's scale).
        K: (3, 3) intrinsics.
    """
    config = config or KeypointFitConfig()
    count = len(joints_cam)
    joints, targets, seen = torso_targets(keypoints.float())
    fitted = seen.sum(1) >= config.min_points
    rotation = torch.eye(3).expand(count, 3, 3).clone()
    translation = torch.zeros(count, 3)
    if not fitted.any():
        return KeypointFit(rotation, translation, fitted)
    chosen = fitted.nonzero()[:, 0]
    points = joints_cam[chosen][:, joints].float().detach()
    pelvis = joints_cam[chosen, PELVIS].float().detach()
    targets, weight = targets[chosen], seen[chosen].float()
    side = (boxes[chosen, 2:] - boxes[chosen, :2]).amax(-1).float().clamp_min(1.0)
    K = K.float()
    turn = torch.zeros(len(chosen), 3, requires_grad=True)
    move = torch.zeros(len(chosen), 3, requires_grad=True)

    def energy() -> Tensor:
        moved = turned_and_moved(points, pelvis, axis_angle_to_matrix(turn), move)
        moved = torch.cat([moved[..., :2], moved[..., 2:].clamp_min(MIN_DEPTH)], -1)
        error = (project(moved, K) - targets).norm(dim=-1) / side[:, None]
        data = (weight * error.square()).sum(1) / weight.sum(1)
        prior = (turn / config.turn).square().sum(1) + (
            move / config.move
        ).square().sum(1)
        return (data + config.prior * prior).sum()

    optimiser = torch.optim.LBFGS(
        [turn, move], lr=1.0, max_iter=config.iterations,
        line_search_fn="strong_wolfe",
    )  # fmt: skip

    def closure() -> Tensor:
        optimiser.zero_grad(set_to_none=True)
        total = energy()
        total.backward()
        return total

    with torch.enable_grad():
        optimiser.step(closure)
    rotation[chosen] = axis_angle_to_matrix(turn.detach())
    translation[chosen] = move.detach()
    return KeypointFit(rotation, translation, fitted)
