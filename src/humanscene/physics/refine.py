"""A fast joint refinement of a reconstructed frame (docs/spec.md §13).

A few Adam steps (5), all people and objects at once, over each person's
root position and each object's centre, yaw and size (log scale), minimising

- body vertices inside the furniture's parts or below the floor,
- contact gaps: each contact segment's nearest vertex pulled onto the nearest
  surface by a robust (Geman-McClure) term, so only segments already near a
  surface move to it (PROX's contact term, per segment); the segments the
  contact head predicts touching are pulled onto it however far (POSA's
  contact term on predicted contact),
- whole boxes interpenetrating (and, if weighted, objects' parts inside
  one another's), and objects' bottoms off the floor,
- disagreement with the image: each person's projected joints against where
  the network put them, each object's projected box against its 2D box,
- the distance from the networks' output.

Before the steps, each person rises to the height of least cost among a few
candidates (the lift: a body sunk deep into a bed comes out of it); after
them, the boxes still interpenetrating are pushed apart sideways (the
separation: the steps move a box a few centimetres), and each person
moves straight down or up until one of its supporting segments predicted
touching (soles, seat, back) is just inside its surface, the one that
leaves the fewest vertices inside anything (the snap: strict contact with
few vertices in). The bodies move rigidly by default (their pose and shape
are kept), so no body-model call is needed per step; with
``RefineConfig.articulated`` joints they also turn at those joints, the
sampled vertices following by the body's skinning weights
(:mod:`humanscene.physics.articulation`), and with ``RefineConfig.reshape``
their shape changes, the vertices following its derivatives; the body model
then poses the result once, for the snap (off by default: docs/results.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from humanscene.constants import CONTACT_SEGMENTS
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.rotations import rotation_z
from humanscene.geometry.sdf import box_signed_distance
from humanscene.geometry.transforms import (
    invert_rigid,
    project,
    project_world,
    projection_matrix,
    transform_points,
)
from humanscene.physics import rigid_energy
from humanscene.physics.articulation import (
    Articulation,
    articulate,
    small_turns,
)
from humanscene.physics.terms import (
    PartLayout,
    boxes_overlap,
    objects_overlap,
    off_floor,
    other_objects,
    penetration,
    raised_distances,
    robust_gap,
    sample_vertices,
    scene_drop,
    segment_rows,
    separating_moves,
)


@dataclass
class RefineConfig:
    """Steps, step size and the weights of the terms (docs/spec.md §13)."""

    keypoint_fit: bool = True
    """First turn and move each person onto BlazePose's torso keypoints
    (:mod:`humanscene.physics.keypoint_fit`), where it sees them."""
    steps: int = 5
    """Adam steps."""
    lr: float = 0.03
    """Adam step size (metres, radians and log-size units alike), falling
    linearly to a tenth over the steps."""
    lift: bool = True
    """First move each person straight up or down to the height of least
    cost among ``LIFTS`` (a body sunk deep into a bed rises out of it)."""
    lift_floor: bool = False
    """Whether the lift weighs the floor's penetration too (else the
    furniture's alone: a body whose feet sink into a floor the camera's
    estimate put too high stays where the image has it)."""
    snap: bool = True
    """Last move each person straight up or down until one of its
    supporting segments (soles, gluteus, back, thighs) that the contact head
    predicts touching is ``snap_depth`` into its surface."""
    snap_depth: float = 0.001
    snap_reach: float = 0.1
    """... where that is at most this far, metres."""
    snap_least_inside: bool = True
    """Snap onto the supporting segment whose contact leaves the fewest of
    the body's vertices inside the furniture or the floor (else the one
    nearest its surface)."""
    body_vertices: int = 250
    """Spread body vertices in the penetration term (plus contact vertices)."""
    contact_sigma: float = 0.05
    """Reach of the robust contact term, metres."""
    contact_depth: float = 0.001
    """How far into a surface contact goes, free of the penetration term."""
    penetration: float = 3000.0
    contact: float = 3.0
    """Weight of the robust contact term (segments not predicted touching)."""
    touch: float = 100.0
    """Weight per metre of the gap of the segments predicted touching (the
    contact head's), pulled onto the nearest surface however far."""
    overlap: float = 0.0
    """Weight of the objects' parts inside one another's (off: with
    ``box_overlap`` on, it changed no score on the test rooms and cost a
    tenth of the refinement's time; docs/results.md)."""
    box_overlap: float = 5000.0
    """Weight of the whole boxes' interpenetration (their separating-axis
    depth plus ``box_margin``, squared): what the overlapping-pairs metric
    counts, where the part term allows a chair under a table's top."""
    box_margin: float = 0.005
    separate: int = 3
    """After the steps, at most this many passes that push apart the boxes
    still interpenetrating, horizontally, ``box_margin`` beyond touching
    (:func:`~humanscene.physics.terms.separating_moves`): the steps' small
    moves leave deep overlaps; 0 for none."""
    floor: float = 1000.0
    person_image: float = 10000.0
    object_image: float = 10.0
    person_move: float = 0.15
    """Prior scales: metres a person's root, an object's centre moves, radians
    an object turns, log-size it grows, for a unit of cost."""
    object_move: float = 0.15
    object_turn: float = 0.2
    object_grow: float = 0.1
    articulated: tuple[str, ...] = ()
    """The joints each person turns at (:mod:`humanscene.physics.articulation`;
    e.g. its ``ARTICULATED``: hips, knees, shoulders, elbows); empty (the
    default): the bodies move rigidly. Turning them added 0.0005
    non-collision and 0.005 contact on the test rooms for 0.4 mm of
    PA-MPJPE and a ninth more time per frame (docs/results.md)."""
    person_bend: float = 0.2
    """Prior scale: radians a joint turns for a unit of cost."""
    bend_lr: float = 2e-5
    """The joints' gradient step, radians per unit of gradient: plain
    gradient descent, not Adam, which moves every variable by about its
    step size whatever its gradient (every joint turned a little, the
    seated people's non-collision worse; docs/results.md)."""
    bend_step: float = 0.03
    """... each rotation-vector component moving at most this far a step."""
    reshape: bool = False
    """Whether the people's shape parameters move too (the caller gives how
    the body changes with them, :mod:`humanscene.body.derivatives`)."""
    person_reshape: float = 0.1
    """Prior scale: shape units a person's shape moves for a unit of cost."""
    reshape_lr: float = 0.01
    """The shapes' Adam step size, shape units."""
    closed_form: bool = True
    """Whether the steps of rigid bodies (no joints turned, no shape changed,
    ``overlap`` 0) take the energy's gradient in closed form
    (:mod:`humanscene.physics.rigid_energy`, numpy) rather than by autograd:
    the same steps to rounding, in a fraction of the time."""


def refine_config(refine: bool | RefineConfig) -> RefineConfig | None:
    """The refinement's settings from ``True`` (the defaults), ``False``
    (none) or settings."""
    if isinstance(refine, RefineConfig):
        return refine
    return RefineConfig() if refine else None


@dataclass
class Refined:
    """What the refinement changed and what it reached.

    Attributes:
        translation: (P, 3) world offsets of the people.
        objects: the refined object boxes (M,).
        energy: the terms before and after, by name.
        turns: (P, n, 3) world-frame rotation vectors of the articulation's
            joints (:func:`~humanscene.physics.articulation.turned_pose`
            gives the pose), or None where no joint turned.
        reshape: (P, S) the change of the people's shape parameters, or None.
    """

    translation: Tensor
    objects: Box3D
    energy: dict[str, tuple[float, float]]
    turns: Tensor | None = None
    reshape: Tensor | None = None


def _parts_near(parts: Box3D, body: Tensor, reach: float = 0.5) -> Tensor:
    """(K,) bool: the parts within ``reach`` of the bodies' bounding box (the
    only ones a body can touch within the refinement's moves)."""
    if body.numel() == 0:
        return torch.zeros(len(parts), dtype=torch.bool)
    low = body.reshape(-1, 3).amin(0) - reach
    high = body.reshape(-1, 3).amax(0) + reach
    corners = parts.corners()  # (K, 8, 3)
    return ((corners.amax(1) >= low) & (corners.amin(1) <= high)).all(-1)


LIFTS = torch.linspace(0.0, 0.4, 21)  # metres: the lift's candidate rises


def _lifted(
    body: Tensor,
    joints: Tensor,
    rows: Tensor | None,
    touch: Tensor | None,
    parts: Box3D | None,
    view: Tensor,
    K: Tensor,
    scale: Tensor,
    config: RefineConfig,
) -> Tensor:
    """(P, 3): each person's vertical move, among ``LIFTS``, of least
    penetration, contact and image cost (the steps' person terms, objects
    where they are): a body sunk deep into a bed rises out of it before the
    steps, which move a few centimetres each."""
    lifts = LIFTS.to(body)
    distance, to_parts = raised_distances(body, lifts, parts)  # (G, P, N)
    cost = torch.zeros(distance.shape[:2])  # (G, P)
    if to_parts is not None:
        if config.lift_floor:
            to_parts = torch.minimum(distance, to_parts)
        cost = config.penetration * penetration(to_parts, config.contact_depth)
        distance = torch.minimum(distance, to_parts)
    elif config.lift_floor:
        cost = config.penetration * penetration(distance, config.contact_depth)
    if rows is not None:
        gap = distance[:, :, rows].amin(-1) + config.contact_depth  # (G, P, 7)
        robust = robust_gap(gap, config.contact_sigma)
        if touch is not None:
            robust = robust * ~touch
            cost = cost + config.touch * (gap.abs() * touch).sum(-1)
        cost = cost + config.contact * robust.sum(-1)
    up = lifts[:, None, None, None] * torch.tensor([0.0, 0, 1])
    uv = project(transform_points(view, joints[None] + up), K)  # (G, P, J, 2)
    drift = (uv - uv[lifts.abs().argmin()]) / scale[None, :, None, None]
    cost = cost + config.person_image * drift.square().mean((-1, -2))
    cost = cost + (lifts[:, None] / config.person_move).square()
    best = lifts[cost.argmin(0)]
    return torch.stack([torch.zeros_like(best), torch.zeros_like(best), best], -1)


SUPPORTS = [i for i, name in enumerate(CONTACT_SEGMENTS) if "Hand" not in name]


def _snapped(
    body: Tensor,
    rows: Tensor,
    touch: Tensor,
    parts: Box3D | None,
    config: RefineConfig,
) -> Tensor:
    """(P, 3) vertical moves that put, of each person's supporting segments
    (soles, gluteus, back, thighs: not the hands) that the contact head
    predicts touching, one ``snap_depth`` into the surface below it
    (:func:`~humanscene.physics.terms.scene_drop`): among those within
    ``snap_reach``, the one whose contact leaves the fewest of the
    body's vertices inside anything (``snap_least_inside``; else the
    nearest); 0 for a person with none."""
    rows = rows[SUPPORTS]  # (G, S)
    drop = scene_drop(body[:, rows.reshape(-1)], parts)  # (P, G * S): straight down
    gap = drop.view(len(body), *rows.shape).amin(-1) + config.snap_depth
    usable = touch[:, SUPPORTS] & (gap.abs() <= config.snap_reach)  # (P, G)
    if config.snap_least_inside:
        inside = _inside_counts(body, -gap, parts)  # (P, G)
        cost = inside + gap.abs() / (2 * config.snap_reach)  # ties: the nearest
    else:
        cost = gap.abs()
    cost = torch.where(usable, cost, torch.full_like(cost, float("inf")))
    chosen = cost.argmin(1, keepdim=True)
    down = torch.where(
        usable.gather(1, chosen)[:, 0], -gap.gather(1, chosen)[:, 0], 0.0
    )
    return torch.stack([torch.zeros_like(down), torch.zeros_like(down), down], -1)


def _inside_counts(body: Tensor, rises: Tensor, parts: Box3D | None) -> Tensor:
    """(P, G): how many of each person's points (P, N, 3) are inside the
    parts or below the floor once raised by each of its ``rises`` (P, G)."""
    count, candidates = rises.shape
    flat = rises.reshape(-1)  # every person's points at every rise
    height, to_parts = raised_distances(body, flat, parts)  # (P * G, P, N)
    if to_parts is not None:
        height = torch.minimum(height, to_parts)
    own = torch.arange(count).repeat_interleave(candidates)
    inside = (height[torch.arange(len(flat)), own] < 0).sum(-1)  # (P * G,)
    return inside.view(count, candidates).to(rises)


def _array(tensor: Tensor) -> np.ndarray:
    """A tensor as a float64 array (the closed-form gradient's precision)."""
    return tensor.detach().double().numpy()


def _image_box(uv: Tensor, limit: Tensor) -> Tensor:
    """(M, 4) the 2D boxes of projected corners (M, 8, 2), clipped to the
    image (``limit``: its width and height)."""
    box = torch.cat([uv.amin(dim=-2), uv.amax(dim=-2)], -1)
    return box.clamp(min=0).minimum(limit)


class _Adam:
    """Adam (``torch.optim.Adam``'s update, default betas and epsilon) over a
    few small tensors, each with its step size, by ``torch._foreach`` calls:
    ``torch.optim``'s bookkeeping per step (its ``fused`` kernel included)
    took a twelfth of the refinement. A tensor without a gradient is left."""

    def __init__(self, params: list[Tensor], rates: list[float]) -> None:
        self.params, self.rates, self.steps = params, rates, 0
        self.mean = [torch.zeros_like(p) for p in params]
        self.square = [torch.zeros_like(p) for p in params]

    @torch.no_grad()
    def step(self, scale: float = 1.0) -> None:
        """One update with the step sizes times ``scale``; gradients cleared."""
        (beta1, beta2), eps = (0.9, 0.999), 1e-8
        self.steps += 1
        live = [i for i, p in enumerate(self.params) if p.grad is not None]
        params = [self.params[i] for i in live]
        grads = [p.grad for p in params]
        mean, square = [self.mean[i] for i in live], [self.square[i] for i in live]
        torch._foreach_lerp_(mean, grads, 1 - beta1)
        torch._foreach_mul_(square, beta2)
        torch._foreach_addcmul_(square, grads, grads, 1 - beta2)
        first, second = 1 - beta1**self.steps, 1 - beta2**self.steps
        denominator = torch._foreach_sqrt(square)
        torch._foreach_div_(denominator, second**0.5)
        torch._foreach_add_(denominator, eps)
        sizes = [-self.rates[i] * scale / first for i in live]
        torch._foreach_addcdiv_(params, mean, denominator, sizes)
        for p in params:
            p.grad = None


def refine_scene(
    vertices: Tensor,
    joints: Tensor,
    person_boxes: Tensor,
    segments: dict[str, Tensor],
    objects: Box3D,
    layout: PartLayout,
    object_boxes: Tensor,
    K: Tensor,
    world_from_camera: Tensor,
    size: tuple[int, int],
    config: RefineConfig | None = None,
    touching: Tensor | None = None,
    articulation: Articulation | None = None,
    shape_change: tuple[Tensor, Tensor] | None = None,
    posed_body: Callable[[Tensor | None, Tensor | None], Tensor] | None = None,
) -> Refined:
    """Refine people (P) and objects (M) of one frame together.

    Args:
        vertices: (P, V, 3) bodies, world frame. joints: (P, J, 3).
        person_boxes: (P, 4) their 2D boxes (to scale the image term).
        segments: the body model's contact segments (vertex indices), or None
            for none known (SMPL-X without PROX's files): no contact term.
        objects: (M,) gravity-aligned world boxes; layout: their parts.
        object_boxes: (M, 4) their 2D boxes.
        K: (3, 3). world_from_camera: (4, 4). size: (width, height).
        touching: (P, 7) bool, the segments (``CONTACT_SEGMENTS``) predicted
            to touch something (the contact head), or None: the robust term
            for every segment.
        articulation: the body model's joints to turn (``config.articulated``
            of it), or None: the bodies move rigidly.
        shape_change: how the vertices (P, V, 3, S) and joints (P, J, 3, S)
            change per unit of each shape parameter, where
            ``config.reshape``; else None: the shapes are kept.
        posed_body: the bodies' world vertices (P, V, 3), before the
            people's moves, for the turns and the shape change (the body
            model): where given, called once after the steps where either
            changed, and the snap reads them, not their linear approximation.
    """
    config = config or RefineConfig()
    width, height = size
    count, objects_count = len(vertices), len(objects)
    sampled = sample_vertices(config.body_vertices, vertices.shape[1], segments)
    body = vertices[:, sampled].float().detach()
    rows = segment_rows(sampled, segments) if segments else None
    touch = None if touching is None or rows is None else touching.bool()
    joints = joints.float().detach()
    K, pose = K.float(), world_from_camera.float()
    view = invert_rigid(pose)  # camera from world, once
    projection = projection_matrix(K, view)
    uv0 = project_world(joints, projection)
    limit = torch.tensor([width, height] * 2, dtype=torch.float32)
    person_scale = (person_boxes[:, 2:] - person_boxes[:, :2]).amax(-1).float()
    # the image term's weight per joint coordinate: a mean over them, in box sides
    image_weight = config.person_image / (2 * joints.shape[1] * person_scale.square())
    image_weight = image_weight[:, None, None]
    center0, size0 = objects.center.float().detach(), objects.size.float().detach()
    yaw0 = objects.yaw.float().detach()
    diagonal = float((width**2 + height**2) ** 0.5)
    in_front = (
        (transform_points(view, objects.corners().float())[..., 2] > 0.05).all(-1)
        if objects_count
        else torch.zeros(0, dtype=torch.bool)
    ).float()

    box_target = object_boxes.float() / diagonal
    if touch is not None:  # as floats, converted once
        touched, untouched = touch.float(), (~touch).float()
    layout = PartLayout(layout.owner, layout.center.float(), layout.size.float())
    other = other_objects(layout.owner).float() if config.overlap else None
    initial_parts = layout.boxes(objects.to(torch.float32))
    near = _parts_near(initial_parts, body)
    near_count = int(near.sum())
    near_layout = PartLayout(layout.owner[near], layout.center[near], layout.size[near])
    move = torch.zeros(count, 3)
    if config.lift and count:
        move = _lifted(
            body, joints, rows, touch, initial_parts[near] if near_count else None,
            view, K, person_scale, config,
        )  # fmt: skip
    move.requires_grad_(True)
    shift = torch.zeros(objects_count, 3, requires_grad=True)
    turn = torch.zeros(objects_count, requires_grad=True)
    grow = torch.zeros(objects_count, 3, requires_grad=True)
    bend = reshape = None
    if articulation is not None and count and len(articulation.joints):
        weights, levels = articulation.weights[sampled].float(), articulation.levels
        bend = torch.zeros(count, len(articulation.joints), 3, requires_grad=True)
    if shape_change is not None and config.reshape and count:
        shape_points = shape_change[0][:, sampled].float()  # (P, N, 3, S)
        shape_joints = shape_change[1].float()
        reshape = torch.zeros(count, shape_points.shape[-1], requires_grad=True)

    def current() -> Box3D:  # the objects where the variables put them
        return Box3D(center0 + shift, size0 * grow.exp(), rotation_z(yaw0 + turn))

    def posed() -> tuple[Tensor, Tensor]:  # the people's points and joints
        points, skeleton = body, joints
        if reshape is not None:
            points = points + torch.einsum("pnds,ps->pnd", shape_points, reshape)
            skeleton = skeleton + torch.einsum("pjds,ps->pjd", shape_joints, reshape)
        if bend is not None:
            centres = skeleton[:, articulation.joints]
            turns = small_turns(bend)
            points = articulate(points, weights, centres, turns, levels)
            skeleton = articulate(
                skeleton, articulation.follows, centres, turns, levels
            )
        return points + move[:, None], skeleton + move[:, None]

    def terms() -> dict[str, Tensor]:
        boxes = current()
        out = {}
        if count:
            points, skeleton = posed()  # (P, N, 3), (P, J, 3)
            distance = points[..., 2]  # height over the floor, (P, N)
            depth = penetration(distance, config.contact_depth).sum()
            if near_count:
                near_parts = near_layout.boxes(boxes)
                to_parts = box_signed_distance(points.reshape(-1, 3), near_parts)
                depth = depth + penetration(to_parts, config.contact_depth).sum()
                if rows is not None:
                    nearest = to_parts.view(count, -1, near_count).amin(-1)
                    distance = torch.minimum(distance, nearest)
            drift = project_world(skeleton, projection) - uv0
            out["penetration"] = config.penetration * depth
            if rows is not None:  # each segment's nearest point, (P, 7)
                gap = distance[:, rows].amin(-1) + config.contact_depth
                robust = robust_gap(gap, config.contact_sigma)
                if touch is not None:
                    robust = robust * untouched
                    out["touch"] = config.touch * (gap.abs() * touched).sum()
                out["contact"] = config.contact * robust.sum()
            out["person_image"] = (drift.square() * image_weight).sum()
            out["person_move"] = (move / config.person_move).square().sum()
            if bend is not None:
                out["person_bend"] = (bend / config.person_bend).square().sum()
            if reshape is not None:
                out["person_reshape"] = (reshape / config.person_reshape).square().sum()
        if objects_count:
            box2d = _image_box(project_world(boxes.corners(), projection), limit)
            error = torch.nn.functional.smooth_l1_loss(
                box2d / diagonal, box_target, reduction="none", beta=0.01
            ).sum(-1)
            if config.overlap:
                parts = layout.boxes(boxes)
                out["overlap"] = config.overlap * objects_overlap(parts, other)
            if config.box_overlap:
                out["box_overlap"] = config.box_overlap * boxes_overlap(
                    boxes, config.box_margin
                )
            out["floor"] = config.floor * off_floor(boxes)
            out["object_image"] = config.object_image * (error * in_front).sum()
            out["object_move"] = (
                (shift / config.object_move).square().sum()
                + (turn / config.object_turn).square().sum()
                + (grow / config.object_grow).square().sum()
            )
        return out

    variables, rates = [move, shift, turn, grow], [config.lr] * 4
    if reshape is not None:
        variables.append(reshape)
        rates.append(config.reshape_lr)
    if not count and not objects_count:
        return Refined(move.detach(), objects, {})
    before = problem = None
    rigid = bend is None and reshape is None and not config.overlap
    if rigid and config.closed_form and config.steps:  # the gradient by hand
        problem = rigid_energy.RigidProblem(
            body=_array(body), joints=_array(joints),
            rows=None if rows is None else rows.numpy(),
            touched=None if touch is None else _array(touch),
            owner=near_layout.owner.numpy(), part_center=_array(near_layout.center),
            part_size=_array(near_layout.size), projection=_array(projection),
            image_weight=_array(image_weight).reshape(-1),
            center0=_array(center0), size0=_array(size0), yaw0=_array(yaw0),
            box_target=_array(box_target), diagonal=diagonal, limit=_array(limit),
            in_front=_array(in_front), weights=vars(config),
        )  # fmt: skip
        arrays = [_array(v) for v in variables]
        before = rigid_energy.adam_steps(problem, arrays, config.steps, config.lr)
        with torch.no_grad():
            for value, array in zip(variables, arrays, strict=True):
                value.copy_(torch.from_numpy(array))
    else:
        optimiser = _Adam(variables, rates)
        with torch.enable_grad():
            for step in range(config.steps):
                values = terms()
                if before is None:  # the terms where the networks put everything
                    before = {k: float(v.detach()) for k, v in values.items()}
                torch.stack(list(values.values())).sum().backward()
                optimiser.step(1 - 0.9 * step / config.steps)  # fine last steps
                if bend is not None:  # plain gradient steps, each at most bend_step
                    with torch.no_grad():
                        descent = config.bend_lr * bend.grad
                        bend -= descent.clamp(-config.bend_step, config.bend_step)
                    bend.grad = None
    if before is None:  # no steps
        with torch.no_grad():
            before = {k: float(v) for k, v in terms().items()}
    with torch.no_grad():
        refined = current()
        for _ in range(config.separate if objects_count > 1 else 0):
            moves = separating_moves(refined, config.box_margin)
            if not moves.any():
                break
            shift += moves
            refined = current()
    turns = None if bend is None else bend.detach()
    shaped = None if reshape is None else reshape.detach()
    exact = None  # the turned or reshaped bodies' sampled points, exactly
    if posed_body is not None and (bend is not None or reshape is not None):
        with torch.no_grad():
            exact = posed_body(turns, shaped)[:, sampled].float()
    if config.snap and touch is not None and count:
        with torch.no_grad():
            points = posed()[0] if exact is None else exact + move[:, None]
            parts = None
            if objects_count:  # those within its reach alone can be met
                parts = layout.boxes(refined)
                parts = parts[_parts_near(parts, points, 2 * config.snap_reach)]
            move += _snapped(points, rows, touch, parts, config)
    if problem is not None:  # the same terms, without torch's dispatch
        arrays = [_array(v) for v in variables]
        after = rigid_energy.energy(problem, *arrays, gradient=False)[0]
    else:
        with torch.no_grad():
            after = {k: float(v) for k, v in terms().items()}
    energy = {k: (round(before[k], 5), round(after[k], 5)) for k in before}
    return Refined(move.detach(), refined, energy, turns, shaped)
