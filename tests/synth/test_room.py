import numpy as np
import pytest
import shapely
import torch

from humanscene.synth.room import look_camera, make_room, place_camera, prox_intrinsics


@pytest.fixture(scope="module")
def rooms():
    out = []
    for seed in range(25):
        rng = np.random.default_rng(seed)
        room = make_room(rng)
        room.camera = place_camera(room, rng, 384, 216)
        out.append(room)
    return out


def test_furniture_fits_without_overlap(rooms):
    for room in rooms:
        assert 3 <= len(room.furniture) <= 8
        floor = shapely.box(
            -room.width / 2, -room.depth / 2, room.width / 2, room.depth / 2
        )
        footprints = [shapely.Polygon(p.footprint()) for p in room.furniture]
        for i, a in enumerate(footprints):
            assert floor.contains(a)
            assert all(not a.intersects(b) for b in footprints[i + 1 :])


def test_wall_pieces_have_their_backs_to_a_wall(rooms):
    checked = 0
    for room in rooms:
        for piece in room.furniture:
            if piece.furniture.category not in ("bed", "cabinet", "shelf"):
                continue
            back = piece.to_world([0.0, piece.furniture.size[1] / 2, 0.0])[:2]
            gap = min(room.width / 2 - abs(back[0]), room.depth / 2 - abs(back[1]))
            assert gap < 0.06
            checked += 1
    assert checked > 10


def test_chairs_at_tables_face_them(rooms):
    faced = 0
    for room in rooms:
        tables = [
            p for p in room.furniture if p.furniture.category in ("table", "desk")
        ]
        for chair in (p for p in room.furniture if p.furniture.category == "chair"):
            if not tables:
                continue
            nearest = min(tables, key=lambda t: np.hypot(t.x - chair.x, t.y - chair.y))
            front = np.array([np.sin(chair.yaw), -np.cos(chair.yaw)])
            to_table = np.array([nearest.x - chair.x, nearest.y - chair.y])
            faced += float(front @ to_table) > 0
    assert faced > 10


def test_cameras_are_prox_like(rooms):
    for room in rooms:
        pose = room.camera.world_from_camera.numpy()
        assert 1.2 <= pose[2, 3] <= 2.0
        pitch = np.degrees(np.arcsin(-pose[2, 2]))  # optical axis below the horizon
        assert 10 - 1e-3 <= pitch <= 35 + 1e-3
        assert abs(pose[:3, 0] @ [0, 0, 1]) < 1e-5  # no roll: image x stays level
        assert abs(pose[0, 3]) < room.width / 2 and abs(pose[1, 3]) < room.depth / 2


def test_focal_length_is_prox_scaled():
    assert float(prox_intrinsics(1920, 1080)[0, 0]) == pytest.approx(1060.5)
    assert float(prox_intrinsics(384, 216)[0, 0]) == pytest.approx(212.1)
    camera = look_camera(np.array([0.0, 0, 1.5]), 0.0, np.radians(20), 384, 216)
    assert camera.world_from_camera[:3, 2].numpy() == pytest.approx(
        [0, np.cos(np.radians(20)), -np.sin(np.radians(20))], abs=1e-6
    )


def handheld_photos(seeds: int):
    """(room, camera) of handheld photos of a 1.7 m column of points at the
    origin facing -y, one per seed that finds a spot, 384 x 216."""
    from humanscene.synth.room import handheld_camera

    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        room = make_room(rng)
        body = rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 1.7], (500, 3))
        camera = handheld_camera(room, body, np.array([0.0, -1.0]), rng, 384, 216)
        if camera is not None:
            yield room, camera


def test_handheld_cameras_are_like_photos():
    """A handheld camera stands in the room clear of furniture, 1.0-1.8 m up,
    with a phone's field of view, looking at the person."""
    from humanscene.synth.room import HANDHELD_FOV

    made = 0
    for room, camera in handheld_photos(12):
        made += 1
        eye = camera.world_from_camera[:3, 3].numpy()
        assert 1.0 <= eye[2] <= 1.8
        assert abs(eye[0]) < room.width / 2 and abs(eye[1]) < room.depth / 2
        fov = 2 * np.degrees(np.arctan(192 / float(camera.K[0, 0])))
        assert HANDHELD_FOV[0] - 1e-6 <= fov <= HANDHELD_FOV[1] + 1e-6
        centre = camera.to_camera(torch.tensor([[0.0, 0.0, 0.85]]))[0]
        assert centre[2] > 0.5  # the person is in front
        assert abs(float(centre[0] / centre[2])) < 0.2  # near the middle across
    assert made >= 8


def test_some_handheld_photos_are_portraits():
    """One photo in five frames the head and shoulders or half the body: the
    head in view, the feet far below the image."""
    fills, tops = [], []
    for _, camera in handheld_photos(40):
        ends = camera.to_camera(torch.tensor([[0.0, 0.0, 1.7], [0.0, 0.0, 0.0]]))
        v = (ends[:, 1] / ends[:, 2] * camera.K[1, 1] + camera.K[1, 2]).numpy()
        fills.append((v[1] - v[0]) / 216)
        if fills[-1] > 1.0:  # the top of the head near the top edge, mostly in
            assert -0.2 * 216 < v[0] < 0.5 * 216
            tops.append(v[0])
    assert np.median(tops) > 0
    fills = np.array(fills)
    assert fills.min() < 1.0 and 0.05 < (fills > 1.6).mean() < 0.5
