import pytest
import torch

from humanscene.constants import CONTACT_SEGMENTS
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.transforms import project, world_to_camera
from humanscene.physics.refine import refine_scene
from humanscene.physics.terms import PartLayout, scene_distance

K = torch.tensor([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
# a camera 1.5 m up at the origin, level, looking along +y
POSE = torch.tensor([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 1.5], [0, 0, 0, 1]])


def standing_body(sunk: float) -> tuple[torch.Tensor, dict]:
    """A 0.3 x 0.2 x 1.7 m column of points 3 m in front, its feet ``sunk``
    below the floor; the segments are slices of it."""
    grid = torch.stack(torch.meshgrid(
        torch.linspace(-0.15, 0.15, 6), torch.linspace(-0.1, 0.1, 4),
        torch.linspace(0, 1.7, 30), indexing="ij"), -1).reshape(-1, 3)  # fmt: skip
    body = grid + torch.tensor([0.0, 3.0, -sunk])
    order = body[:, 2].argsort()
    segments = {name: order[: 40] if "Leg" in name else order[-40:]
                for name in CONTACT_SEGMENTS}  # fmt: skip
    return body[None], segments


def test_a_sunk_body_and_a_floating_chair_come_to_the_floor(chair):
    body, segments = standing_body(sunk=0.06)
    objects = [chair(1.5, z=0.44 + 0.12)]
    boxes = Box3D.stack([o.box for o in objects])
    grounded = world_to_camera(chair(1.5).box.corners(), POSE)
    box2d = torch.cat([project(grounded, K).amin(0), project(grounded, K).amax(0)])
    joints = body[:, ::20]
    legs = torch.tensor([["Leg" in name for name in CONTACT_SEGMENTS]])
    result = refine_scene(
        body, joints, torch.tensor([[200.0, 100, 300, 460]]), segments, boxes,
        PartLayout.from_objects(objects), box2d[None],
        K, POSE, (640, 480), touching=legs,
    )  # fmt: skip
    lowest = float((body + result.translation[:, None])[..., 2].min())
    assert -0.005 < lowest < 0  # the soles just inside the floor (strict contact)
    bottom = float(result.objects.center[0, 2] - result.objects.size[0, 2] / 2)
    assert abs(bottom) < 0.02
    assert result.energy["penetration"][1] < 0.01  # nothing deeper than 3 mm (x 3000)
    assert result.energy["floor"][1] < 0.1 * result.energy["floor"][0]
    moved = body + result.translation[:, None]
    parts = PartLayout.from_objects(objects).boxes(result.objects)
    assert float(scene_distance(moved[0], parts).min()) > -0.02


def test_nothing_to_refine_is_no_change():
    body, segments = standing_body(sunk=0.0)
    empty = Box3D.stack([])
    result = refine_scene(
        body[:0], body[:0, :5], torch.zeros(0, 4), segments, empty,
        PartLayout.from_objects([]), torch.zeros(0, 4), K, POSE, (640, 480),
    )  # fmt: skip
    assert result.translation.shape == (0, 3) and len(result.objects) == 0


def test_segments_predicted_touching_are_pulled_down_from_afar():
    body, segments = standing_body(sunk=-0.10)  # 10 cm above the floor
    legs = torch.tensor([["Leg" in name for name in CONTACT_SEGMENTS]])
    lowest = {}
    for name, touching in (("robust", None), ("predicted", legs)):
        result = refine_scene(
            body, body[:, ::20], torch.tensor([[200.0, 100, 300, 460]]), segments,
            Box3D.stack([]), PartLayout.from_objects([]), torch.zeros(0, 4), K,
            POSE, (640, 480), touching=touching,
        )  # fmt: skip
        lowest[name] = float((body + result.translation[:, None])[..., 2].min())
        assert ("touch" in result.energy) == (touching is not None)
    assert lowest["robust"] > 0.05  # too far for the robust term
    assert abs(lowest["predicted"]) < 0.02


def test_the_last_snap_rests_predicted_soles_just_inside_the_surface():
    """After the steps, a body whose soles are predicted touching moves
    straight down (or up) until its lowest sole is ``snap_depth`` deep; far
    off (beyond ``snap_reach``) or not touching, it stays where the steps
    left it."""
    from humanscene.physics.refine import RefineConfig

    body, segments = standing_body(sunk=-0.05)
    legs = torch.tensor([["Leg" in name for name in CONTACT_SEGMENTS]])
    args = (body, body[:, ::20], torch.tensor([[200.0, 100, 300, 460]]), segments,
            Box3D.stack([]), PartLayout.from_objects([]), torch.zeros(0, 4), K,
            POSE, (640, 480))  # fmt: skip
    lowest = {}
    for name, config, touching in (
        ("snapped", RefineConfig(steps=1, lift=False), legs),
        ("plain", RefineConfig(steps=1, lift=False, snap=False), legs),
        ("far", RefineConfig(steps=1, lift=False, snap_reach=0.001), legs),
        ("untouched", RefineConfig(steps=1, lift=False), legs & False),
    ):
        result = refine_scene(*args, config=config, touching=touching)
        lowest[name] = float((body + result.translation[:, None])[..., 2].min())
        assert result.translation[0, :2].abs().max() < 0.03  # barely sideways
    assert abs(lowest["snapped"] + RefineConfig().snap_depth) < 1e-5
    for name in ("plain", "far", "untouched"):
        assert lowest[name] > 0.005, name


def test_the_first_lift_raises_a_deeply_sunk_body_beyond_the_steps_reach():
    """A body sunk 25 cm into a platform (a bed without parts) comes out; a
    body sunk into the floor is left to the steps (the floor's height may be
    the camera's estimate)."""
    from humanscene.physics.refine import RefineConfig
    from humanscene.scene import SceneObject

    platform = Box3D.from_yaw(
        torch.tensor([0.0, 3.0, 0.25]), torch.tensor([1.0, 1, 0.5]), torch.tensor(0.0)
    )
    bed = SceneObject("bed", platform, torch.tensor([0.0, 0, 10, 10]))
    corners = project(world_to_camera(platform.corners(), POSE), K)
    box2d = torch.cat([corners.amin(0), corners.amax(0)])[None]
    lowest = {}
    for sunk, where in ((-0.25, "bed"), (0.25, "floor")):
        body, segments = standing_body(sunk=sunk)
        objects = [bed] if where == "bed" else []
        args = (body, body[:, ::20], torch.tensor([[200.0, 100, 300, 460]]), segments,
                Box3D.stack([o.box for o in objects]), PartLayout.from_objects(objects),
                box2d[: len(objects)], K, POSE, (640, 480))  # fmt: skip
        for lift in (True, False):
            config = RefineConfig(steps=1, snap=False, lift=lift)
            result = refine_scene(*args, config=config)
            moved = (body + result.translation[:, None])[..., 2].min()
            lowest[where, lift] = float(moved) - (0.5 if where == "bed" else 0)
    assert lowest["bed", False] < -0.2  # one step moves 2 cm
    assert lowest["bed", True] > lowest["bed", False] + 0.1
    assert lowest["floor", True] == lowest["floor", False] < -0.2


def seated_refinement(objects: list, above: float):
    """The refinement (one step, no lift) of a block of points whose lowest
    layer, the gluteus (the one segment predicted touching), is ``above``
    metres over the first object's seat; the points and the result."""
    from humanscene.physics.refine import RefineConfig

    seat = PartLayout.from_objects(objects[:1]).boxes(objects[0].box[None])[0]
    top = float(seat.center[2] + seat.size[2] / 2)
    grid = torch.stack(torch.meshgrid(
        torch.linspace(-0.1, 0.1, 5), torch.linspace(-0.1, 0.1, 5),
        torch.linspace(0, 0.8, 9), indexing="ij"), -1).reshape(-1, 3)  # fmt: skip
    body = (grid + seat.center * torch.tensor([1.0, 1, 0]) + torch.tensor(
        [0, 0, top + above]))[None]  # fmt: skip
    order = body[0, :, 2].argsort()
    segments = {name: order[:25] if name == "gluteus" else order[-25:]
                for name in CONTACT_SEGMENTS}  # fmt: skip
    gluteus = torch.tensor([[name == "gluteus" for name in CONTACT_SEGMENTS]])
    boxes = []
    for o in objects:
        corners = project(world_to_camera(o.box.corners(), POSE), K)
        boxes.append(torch.cat([corners.amin(0), corners.amax(0)]))
    result = refine_scene(
        body, body[:, ::10], torch.tensor([[200.0, 100, 300, 460]]), segments,
        Box3D.stack([o.box for o in objects]), PartLayout.from_objects(objects),
        torch.stack(boxes), K, POSE, (640, 480), RefineConfig(steps=1, lift=False),
        gluteus,
    )  # fmt: skip
    return body, segments, result


@pytest.mark.parametrize("above", [0.04, 0.095])
def test_the_snap_rests_a_seated_body_on_its_seat(chair, above):
    """Only the gluteus is predicted touching: the body moves down until it
    is just inside the chair's seat, not the floor, from as far as the
    snap's reach (0.1 m)."""
    from humanscene.physics.refine import RefineConfig

    objects = [chair(0.0)]
    body, segments, result = seated_refinement(objects, above)
    moved = body + result.translation[:, None]
    parts = PartLayout.from_objects(objects).boxes(result.objects)
    nearest = float(scene_distance(moved[0, segments["gluteus"]], parts).min())
    assert abs(nearest + RefineConfig().snap_depth) < 1e-4


def test_furniture_out_of_reach_leaves_the_seated_body_as_it_was(chair):
    """The snap reads only the parts within its reach of the body: a second
    chair 2.5 m away (seen, refined itself) moves the person not at all."""
    alone = seated_refinement([chair(0.0)], 0.04)[2]
    beside = seated_refinement([chair(0.0), chair(2.5)], 0.04)[2]
    assert torch.equal(alone.translation, beside.translation)
    assert float(alone.translation[0, 2]) < -0.005  # it did move down


def test_with_no_part_within_reach_the_soles_snap_onto_the_floor(chair):
    """A standing body whose soles are predicted touching, a chair 2 m to its
    side: it snaps onto the floor exactly as with no furniture at all."""
    from humanscene.physics.refine import RefineConfig

    body, segments = standing_body(sunk=-0.05)
    legs = torch.tensor([["Leg" in name for name in CONTACT_SEGMENTS]])
    far = [chair(2.0)]
    corners = project(world_to_camera(far[0].box.corners(), POSE), K)
    results = [
        refine_scene(
            body,
            body[:, ::20],
            torch.tensor([[200.0, 100, 300, 460]]),
            segments,
            Box3D.stack([o.box for o in objects]),
            PartLayout.from_objects(objects),
            boxes2d,
            K,
            POSE,
            (640, 480),
            RefineConfig(steps=1, lift=False),
            legs,
        )  # fmt: skip
        for objects, boxes2d in (
            ([], torch.zeros(0, 4)),
            (far, torch.cat([corners.amin(0), corners.amax(0)])[None]),
        )
    ]
    assert torch.equal(results[0].translation, results[1].translation)
    lowest = float((body + results[1].translation[:, None])[..., 2].min())
    assert abs(lowest + RefineConfig().snap_depth) < 1e-5


def test_chairs_deep_in_one_another_end_apart(chair):
    from humanscene.metrics.evaluator import overlapping_pairs
    from humanscene.physics.refine import RefineConfig

    objects = [chair(1.0), chair(1.15)]  # 0.35 m into one another: beyond the steps
    boxes = Box3D.stack([o.box for o in objects])
    corners = world_to_camera(boxes.corners(), POSE)
    box2d = torch.cat([project(corners, K).amin(1), project(corners, K).amax(1)], -1)
    body, segments = standing_body(sunk=0.0)

    def refined(config: RefineConfig) -> Box3D:
        return refine_scene(
            body[:0], body[:0, :5], torch.zeros(0, 4), segments, boxes,
            PartLayout.from_objects(objects), box2d, K, POSE, (640, 480), config,
        ).objects  # fmt: skip

    assert overlapping_pairs(refined(RefineConfig(separate=0)))[0] == 1
    apart = refined(RefineConfig())
    assert overlapping_pairs(apart)[0] == 0
    assert float(apart.center[1, 0] - apart.center[0, 0]) > 0.4  # parted along x
    assert torch.allclose(apart.center[:, 2], boxes.center[:, 2], atol=0.01)


def test_the_snap_chooses_the_support_whose_contact_sinks_the_least():
    """Gluteus 1 cm over a seat, the soles 3 cm into the floor, both predicted
    touching: resting the gluteus on the seat would sink the feet deeper;
    resting the soles on the floor lifts the gluteus off, with the fewest
    vertices inside. Without ``snap_least_inside``, the nearest one wins."""
    from humanscene.physics.refine import RefineConfig, _snapped
    from humanscene.physics.terms import segment_rows

    seat = Box3D.from_yaw(torch.tensor([0.0, 0, 0.225]), torch.tensor([0.5, 0.5, 0.45]),
                          torch.tensor(0.0))  # fmt: skip
    side = torch.linspace(-0.1, 0.1, 4)
    square = torch.stack(torch.meshgrid(side, side, indexing="xy"), -1).reshape(-1, 2)
    gluteus = torch.cat([square, torch.full((16, 1), 0.46)], -1)
    soles = torch.cat(
        [square + torch.tensor([0.0, -0.5]), torch.full((16, 1), -0.03)], -1
    )
    torso = gluteus + torch.tensor([0.0, 0, 0.3])
    body = torch.cat([gluteus, soles, torso])[None]
    index = torch.arange(48)
    segments = {name: index[16:32] if "Leg" in name else index[:16] if name == "gluteus"
                else index[32:] for name in CONTACT_SEGMENTS}  # fmt: skip
    rows = segment_rows(index, segments)
    touch = torch.tensor(
        [["Leg" in name or name == "gluteus" for name in CONTACT_SEGMENTS]]
    )
    least = _snapped(body, rows, touch, seat[None], RefineConfig(snap_depth=0.002))
    nearest = _snapped(
        body,
        rows,
        touch,
        seat[None],
        RefineConfig(snap_depth=0.002, snap_least_inside=False),
    )
    torch.testing.assert_close(least, torch.tensor([[0.0, 0, 0.028]]))
    torch.testing.assert_close(nearest, torch.tensor([[0.0, 0, -0.012]]))


def test_the_snap_moves_a_foot_beside_a_cabinet_onto_the_floor_below():
    """Soles 3 cm over the floor and 1 cm beside a cabinet's side: the snap
    moves the body straight down by what lies below them (the floor, 3 cm),
    not by the side's distance (1 cm, which would leave them floating)."""
    from humanscene.physics.refine import RefineConfig, _snapped
    from humanscene.physics.terms import scene_distance, segment_rows

    cabinet = Box3D.from_yaw(torch.tensor([0.0, 0, 0.5]), torch.tensor([0.4, 0.4, 1.0]),
                             torch.tensor(0.0))  # fmt: skip
    side = torch.linspace(-0.05, 0.05, 3)
    square = torch.stack(torch.meshgrid(side, side, indexing="xy"), -1).reshape(-1, 2)
    soles = torch.cat(
        [square + torch.tensor([0.26, 0.0]), torch.full((9, 1), 0.03)], -1
    )
    body = torch.cat([soles, soles + torch.tensor([0.0, 0, 1.0])])[None]
    index = torch.arange(18)
    segments = {name: index[:9] if "Leg" in name else index[9:]
                for name in CONTACT_SEGMENTS}  # fmt: skip
    touch = torch.tensor([["Leg" in name for name in CONTACT_SEGMENTS]])
    assert float(scene_distance(body[0], cabinet[None]).min()) == pytest.approx(0.01)
    config = RefineConfig(snap_depth=0.001)
    move = _snapped(body, segment_rows(index, segments), touch, cabinet[None], config)
    torch.testing.assert_close(move, torch.tensor([[0.0, 0, -0.031]]))


def test_turning_the_joints_takes_an_arm_out_of_a_box(anny_body):
    """anny at rest, its left hand in a fixed box: moving rigidly the body
    stays in (the image holds it), turning at the shoulder and elbow it gets
    out, and the joints it turns most are those of that arm."""
    from humanscene.constants import SMPL_JOINT_NAMES
    from humanscene.physics.articulation import ARTICULATED, Articulation
    from humanscene.physics.refine import RefineConfig

    with torch.no_grad():
        body = anny_body(torch.eye(3).repeat(1, 24, 1, 1), torch.full((1, 6), 0.5),
                         torch.tensor([[0.0, 3.0, 0.95]]))  # fmt: skip
    wrist = body.joints[0, SMPL_JOINT_NAMES.index("left_wrist")]
    box = Box3D.stack([Box3D.from_yaw(
        wrist + torch.tensor([0.12, 0, -0.1]), torch.tensor([0.3, 0.6, 0.3]),
        torch.tensor(0.0))])  # fmt: skip
    layout = PartLayout(torch.tensor([0]), torch.zeros(1, 3), torch.ones(1, 3))
    config = RefineConfig(lift=False, snap=False, object_move=1e-3,
                          object_turn=1e-3, object_grow=1e-3)  # fmt: skip
    penetration = {}
    for name, articulation in (("rigid", None), ("turned", Articulation.of(anny_body))):
        result = refine_scene(
            body.vertices, body.joints, torch.tensor([[250.0, 60, 390, 470]]),
            anny_body.segments, box, layout, torch.tensor([[0.0, 0, 1, 1]]),
            K, POSE, (640, 480), config, articulation=articulation,
        )  # fmt: skip
        penetration[name] = result.energy["penetration"][1]
    assert (
        penetration["rigid"] > 10 and penetration["turned"] < 0.1 * penetration["rigid"]
    )
    assert result.turns.shape == (1, len(ARTICULATED), 3)
    turned = result.turns[0].norm(dim=-1)
    arm = [ARTICULATED.index(n) for n in ("left_shoulder", "left_elbow")]
    other = [ARTICULATED.index(n) for n in ("right_shoulder", "right_elbow")]
    assert float(turned[arm].min()) > float(turned[other].max())
