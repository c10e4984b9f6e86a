import math

import pytest
import torch

from humanscene.constants import CONTACT_SEGMENTS
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.rotations import rotation_z
from humanscene.physics.terms import (
    PartLayout,
    objects_overlap,
    off_floor,
    other_objects,
    penetration,
    robust_gap,
    scene_distance,
    segment_rows,
)


def test_parts_follow_their_object_box(chair):
    objects = [chair(0.0), chair(2.0)]
    layout = PartLayout.from_objects(objects)
    boxes = Box3D.stack([o.box for o in objects])
    parts = layout.boxes(boxes)
    assert len(parts) == len(objects[0].params["parts"]) * 2
    first = torch.tensor([p["center"] for p in objects[0].params["parts"]])
    assert torch.allclose(parts.center[layout.owner == 0], first + boxes.center[0],
                          atol=1e-6)  # fmt: skip
    bigger = layout.boxes(Box3D(boxes.center, boxes.size * 2, boxes.rotation))
    assert torch.allclose(bigger.size, parts.size * 2)


def test_the_templates_parts_are_those_of_their_furnished_objects():
    """What the refinement reads before any mesh is built is what the
    Reconstructor's objects are made of afterwards."""
    from humanscene.infer import furnished

    categories = ["chair", "table", "bed"]
    box = Box3D.from_yaw(
        torch.zeros(3), torch.tensor([0.7, 1.3, 0.9]), torch.tensor(0.4)
    )
    objects = [furnished(c, box, torch.tensor([0.0, 0, 10, 10])) for c in categories]
    mine, theirs = (
        PartLayout.from_templates(categories),
        PartLayout.from_objects(objects),
    )
    assert torch.equal(mine.owner, theirs.owner) and len(set(mine.owner.tolist())) == 3
    assert torch.allclose(mine.center, theirs.center, atol=1e-5)
    assert torch.allclose(mine.size, theirs.size, atol=1e-5)
    assert len(PartLayout.from_templates([]).owner) == 0


def test_distances_see_the_floor_and_the_parts(chair):
    objects = [chair(0.0)]
    parts = PartLayout.from_objects(objects).boxes(objects[0].box[None])
    seat = objects[0].params["parts"][0]
    inside = torch.tensor([seat["center"]]) + objects[0].box.center
    points = torch.cat([inside, torch.tensor([[5.0, 5, -0.1], [5.0, 5, 0.3]])])
    distance = scene_distance(points, parts)
    assert distance[0] < 0 and distance[1] == -0.1 and distance[2] > 0.29
    assert float(penetration(distance)) > 0.01
    assert float(penetration(distance[2:])) == 0


def test_objects_overlap_only_with_others(chair):
    apart = [chair(0.0), chair(2.0)]
    layout = PartLayout.from_objects(apart)
    parts = layout.boxes(Box3D.stack([o.box for o in apart]))
    assert float(objects_overlap(parts, other_objects(layout.owner))) == 0
    together = [chair(0.0), chair(0.1)]
    parts = layout.boxes(Box3D.stack([o.box for o in together]))
    assert float(objects_overlap(parts, other_objects(layout.owner))) > 0


def test_the_floor_and_the_robust_gap(chair):
    boxes = Box3D.stack([chair(0.0, z=0.54).box, chair(1.0).box])
    assert abs(float(off_floor(boxes)) - 0.01) < 1e-6  # 10 cm over the floor
    gap = robust_gap(torch.tensor([0.0, 0.05, 5.0]), 0.05)
    assert gap[0] == 0 and abs(float(gap[1]) - 0.5) < 1e-6 and gap[2] > 0.99


