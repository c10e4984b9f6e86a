"""The generated data, measured against what the format and the placement promise."""

import filecmp
import json

import numpy as np
import pytest
import torch

from humanscene.body import load_body_model
from humanscene.cli import main
from humanscene.data import SynthDataset
from humanscene.errors import InputError
from humanscene.furniture import Furniture
from humanscene.geometry.boxes import Box3D
from humanscene.metrics import CollisionScene, contact, non_collision
from humanscene.synth.furniture import Placed
from humanscene.synth.generate import SynthConfig, run_synth, splits


@pytest.fixture(scope="module")
def frames(synth_root):
    return [
        SynthDataset(synth_root, "all")[i]
        for i in range(len(SynthDataset(synth_root, "all")))
    ]


@pytest.fixture(scope="module")
def body():
    return load_body_model("anny")


def room_pieces(frame_path) -> list[Placed]:
    """Every piece of the frame's room, rebuilt from room.json."""
    record = json.loads((frame_path.parent / "room.json").read_text())
    return [
        Placed(
            Furniture.from_params(f["category"], np.array(f["size"]), f["params"]),
            f["x"],
            f["y"],
            f["yaw"],
        )
        for f in record["furniture"]
    ]


def posed(body, human) -> torch.Tensor:
    with torch.no_grad():
        out = body(human.pose[None], human.shape[None], human.transl[None])
    return out.vertices[0].double()


def test_every_person_is_free_of_furniture_and_floor(frames, body):
    for frame in frames:
        parts = Box3D.cat([p.part_boxes() for p in room_pieces(frame.path)])
        vertices = posed(body, frame.scene.humans[0])
        assert float(non_collision(vertices, CollisionScene(boxes=parts))) >= 0.99, (
            frame.path
        )


def test_every_person_touches_its_support(frames, body):
    for frame in frames:
        vertices = posed(body, frame.scene.humans[0])
        support = frame.scene.meta["support_room_index"]
        if support < 0:
            scene = CollisionScene()
        else:
            scene = CollisionScene(
                boxes=room_pieces(frame.path)[support].part_boxes(), floor_z=None
            )
        assert float(contact(vertices, scene)) == 1.0, frame.path


def test_standing_soles_on_the_floor_and_sitting_gluteus_on_the_seat(frames, body):
    kinds = set()
    for frame in frames:
        human = frame.scene.humans[0]
        vertices = posed(body, human)
        kind = frame.scene.meta["interaction_kind"]
        kinds.add(kind)
        if kind in ("stand", "touch"):
            soles = torch.cat([body.segments["L_Leg"], body.segments["R_Leg"]])
            assert abs(float(vertices[soles, 2].min())) <= 0.01
        if kind == "sit":
            piece = room_pieces(frame.path)[frame.scene.meta["support_room_index"]]
            kind_name = "mattress" if human.interaction == "sit_bed" else "seat"
            seat_z = (
                piece.furniture.surface(kind_name).center[2]
                + piece.furniture.size[2] / 2
            )
            assert (
                abs(float(vertices[body.segments["gluteus"], 2].min()) - seat_z) <= 0.02
            )
    assert len(kinds) >= 2  # the tiny dataset already mixes interactions


def test_boxes_match_amodal_masks_and_visible_masks_are_inside(frames):
    for frame in frames:
        scene = frame.scene
        assert len(frame.amodal) == len(scene.objects) + 1
        assert (frame.visible <= frame.amodal).all()
        for box2d, mask in zip(
            [o.box2d for o in scene.objects] + [scene.humans[0].box2d],
            frame.amodal,
            strict=True,
        ):
            ys, xs = torch.nonzero(mask, as_tuple=True)
            from_mask = torch.tensor(
                [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], dtype=torch.float32
            )
            assert (from_mask - box2d).abs().max() <= 2.0, frame.path


def test_frames_hold_what_the_format_promises(frames, synth_root):
    for frame in frames:
        assert frame.image.shape == (216, 384, 3) and frame.image.dtype == torch.uint8
        human = frame.scene.humans[0]
        assert human.body_model == "anny" and human.pose.shape == (24, 3, 3)
        assert human.interaction and set(human.contact) >= {"L_Leg", "gluteus", "back"}
        assert all(o.params["parts"] for o in frame.scene.objects)
    depth = SynthDataset(synth_root, "all", load_depth=True)[0].depth
    assert depth.dtype == torch.float32 and 0.2 < float(depth.median()) < 10
    rooms = splits(SynthConfig(rooms=3, frames_per_room=3, seed=0))
    assert sorted(sum(rooms.values(), [])) == ["room_00000", "room_00001", "room_00002"]
    assert json.loads((synth_root / "splits.json").read_text()) == rooms


def test_same_seed_same_files_and_shards_add_up(tmp_path):
    config = SynthConfig(rooms=2, frames_per_room=2, seed=7, width=160, height=96)
    run_synth(tmp_path / "a", config, progress=False)
    run_synth(tmp_path / "b", config, shard=(1, 2), progress=False)
    run_synth(tmp_path / "b", config, shard=(0, 2), progress=False)  # a sibling shard
    files = sorted(
        p.relative_to(tmp_path / "a")
        for p in (tmp_path / "a").rglob("*")
        if p.is_file()
    )
    assert len(files) == 2 + 2 * (1 + 2 * 5)  # 5 files a frame, with blazepose.npz
    for name in files:
        assert filecmp.cmp(
            tmp_path / "a" / name, tmp_path / "b" / name, shallow=False
        ), name


