"""People placed in a hand-made room: each interaction rests its contact
segments on the right support and nothing penetrates."""

import numpy as np
import pytest
import torch

from humanscene.furniture import make_furniture
from humanscene.synth.furniture import Placed
from humanscene.synth.meshes import face_groups
from humanscene.synth.people import (
    MAX_PENETRATION,
    MIN_NON_COLLISION,
    Placer,
    feasible_interactions,
    sample_shape,
    vertex_groups,
)
from humanscene.synth.room import Room, look_camera


@pytest.fixture(scope="module")
def room():
    """5 x 5 m: a chair facing the camera and a table beside it; the camera by
    the near wall, 1.5 m up, looking across the room."""
    rng = np.random.default_rng(0)
    chair = Placed(make_furniture("chair", rng), -0.6, 1.0, np.pi)
    table = Placed(make_furniture("table", rng), 1.0, 1.2, 0.0)
    room = Room(5.0, 5.0, "dining", [chair, table])
    room.camera = look_camera(np.array([0.0, -2.2, 1.5]), 0.0, np.radians(15), 384, 216)
    return room


def placer(room, anny_body, seed=0) -> Placer:
    return Placer(anny_body, room, np.random.default_rng(seed))


def test_only_interactions_the_room_allows(room, anny_body):
    feasible = feasible_interactions(placer(room, anny_body))
    assert {"stand", "walk", "sit_chair", "touch_table"} <= set(feasible)
    assert not {"sit_sofa", "lie_bed", "sit_bed"} & set(feasible)


def test_a_seated_person_rests_on_the_chair_without_penetrating(room, anny_body):
    people = placer(room, anny_body)
    person = people.place("sit_chair")
    assert person is not None and person.support == 0
    assert person.contact["gluteus"] and person.interaction == "sit_chair"
    distance = people.signed_distance(person.vertices)
    assert distance.min() >= -MAX_PENETRATION
    assert (distance > 0).mean() >= MIN_NON_COLLISION
    seat = room.furniture[0]
    top = seat.furniture.surface("seat").center[2] + seat.furniture.size[2] / 2
    gluteus = person.vertices[people.segments["gluteus"]]
    assert abs(gluteus[:, 2].min() - top) < 0.02  # on the seat, metres


def test_a_standing_person_stands_on_the_floor(room, anny_body):
    people = placer(room, anny_body, seed=1)
    person = people.place("stand")
    assert person is not None and person.support == -1
    soles = person.vertices[people.soles]
    assert abs(soles[:, 2].min()) < 0.01 and person.contact["L_Leg"]
    assert person.vertices[:, 2].min() > -MAX_PENETRATION


def test_bodies_inside_furniture_or_behind_the_camera_are_rejected(room, anny_body):
    people = placer(room, anny_body, seed=2)
    person = people.place("stand")
    chair = room.furniture[0]
    inside = person.vertices - person.transl + [chair.x, chair.y, person.transl[2]]
    assert people._rejection(inside) == "penetration"
    behind = person.vertices - person.transl + [0.0, -3.0, person.transl[2]]
    assert not people._in_view(behind, room.camera)
    assert people._in_view(person.vertices, room.camera)


def test_shapes_are_adult_phenotypes():
    shapes = np.stack([sample_shape(np.random.default_rng(i)) for i in range(50)])
    assert (shapes >= 0).all() and (shapes <= 1).all()
    assert shapes[:, 1].min() >= 0.35  # age: adults
    assert torch.from_numpy(shapes).std(0).min() > 0.05


def test_hair_covers_the_back_and_top_of_the_head_not_the_face(anny_body):
    """Hair is the front/back cue a face gives: it lies behind and above the
    skin-coloured rest of the head (rest pose: z up, facing -y)."""
    groups = vertex_groups(anny_body)
    rest = anny_body.model.template_vertices.reshape(-1, 3).numpy()
    hair = rest[groups["hair"]]
    face = rest[np.setdiff1d(groups["skin"], groups["hair"])]
    face = face[face[:, 2] > hair[:, 2].min()]  # the head, not neck and hands
    assert len(hair) > 500
    assert hair[:, 1].mean() > face[:, 1].mean() + 0.03  # behind
    assert face[:, 1].min() < hair[:, 1].min()  # the nose is not hair
    faces = face_groups(anny_body.faces.numpy(), groups)
    assert len(faces["hair"]) > 0 and sum(map(len, faces.values())) == len(
        anny_body.faces
    )
