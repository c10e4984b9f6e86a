"""The joint refinement's energy for rigid bodies, with its gradient in closed
form (numpy, float64).

:func:`~humanscene.physics.refine.refine_scene`'s Adam steps move each
person's root and each object's centre, yaw and log-size. With the bodies
rigid (the default: no joints turned, no shape changed) and the objects'
parts kept out of one another's only as whole boxes (``overlap`` 0), every
term is a closed-form function of those variables, and so is its
derivative: the same terms as the refinement's torch code (penetration of
the floor and the parts near the people, the contact gaps, both image
terms, the boxes' interpenetration, the floor under the objects and the
priors), differentiated by hand. Autograd took two thirds of a step in
bookkeeping for arrays of a few hundred points (a few microseconds an
operator); numpy's operators cost a fraction of that. Ties (a minimum
shared by equal values) split the gradient evenly, as torch does.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from humanscene.geometry.boxes import CORNER_SIGNS

SIGNS = CORNER_SIGNS.numpy()  # (8, 3)


@dataclass
class RigidProblem:
    """What the energy reads besides the variables (see ``refine_scene``).

    Attributes:
        body: (P, N, 3) the people's sampled points; joints: (P, J, 3).
        rows: (7, S) each contact segment's rows of ``body``'s points, or None.
        touched: (P, 7) 1 where the segment is predicted touching, or None.
        owner, part_center, part_size: the parts near the people: their
            object (K,), centre and size over its size (K, 3).
        projection: (3, 4) ``K [R | t]``.
        image_weight: (P,) the person image term's weight per coordinate.
        center0, size0: (M, 3); yaw0: (M,) the objects as the networks gave.
        box_target: (M, 4) their 2D boxes over ``diagonal``; limit: (4,)
            the image's width and height, twice. in_front: (M,) 0 or 1.
        weights: the config's weights and scales (``RefineConfig`` fields).
    """

    body: np.ndarray
    joints: np.ndarray
    rows: np.ndarray | None
    touched: np.ndarray | None
    owner: np.ndarray
    part_center: np.ndarray
    part_size: np.ndarray
    projection: np.ndarray
    image_weight: np.ndarray
    center0: np.ndarray
    size0: np.ndarray
    yaw0: np.ndarray
    box_target: np.ndarray
    diagonal: float
    limit: np.ndarray
    in_front: np.ndarray
    weights: dict

    def __post_init__(self) -> None:
        # the joints' pixels before any move, in this precision: the image
        # term's gradient is exactly 0 where they have not moved
        self.uv0 = _projected(self.joints, self.projection)[0]


def _min_weights(values: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """The minimum along ``axis`` and the share of its gradient each entry
    takes (torch's ``amin``: split evenly among equal minima)."""
    low = values.min(axis=axis, keepdims=True)
    share = (values == low).astype(np.float64)
    share /= share.sum(axis=axis, keepdims=True)
    return np.squeeze(low, axis), share


def _minimum_weights(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``minimum(a, b)`` and a's share of its gradient (half on a tie)."""
    return np.minimum(a, b), np.where(a < b, 1.0, np.where(a == b, 0.5, 0.0))


def _projected(points: np.ndarray, projection: np.ndarray):
    """Pixels (..., 2) of world points (..., 3) and a function taking their
    gradient (..., 2) to the points' (..., 3)."""
    homogeneous = points @ projection[:, :3].T + projection[:, 3]
    depth = np.maximum(homogeneous[..., 2:], 1e-6)
    uv = homogeneous[..., :2] / depth
    live = homogeneous[..., 2:] >= 1e-6

    def back(grad: np.ndarray) -> np.ndarray:
        along = grad / depth
        toward = -(grad * uv).sum(-1, keepdims=True) / depth * live
        return along @ projection[:2, :3] + toward * projection[2, :3]

    return uv, back


def energy(problem: RigidProblem, move, shift, turn, grow, gradient: bool = True):
    """The terms (name -> value) at the variables (people's moves (P, 3),
    objects' shifts (M, 3), turns (M,) and log growths (M, 3)) and, with
    ``gradient``, the total's gradient in each (the same shapes)."""
    w = problem.weights
    out: dict[str, float] = {}
    g_move, g_shift = np.zeros_like(move), np.zeros_like(shift)
    g_turn, g_grow = np.zeros_like(turn), np.zeros_like(grow)
    yaw = problem.yaw0 + turn
    size = problem.size0 * np.exp(grow)
    center = problem.center0 + shift
    g_center, g_size = np.zeros_like(center), np.zeros_like(size)
    g_yaw = np.zeros_like(turn)
    if len(move):
        _people(problem, move, yaw, size, center, out, gradient,
                g_move, g_center, g_size, g_yaw)  # fmt: skip
    if len(shift):
        _objects(problem, yaw, size, center, out, gradient,
                 g_center, g_size, g_yaw)  # fmt: skip
        out["object_move"] = float(
            np.square(shift / w["object_move"]).sum()
            + np.square(turn / w["object_turn"]).sum()
            + np.square(grow / w["object_grow"]).sum()
        )
        g_shift = g_center + 2 * shift / w["object_move"] ** 2
        g_turn = g_yaw + 2 * turn / w["object_turn"] ** 2
        g_grow = g_size * size + 2 * grow / w["object_grow"] ** 2
    return out, (g_move, g_shift, g_turn, g_grow) if gradient else None


def _people(problem, move, yaw, size, center, out, gradient,
            g_move, g_center, g_size, g_yaw) -> None:  # fmt: skip
    w = problem.weights
    count, samples = problem.body.shape[:2]
    points = problem.body + move[:, None]
    height = points[..., 2]  # (P, N)
    sink = np.maximum(-(height + w["contact_depth"]), 0)
    depth = np.square(sink).sum()
    g_height = -2 * w["penetration"] * sink  # of the energy, per point height
    parts = len(problem.owner)
    distance = height
    if parts:
        sdf = _PartDistances(points.reshape(-1, 3), problem, yaw, size, center)
        inside = np.maximum(-(sdf.values + w["contact_depth"]), 0)  # (P * N, K)
        depth += np.square(inside).sum()
        g_sdf = -2 * w["penetration"] * inside
        if problem.rows is not None:
            nearest, near_share = _min_weights(
                sdf.values.reshape(count, samples, parts), -1
            )
            distance, floor_share = _minimum_weights(height, nearest)
    out["penetration"] = float(w["penetration"] * depth)
    if problem.rows is not None:
        rows = problem.rows
        gathered = distance[:, rows]  # (P, 7, S)
        low, row_share = _min_weights(gathered, -1)
        gap = low + w["contact_depth"]  # (P, 7)
        square = np.square(gap)
        robust = square / (square + w["contact_sigma"] ** 2)
        g_gap = np.zeros_like(gap)
        if problem.touched is not None:
            touched = problem.touched
            out["touch"] = float(w["touch"] * (np.abs(gap) * touched).sum())
            g_gap += w["touch"] * np.sign(gap) * touched
            robust = robust * (1 - touched)
            g_robust = w["contact"] * (1 - touched)
        else:
            g_robust = w["contact"]
        out["contact"] = float(w["contact"] * robust.sum())
        sigma2 = w["contact_sigma"] ** 2
        g_gap += g_robust * 2 * gap * sigma2 / np.square(square + sigma2)
        g_distance = np.zeros_like(distance)
        flat = (np.arange(count)[:, None, None] * samples + rows[None]).reshape(-1)
        np.add.at(
            g_distance.reshape(-1), flat, (g_gap[..., None] * row_share).reshape(-1)
        )
        if parts:
            g_height += g_distance * floor_share
            g_nearest = g_distance * (1 - floor_share)
            g_sdf += (g_nearest[..., None] * near_share).reshape(-1, parts)
        else:
            g_height += g_distance
    skeleton = problem.joints + move[:, None]
    uv, back = _projected(skeleton, problem.projection)
    drift = uv - problem.uv0
    weight = problem.image_weight[:, None, None]
    out["person_image"] = float((np.square(drift) * weight).sum())
    out["person_move"] = float(np.square(move / w["person_move"]).sum())
    if not gradient:
        return
    g_move += back(2 * drift * weight).sum(1)
    g_move[:, 2] += g_height.sum(1)
    g_move += 2 * move / w["person_move"] ** 2
    if parts:
        g_points = sdf.backward(g_sdf, g_center, g_size, g_yaw)
        g_move += g_points.reshape(count, samples, 3).sum(1)


class _PartDistances:
    """Signed distances (P * N, K) of points to the parts near them, the
    parts placed by their objects (centre, size, yaw: a turn about z), and
    their backward; by coordinate (arrays (P * N, K) each: numpy reduces a
    last axis of 3 slowly)."""

    def __init__(self, points, problem, yaw, size, center) -> None:
        owner = self.owner = problem.owner
        self.layout_center, self.layout_size = problem.part_center, problem.part_size
        self.cos, self.sin = np.cos(yaw[owner]), np.sin(yaw[owner])  # (K,)
        local = self.local = problem.part_center * size[owner]  # (K, 3)
        part_center = center[owner] + _turned(local, self.cos, self.sin)
        half = problem.part_size * size[owner] / 2
        dx = points[:, 0, None] - part_center[:, 0]  # (N, K)
        dy = points[:, 1, None] - part_center[:, 1]
        self.q = [
            dx * self.cos + dy * self.sin,
            dy * self.cos - dx * self.sin,
            points[:, 2, None] - part_center[:, 2],
        ]  # in the part's frame
        excess = [np.abs(q) - half[:, i] for i, q in enumerate(self.q)]
        self.positive = [np.maximum(e, 0) for e in excess]
        px, py, pz = self.positive
        self.outside = np.sqrt(px * px + py * py + pz * pz)
        self.deepest = np.maximum(np.maximum(excess[0], excess[1]), excess[2])
        ties = [e == self.deepest for e in excess]  # amax's gradient: split
        count = ties[0].astype(np.float64) + ties[1] + ties[2]
        self.deepest_share = [t / count for t in ties]
        self.values = self.outside + np.minimum(self.deepest, 0)

    def backward(self, grad, g_center, g_size, g_yaw) -> np.ndarray:
        """Add the objects' gradients of ``grad`` (P * N, K) on the distances;
        returns the points' (P * N, 3)."""
        scale = np.divide(grad, self.outside, out=np.zeros_like(grad),
                          where=self.outside > 0)  # fmt: skip
        inner = grad * (self.deepest <= 0)
        shares = zip(self.positive, self.deepest_share, strict=True)
        g_excess = [scale * p + inner * t for p, t in shares]
        gx, gy, gz = (g * np.sign(q) for g, q in zip(g_excess, self.q, strict=True))
        g_dx = gx * self.cos - gy * self.sin
        g_dy = gx * self.sin + gy * self.cos
        g_points = np.stack([g_dx.sum(1), g_dy.sum(1), gz.sum(1)], -1)
        g_part = -np.stack([g_dx.sum(0), g_dy.sum(0), gz.sum(0)], -1)  # (K, 3)
        g_half = -np.stack([g.sum(0) for g in g_excess], -1)  # (K, 3)
        qx, qy = self.q[0], self.q[1]
        turn = (gx * qy - gy * qx).sum(0)  # through the part's frame
        turn += (g_part * _turned(self.local, -self.sin, self.cos, False)).sum(-1)
        g_local = _turned(g_part, self.cos, -self.sin)  # R^T g
        grown = g_local * self.layout_center + g_half * self.layout_size / 2
        np.add.at(g_center, self.owner, g_part)
        np.add.at(g_size, self.owner, grown)
        np.add.at(g_yaw, self.owner, turn)
        return g_points


def _turned(vectors: np.ndarray, cos, sin, keep_z: bool = True) -> np.ndarray:
    """Vectors (..., 3) turned about z by the angle of ``cos`` and ``sin``
    (...,); given (-sin, cos) and ``keep_z`` False, the turn's derivative in
    the angle."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    return np.stack([x * cos - y * sin, x * sin + y * cos, z if keep_z else 0 * z], -1)


def _objects(problem, yaw, size, center, out, gradient,
             g_center, g_size, g_yaw) -> None:  # fmt: skip
    w = problem.weights
    cos, sin = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    local = SIGNS * (size[:, None] / 2)  # (M, 8, 3)
    corners = _turned(local, cos, sin) + center[:, None]
    uv, back = _projected(corners, problem.projection)  # (M, 8, 2)
    low, low_share = _min_weights(uv, 1)
    high, high_share = _min_weights(-uv, 1)
    box = np.concatenate([low, -high], -1)  # (M, 4)
    limited, limit_share = _minimum_weights(np.maximum(box, 0), problem.limit)
    x = limited / problem.diagonal - problem.box_target
    beta = 0.01
    small = np.abs(x) < beta
    loss = np.where(small, 0.5 * np.square(x) / beta, np.abs(x) - 0.5 * beta)
    if w["box_overlap"]:  # the terms in the order of the torch code's
        out["box_overlap"] = _boxes_overlap(
            cos[:, 0], sin[:, 0], size, center, w, gradient, g_center, g_size, g_yaw
        )
    bottom = center[:, 2] - size[:, 2] / 2
    out["floor"] = float(w["floor"] * np.square(bottom).sum())
    image = w["object_image"] * (loss.sum(-1) * problem.in_front).sum()
    out["object_image"] = float(image)
    if not gradient:
        return
    g_x = np.where(small, x / beta, np.sign(x))
    g_box = w["object_image"] * problem.in_front[:, None] * g_x / problem.diagonal
    g_box = g_box * limit_share * (box >= 0)
    g_uv = g_box[:, None, :2] * low_share + g_box[:, None, 2:] * high_share
    g_corners = back(g_uv)  # (M, 8, 3)
    g_center += g_corners.sum(1)
    g_local = _turned(g_corners, cos, -sin)  # R^T g
    g_size += (g_local * SIGNS / 2).sum(1)
    g_yaw += (g_corners * _turned(local, -sin, cos, False)).sum((1, 2))
    g_center[:, 2] += 2 * w["floor"] * bottom
    g_size[:, 2] -= w["floor"] * bottom


@functools.cache
def _pairs(count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The boxes of every pair (a < b), and (Q, 4) the box of each of a
    pair's four edge directions (a's x and y, b's); made once per count
    (numpy's ``triu_indices`` costs a third of the overlap term)."""
    a, b = np.triu_indices(count, 1)
    owner = np.stack([a, a, b, b], 1)
    for array in (a, b, owner):
        array.flags.writeable = False
    return a, b, owner


def _boxes_overlap(cos, sin, size, center, w, gradient,
                   g_center, g_size, g_yaw) -> float:  # fmt: skip
    """``boxes_overlap``: the separating-axis depth of every pair of boxes,
    over the four edge directions of their footprints and the vertical."""
    count = len(size)
    if count < 2:
        return 0.0
    a, b, owner = _pairs(count)
    # the directions: a's x and y edges, b's; and their derivatives in yaw
    c, s = cos[owner], sin[owner]
    edge_y = np.array([0, 1, 0, 1], bool)
    axes = np.stack([np.where(edge_y, -s, c), np.where(edge_y, c, s)], -1)
    turns = np.stack([np.where(edge_y, -c, -s), np.where(edge_y, -s, c)], -1)
    half = np.where(edge_y, size[owner, 1], size[owner, 0]) / 2  # (Q, 4)
    dots = axes @ axes.transpose(0, 2, 1)  # (Q, v, n): v . n
    extent = (np.abs(dots) * half[..., None]).sum(1)  # (Q, 4) along each n
    offset = center[b] - center[a]
    gap = (axes * offset[:, None, :2]).sum(-1)  # (Q, 4)
    vertical = (size[a, 2] + size[b, 2]) / 2 - np.abs(offset[:, 2])
    overlaps = np.concatenate([extent - np.abs(gap), vertical[:, None]], -1)
    depth, share = _min_weights(overlaps, 1)
    reach = np.maximum(depth + w["box_margin"], 0)
    value = float(w["box_overlap"] * np.square(reach).sum())
    if not gradient or not reach.any():
        return value
    g_overlap = (2 * w["box_overlap"] * reach)[:, None] * share  # (Q, 5)
    g_n = g_overlap[:, :4]
    g_half = (np.abs(dots) * g_n[:, None, :]).sum(-1)  # (Q, 4)
    g_dots = np.sign(dots) * half[..., None] * g_n[:, None, :]  # (Q, v, n)
    g_gap = -np.sign(gap) * g_n
    g_offset = (g_gap[..., None] * axes).sum(1)  # (Q, 2)
    # d(v . n) = v' . n dyaw_v + v . n' dyaw_n; d(n . offset) = n' . offset dyaw_n
    across = turns @ axes.transpose(0, 2, 1)  # (Q, v, n): v' . n
    turn = (g_dots * across).sum(2) + (g_dots * across.transpose(0, 2, 1)).sum(1)
    turn += g_gap * (turns * offset[:, None, :2]).sum(-1)
    np.add.at(g_yaw, owner.reshape(-1), turn.reshape(-1))
    g_z = g_overlap[:, 4]
    widths = np.zeros((len(a), 4, 3))
    widths[..., 0] = np.where(edge_y, 0, g_half / 2)
    widths[..., 1] = np.where(edge_y, g_half / 2, 0)
    widths[:, [0, 2], 2] = (g_z / 2)[:, None]  # once per box
    np.add.at(g_size, owner.reshape(-1), widths.reshape(-1, 3))
    moves = np.concatenate([g_offset, (-np.sign(offset[:, 2]) * g_z)[:, None]], 1)
    np.add.at(g_center, b, moves)
    np.add.at(g_center, a, -moves)
    return value


def adam_steps(problem: RigidProblem, variables: list[np.ndarray], steps: int,
               rate: float) -> dict[str, float] | None:  # fmt: skip
    """``steps`` Adam steps on the variables (move, shift, turn, grow; in
    place), at ``rate`` falling linearly to a tenth, as the refinement's
    ``_Adam`` (torch.optim.Adam's update, default betas and epsilon); the
    terms at the first step (None for no steps)."""
    (beta1, beta2), eps = (0.9, 0.999), 1e-8
    mean = [np.zeros_like(v) for v in variables]
    square = [np.zeros_like(v) for v in variables]
    before = None
    for step in range(steps):
        terms, grads = energy(problem, *variables)
        before = terms if before is None else before
        first, second = 1 - beta1 ** (step + 1), 1 - beta2 ** (step + 1)
        size = rate * (1 - 0.9 * step / steps) / first
        for value, grad, m, v in zip(variables, grads, mean, square, strict=True):
            m += (grad - m) * (1 - beta1)
            v *= beta2
            v += (1 - beta2) * grad * grad
            value -= size * m / (np.sqrt(v) / second**0.5 + eps)
    return before