def test_boxes_overlap_is_the_separating_axis_depth():
    from humanscene.metrics.evaluator import overlapping_pairs
    from humanscene.physics.terms import boxes_overlap

    def box(x: float, yaw: float = 0.0) -> Box3D:
        return Box3D.from_yaw(torch.tensor([x, 0.0, 0.5]), torch.ones(3),
                              torch.tensor(yaw))  # fmt: skip

    cases = [(0.9, 0.0, 0.1), (1.0, 0.0, 0.0), (1.1, 0.0, 0.0),  # squares side by side
             (1.1, math.pi / 4, 0.5 * 2**0.5 + 0.5 - 1.1),  # a turned one's corner in
             (1.25, math.pi / 4, 0.0)]  # fmt: skip
    spin = torch.eye(4)
    spin[:3, :3] = rotation_z(torch.tensor(0.7))
    for x, yaw, depth in cases:
        boxes = Box3D.stack([box(0.0), box(x, yaw)])
        assert float(boxes_overlap(boxes)) == pytest.approx(depth**2, abs=1e-6)
        assert overlapping_pairs(boxes)[0] == (depth > 1e-6)  # what the metric counts
        turned = boxes.transform(spin)  # both turned: the same depth
        assert float(boxes_overlap(turned)) == pytest.approx(depth**2, abs=1e-6)
    above = Box3D.stack([box(0.0), Box3D.from_yaw(torch.tensor([0.0, 0, 1.6]),
                         torch.ones(3), torch.tensor(0.0))])  # fmt: skip
    assert float(boxes_overlap(above)) == 0.0 and float(boxes_overlap(above, 0.2)) > 0


def test_separating_moves_part_interpenetrating_boxes_sideways():
    from humanscene.metrics.evaluator import overlapping_pairs
    from humanscene.physics.terms import separating_moves

    # a bed, a nightstand half in it (turned), a chair apart
    boxes = Box3D.stack([
        Box3D.from_yaw(torch.tensor([0.0, 0, 0.3]), torch.tensor([2.0, 1.6, 0.6]),
                       torch.tensor(0.0)),
        Box3D.from_yaw(torch.tensor([1.1, 0.5, 0.3]), torch.tensor([0.5, 0.4, 0.6]),
                       torch.tensor(0.2)),
        Box3D.from_yaw(torch.tensor([4.0, 0, 0.45]), torch.tensor([0.5, 0.5, 0.9]),
                       torch.tensor(0.0)),
    ])  # fmt: skip
    assert overlapping_pairs(boxes)[0] == 1
    moves = separating_moves(boxes, 0.005)
    assert moves[:, 2].abs().max() == 0 and moves[2].abs().max() == 0
    assert moves[1].norm() > 10 * moves[0].norm() > 0  # the small one moves
    assert moves[1, 0] > 0 and moves[0, 0] < 0  # apart along the bed's length
    parted = Box3D(boxes.center + moves, boxes.size, boxes.rotation)
    assert overlapping_pairs(parted)[0] == 0
    assert separating_moves(parted).abs().max() == 0


def test_the_drop_is_what_lies_straight_below():
    from humanscene.physics.terms import scene_drop

    cabinet = Box3D.from_yaw(torch.tensor([0.0, 0, 0.5]), torch.ones(3),
                             torch.tensor(0.0))[None]  # fmt: skip
    points = torch.tensor([
        [0.2, 0.0, 1.3],  # over its top: 30 cm
        [0.51, 0.0, 0.2],  # 1 cm beside its side, 20 cm over the floor
        [0.0, 0.0, 0.9],  # inside, 10 cm under the top
        [2.0, 0.0, -0.05],  # sunk 5 cm into the floor
    ])  # fmt: skip
    expected = torch.tensor([0.3, 0.2, -0.1, -0.05])
    torch.testing.assert_close(scene_drop(points, cabinet), expected)
    torch.testing.assert_close(scene_drop(points[1:2], None), torch.tensor([0.2]))


def test_segment_rows_point_at_each_segments_sampled_vertices():
    """Rows (7, S) index the sampled vertices of each segment, each segment's
    repeated to the longest; a segment none of whose vertices is sampled is
    an error naming it."""
    segments = {name: torch.arange(10 * i, 10 * i + 2 + i) for i, name in
                enumerate(CONTACT_SEGMENTS)}  # fmt: skip
    sampled = torch.unique(torch.cat([*segments.values(), torch.tensor([99])]))
    rows = segment_rows(sampled, segments)
    assert rows.shape == (7, 2 + 6) and rows.dtype == torch.long
    for row, (name, vertices) in zip(rows, segments.items(), strict=True):
        assert set(sampled[row].tolist()) == set(vertices.tolist()), name
    without = sampled[sampled != 0]
    without = without[without != 1]  # the first segment's vertices: 0 and 1
    with pytest.raises(ValueError, match=CONTACT_SEGMENTS[0]):
        segment_rows(without, segments)