def test_refuses_a_non_empty_folder_unless_overwrite(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    config = SynthConfig(rooms=1, frames_per_room=1, seed=0, width=96, height=64)
    with pytest.raises(InputError, match="not empty; pass --overwrite"):
        run_synth(tmp_path, config, progress=False)
    assert (
        main(
            ["synth", "--out", str(tmp_path), "--rooms", "1", "--frames-per-room", "1"]
        )
        == 2
    )
    assert "Traceback" not in capsys.readouterr().err
    run_synth(tmp_path, config, overwrite=True, progress=False)
    assert (tmp_path / "room_00000" / "frame_000" / "scene.json").exists()


def test_cli_preview_and_bad_arguments(synth_root, tmp_path, capsys):
    sheet = tmp_path / "sheet.png"
    assert (
        main(["synth", "--preview", str(synth_root), "--preview-out", str(sheet)]) == 0
    )
    from PIL import Image

    assert Image.open(sheet).size == (4 * 384, 3 * 216)  # 9 frames, 4 columns
    assert main(["synth", "--out", str(tmp_path / "x"), "--shard", "3/2"]) == 2
    assert main(["synth", "--preview", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "need 0 <= I < N" in err and "no frames found" in err


def test_outfits_carry_patterns_the_renderer_draws():
    from humanscene.render.renderer import PATTERNS
    from humanscene.synth.meshes import person_outfit

    rng = np.random.default_rng(0)
    outfits = [person_outfit(rng) for _ in range(100)]
    shirts = {o.patterns["torso"][0] for o in outfits}
    assert shirts == {"fabric", "stripes", "checks"}
    for outfit in outfits:
        assert all(name in PATTERNS for name, _ in outfit.patterns.values())
        assert set(outfit.colors) == {"skin", "hair", "torso", "legs", "feet"}


def test_several_people_in_a_frame_stand_apart_and_read_back(tmp_path, body):
    """With people=3, frames hold 1-3 people, each in the masks (after the
    objects), in blazepose.npz and in HumanFrames as an item of its own; no
    two come nearer than the gap; the objects' occlusion masks leave out all."""
    from humanscene.data.frames import HumanFrames, ObjectFrames
    from humanscene.data.synth import read_blazepose, read_masks
    from humanscene.synth.people import PERSON_GAP

    config = SynthConfig(rooms=2, frames_per_room=4, seed=3, width=192, height=108,
                         people=3)  # fmt: skip
    run_synth(tmp_path, config, progress=False)
    data = SynthDataset(tmp_path, "all")
    counts = []
    for i, folder in enumerate(data.frames):
        scene = data.scene(i)
        count = len(scene.humans)
        counts.append(count)
        names = list(np.load(folder / "masks.npz")["names"])
        assert names[len(scene.objects) :] == ["person"] * count
        assert len(read_blazepose(folder / "blazepose.npz")) == count
        bodies = [posed(body, h) for h in scene.humans]
        for a in range(count):
            for b in range(a):
                gap = torch.cdist(bodies[a].float(), bodies[b].float()).min()
                assert gap >= PERSON_GAP - 1e-3
    assert max(counts) >= 2 and min(counts) >= 1
    objects, people = (
        ObjectFrames(tmp_path, "all", body),
        HumanFrames(tmp_path, "all", body),
    )
    assert len(people) == sum(len(s.humans) for s in objects.scenes)
    first = people.people.index(1)  # a second person: their own box and body
    assert torch.equal(
        people[first]["person_box"], people.scenes[first].humans[1].box2d
    )
    crowded = max(range(len(objects)), key=lambda k: len(objects.scenes[k].humans))
    item = objects[crowded]
    folder = objects.data.frames[objects.indices[crowded]]
    scene = objects.scenes[crowded]
    visible, _ = read_masks(
        folder / "masks.npz", len(scene.objects) + len(scene.humans)
    )
    everyone = visible[len(scene.objects) :].any(0)
    assert torch.equal(item["person_mask"], everyone)
    assert not (item["occlusion"] & everyone).any()


def test_an_interrupted_dataset_is_refused_and_a_rerun_finishes_it(tmp_path):
    """room.json comes last: a room without it (Ctrl-C, a full disk) or with a
    frame gone makes the dataset refuse to load, naming the fix; running the
    same command again writes only what is missing."""
    import shutil

    config = SynthConfig(rooms=3, frames_per_room=2, seed=1, width=96, height=64,
                         keypoints=False)  # fmt: skip
    run_synth(tmp_path, config, progress=False)
    (tmp_path / "room_00001" / "room.json").unlink()
    with pytest.raises(InputError, match="1 of 3 rooms of split 'all' are incomplete"):
        SynthDataset(tmp_path, "all")
    summary = run_synth(tmp_path, config, progress=False)
    assert summary["kept"] == 2 and summary["rooms"] == 1
    assert len(SynthDataset(tmp_path, "all")) == 6
    shutil.rmtree(tmp_path / "room_00002" / "frame_001")
    with pytest.raises(InputError, match="first: room_00002"):
        SynthDataset(tmp_path, "all")
    (tmp_path / "splits.json").write_text('{"train": "room_00000"}')
    with pytest.raises(InputError, match="each split must be a list of room names"):
        SynthDataset(tmp_path, "train")
