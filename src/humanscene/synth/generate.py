"""The synthetic dataset writer (``humanscene synth``).

Layout of a dataset folder::

    synth.json                 the settings it was made with
    splits.json                {"train": [rooms], "val": [...], "test": [...]}
    room_00000/room.json       the whole room: size, every piece (box, parts)
    room_00000/frame_000/      rgb.png, depth.png (mm, 16 bit), masks.npz, scene.json,
                               blazepose.npz

``masks.npz`` holds ``visible`` and ``amodal`` (K, H, W) bool masks and
``names`` (K,): the frame's objects in the order of ``scene.json``, then its
people. ``blazepose.npz`` holds what BlazePose (mediapipe) sees of each
person in the rendered image, run in their true box as it is run on photos:
``found`` (P,), ``keypoints`` (P, 33, 3: pixels and visibility), ``world``
(P, 33, 3: metres) and ``mask`` (P, H, W) bool; networks learn from its real
errors. A frame holds one person, or with ``people`` > 1 from one to that
many (the first placed as ever, the others where they fit beside them).
Each frame's camera is the room's static one, or with ``handheld`` a
handheld camera drawn for that frame's first person. Every room
draws its random numbers from ``(seed, room index)``, so a dataset is the
same whatever the sharding, and the same seed gives the same files byte for
byte.
"""

from __future__ import annotations

import io
import json
import shutil
import tempfile
import zipfile
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image
from tqdm import tqdm

from humanscene.body import load_body_model
from humanscene.constants import interaction_kind
from humanscene.data.detect import PoseFinder
from humanscene.data.images import read_rgb
from humanscene.data.synth import SynthDataset, blazepose_arrays
from humanscene.errors import InputError
from humanscene.files import umask, write_atomic
from humanscene.geometry.transforms import projected_box, transform_points
from humanscene.render.renderer import Light, Renderer, View
from humanscene.scene import Camera, Human, Scene, SceneObject
from humanscene.synth.meshes import (
    Outfit,
    face_groups,
    person_meshes,
    person_outfit,
    room_meshes,
)
from humanscene.synth.people import (
    Person,
    Placer,
    feasible_interactions,
    vertex_groups,
)
from humanscene.synth.room import Room, handheld_camera, make_room, place_camera

MANIFEST = "synth.json"
SPLITS = "splits.json"
FORMAT_VERSION = 1
MIN_VISIBLE_PX = 50  # an object enters a frame's scene with this many visible pixels
SPLIT_SHARES = (0.8, 0.1, 0.1)  # train, val, test rooms
ATTEMPTS_PER_INTERACTION = 6  # then the room is taken not to allow it
ATTEMPTS_PER_EXTRA_PERSON = 3  # then a frame's extra person is left out
ROOM_DRAWS = 5  # rooms drawn before giving up on a room index


@dataclass(frozen=True)
class SynthConfig:
    """How a synthetic dataset is made (saved as ``synth.json``).

    Attributes:
        rooms: number of rooms.
        frames_per_room: frames per room, each with the person in a new placement.
        seed: the random seed.
        width, height: image size in pixels.
        handheld: share of frames photographed by a handheld camera
            (:func:`~humanscene.synth.room.handheld_camera`) instead of the
            room's static one; 0 draws no random numbers for it.
        keypoints: run BlazePose on every frame (``blazepose.npz``).
        people: most people in a frame; each frame draws 1..people of them
            (1 draws no random numbers for it).
    """

    rooms: int
    frames_per_room: int
    seed: int
    width: int = 384
    height: int = 216
    handheld: float = 0.0
    keypoints: bool = True
    people: int = 1


@dataclass
class Frame:
    """One rendered frame with its ground truth."""

    scene: Scene
    color: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres
    visible: np.ndarray  # (K, H, W) bool
    amodal: np.ndarray  # (K, H, W) bool
    names: list[str]
    blazepose: dict | None = None  # blazepose.npz's arrays, when BlazePose ran


def room_name(index: int) -> str:
    return f"room_{index:05d}"


def splits(config: SynthConfig) -> dict[str, list[str]]:
    """Rooms per split: a seeded permutation cut 80/10/10, with at least one
    validation and one test room when there are three rooms or more."""
    order = np.random.default_rng([config.seed, 2**31 - 1]).permutation(config.rooms)
    n = config.rooms
    n_val = max(1, round(SPLIT_SHARES[1] * n)) if n >= 3 else 0
    n_test = max(1, round(SPLIT_SHARES[2] * n)) if n >= 3 else 0
    n_train = n - n_val - n_test
    names = [room_name(int(i)) for i in order]
    return {
        "train": sorted(names[:n_train]),
        "val": sorted(names[n_train : n_train + n_val]),
        "test": sorted(names[n_train + n_val :]),
    }


def build_room(config: SynthConfig, index: int, rng: np.random.Generator) -> Room:
    """A room with its camera (re-drawn until the camera finds a free spot)."""
    for _ in range(20):
        room = make_room(rng)
        try:
            room.camera = place_camera(room, rng, config.width, config.height)
        except RuntimeError:
            continue
        return room
    raise RuntimeError(f"room {index}: no room with a free camera spot in 20 draws")


class RoomRenderer:
    """Renders one room's frames: the room's meshes are built once."""

    def __init__(self, room: Room, body, renderer) -> None:
        self.room, self.body, self.renderer = room, body, renderer
        self.meshes = room_meshes(room)
        self.light = Light(room.light, room.ambient, np.asarray(room.light_color))
        self.faces = body.faces.numpy()
        self.face_groups = face_groups(self.faces, vertex_groups(body))

    def frame(
        self,
        people: list[Person],
        outfits: list[Outfit],
        meta: dict,
        camera: Camera | None = None,
    ) -> Frame:
        """The people rendered in the room by ``camera`` (the room's by
        default); one who does not reach into the image is left out."""
        room = self.room
        camera = room.camera if camera is None else camera
        first_id = len(room.furniture)
        person_ids = [first_id + j for j in range(len(people))]
        meshes = list(self.meshes)
        for person, outfit, pid in zip(people, outfits, person_ids, strict=True):
            meshes += person_meshes(person.vertices, self.face_groups, outfit, pid)

        def entering(instance: np.ndarray) -> list[int]:
            """The pieces visible enough to enter the scene, then the people."""
            counts = np.bincount(instance[instance >= 0], minlength=first_id + 1)
            pieces = [i for i in range(first_id) if counts[i] >= MIN_VISIBLE_PX]
            return pieces + person_ids

        view = View.from_camera(camera)
        out = self.renderer.render(meshes, view, self.light, amodal=entering)
        amodal = dict(zip(entering(out.instance), out.amodal, strict=True))
        camera_from_world = camera.camera_from_world.double()
        k = camera.K.double()

        def image_box(vertices: np.ndarray, faces: np.ndarray) -> torch.Tensor | None:
            cam = transform_points(camera_from_world, torch.from_numpy(vertices))
            return projected_box(
                cam, torch.from_numpy(faces), k, camera.width, camera.height
            )

        objects, keep = [], []
        for i, piece in enumerate(room.furniture):
            if i not in amodal:
                continue
            vertices, faces, _ = piece.mesh()
            box2d = image_box(vertices, faces)
            if box2d is None:
                continue
            params = {**piece.furniture.params(), "room_index": i}
            objects.append(
                SceneObject(
                    piece.furniture.category, piece.box(), box2d.float(), params=params
                )
            )
            keep.append(i)
        humans, shown = [], []
        for person, pid in zip(people, person_ids, strict=True):
            human_box = image_box(person.vertices, self.faces)
            if human_box is None and shown:  # an extra person out of the image
                continue
            humans.append(
                Human(
                    "anny",
                    torch.from_numpy(person.pose).float(),
                    torch.from_numpy(person.shape).float(),
                    torch.from_numpy(person.transl).float(),
                    human_box.float(),
                    interaction=person.interaction,
                    contact=person.contact,
                )
            )
            shown.append(pid)
        person = people[0]
        support = keep.index(person.support) if person.support in keep else None
        meta = {
            **meta,
            "interaction_kind": interaction_kind(person.interaction),
            "support": "floor" if person.support < 0 else support,
            "support_room_index": person.support,
        }
        if len(people) > 1:
            meta["people"] = len(humans)
        scene = Scene(camera, objects, humans, image="rgb.png", meta=meta)
        ids = [*keep, *shown]
        visible = np.stack([out.instance == i for i in ids])
        names = [room.furniture[i].furniture.category for i in keep]
        names += ["person"] * len(shown)
        return Frame(
            scene,
            out.color,
            out.depth,
            visible,
            np.stack([amodal[i] for i in ids]),
            names,
        )


def generate_room(
    config: SynthConfig, index: int, body, renderer
) -> tuple[Room, list[Frame], Placer]:
    """All frames of one room, each with the person in another interaction.

    A room where a frame cannot be placed at all is drawn anew (from the same
    random stream, so the result stays deterministic).
    """
    rng = np.random.default_rng([config.seed, index])
    attempts, rejections = 0, Counter()
    for _ in range(ROOM_DRAWS):
        room = build_room(config, index, rng)
        placer = Placer(body, room, rng)
        frames = _room_frames(config, index, room, placer, body, renderer, rng)
        attempts += placer.attempts
        rejections += placer.rejections
        if frames is not None:
            placer.attempts, placer.rejections = attempts, rejections
            return room, frames, placer
    raise RuntimeError(f"room {index}: no placement in {ROOM_DRAWS} rooms")


def _room_frames(
    config, index, room, placer, body, renderer, rng
) -> list[Frame] | None:
    """The room's frames, or None when a frame cannot be placed."""
    room_renderer = RoomRenderer(room, body, renderer)
    options = feasible_interactions(placer)
    order: list[str] = []
    frames = []
    while len(frames) < config.frames_per_room:
        person = None
        while person is None and options:
            if not order:
                order = [str(name) for name in rng.permutation(options)]
            interaction = order.pop()
            person = placer.place(interaction, ATTEMPTS_PER_INTERACTION)
            if person is None:  # this room does not allow it: stop asking
                options.remove(interaction)
                order = [name for name in order if name != interaction]
        if person is None:
            return None
        meta = {
            "room": room_name(index),
            "frame": len(frames),
            "generator": "humanscene.synth",
        }
        camera = None
        if config.handheld > 0 and rng.random() < config.handheld:
            facing = (person.pose[0] @ np.array([0.0, -1.0, 0.0]))[:2]
            camera = handheld_camera(
                room, person.vertices, facing, rng, config.width, config.height
            )
        meta["camera"] = "static" if camera is None else "handheld"
        people = [person]
        if config.people > 1:
            wanted = int(rng.integers(1, config.people + 1))
            people += _more_people(placer, person, options, wanted - 1, camera, rng)
        outfits = [person_outfit(rng) for _ in people]
        frames.append(room_renderer.frame(people, outfits, meta, camera))
    return frames


def _more_people(placer, first, options, count, camera, rng) -> list[Person]:
    """Up to ``count`` more people in the frame of ``first``: each clear of
    the others and in view of ``camera`` (the room's when None); a person
    that does not fit in a few attempts is left out."""
    placer.others = [first.vertices]  # whom each new one must keep clear of
    out = []
    try:
        for _ in range(count):
            interaction = str(rng.choice(options))
            person = placer.place(interaction, ATTEMPTS_PER_EXTRA_PERSON, camera)
            if person is not None:
                placer.others.append(person.vertices)
                out.append(person)
    finally:
        placer.others = []
    return out


# ---------------------------------------------------------------- writing


def save_npz(path: Path, **arrays: np.ndarray) -> None:
    """``np.savez_compressed`` with fixed zip timestamps: equal data, equal bytes."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(
        buffer, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1
    ) as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w") as f:
                np.lib.format.write_array(f, np.asanyarray(array), allow_pickle=False)
    write_atomic(path, buffer.getvalue())


def write_frame(folder: Path, frame: Frame) -> None:
    """Write a frame folder whole: into a temporary folder, then renamed."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}."))
    try:
        Image.fromarray(frame.color).save(staging / "rgb.png", compress_level=1)
        depth_mm = np.clip(np.round(frame.depth * 1000), 0, 65535).astype(np.uint16)
        Image.fromarray(depth_mm).save(staging / "depth.png", compress_level=1)
        save_npz(
            staging / "masks.npz",
            visible=frame.visible,
            amodal=frame.amodal,
            names=np.array(frame.names),
        )
        frame.scene.save(staging / "scene.json")
        if frame.blazepose is not None:
            save_npz(staging / "blazepose.npz", **frame.blazepose)
        staging.chmod(0o777 & ~umask())
        if folder.exists():
            shutil.rmtree(folder)
        staging.rename(folder)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def see_people(frames: list[Frame], finder: PoseFinder) -> None:
    """BlazePose on each frame's people, inside their true boxes (as on photos)."""
    for frame in frames:
        found = [finder.in_box(frame.color, h.box2d) for h in frame.scene.humans]
        frame.blazepose = blazepose_arrays(found, frame.color.shape[:2])
        if found[0] is None:
            frame.scene.meta["blazepose"] = "not found"


def add_keypoints(root: str | Path, progress: bool = True) -> int:
    """Write ``blazepose.npz`` into every frame of a dataset that lacks it
    (datasets made with ``keypoints=False`` or before it existed); returns
    how many frames it ran on."""
    folders = [
        folder
        for folder in SynthDataset(root, "all").frames
        if not (folder / "blazepose.npz").exists()
    ]
    with PoseFinder() as finder:
        for folder in tqdm(folders, desc="frames", unit="frame", disable=not progress):
            scene = Scene.load(folder / "scene.json")
            image = read_rgb(folder / "rgb.png")
            found = [finder.in_box(image, h.box2d) for h in scene.humans]
            save_npz(
                folder / "blazepose.npz", **blazepose_arrays(found, image.shape[:2])
            )
    return len(folders)


def room_record(room: Room) -> dict:
    """The whole room as JSON: size, colours and every piece."""
    return {
        "width": room.width,
        "depth": room.depth,
        "kind": room.kind,
        "furniture": [
            {
                "category": p.furniture.category,
                "size": p.furniture.size.tolist(),
                "x": p.x,
                "y": p.y,
                "yaw": p.yaw,
                "params": p.furniture.params(),
            }
            for p in room.furniture
        ],
    }


def _check_output(out: Path, config: SynthConfig, overwrite: bool) -> None:
    if not out.exists() or not any(out.iterdir()) or overwrite:
        return
    manifest = out / MANIFEST
    if manifest.exists():
        try:
            existing = json.loads(manifest.read_text()).get("config")
        except json.JSONDecodeError:
            existing = None
        if existing == asdict(config):
            return  # another shard of the same dataset
    raise InputError(
        f"{out} is not empty; pass --overwrite to write into it, or choose an "
        "empty folder"
    )


def parse_shard(text: str | None) -> tuple[int, int]:
    """``"I/N"`` -> (I, N), with 0 <= I < N."""
    if text is None:
        return 0, 1
    try:
        index, count = (int(v) for v in text.split("/"))
    except ValueError:
        raise InputError(
            f"--shard must look like I/N (e.g. 0/4); got {text!r}"
        ) from None
    if not 0 <= index < count:
        raise InputError(f"--shard {text}: need 0 <= I < N")
    return index, count


def run_synth(
    out: str | Path,
    config: SynthConfig,
    shard: tuple[int, int] = (0, 1),
    overwrite: bool = False,
    progress: bool = True,
) -> dict:
    """Write the rooms of one shard (room % N == I) of a synthetic dataset.

    A room is complete once its ``room.json`` is written, after its frames;
    rooms complete from an earlier run of the same settings are kept (an
    interrupted run resumes), unless ``overwrite``.

    Returns:
        Counts: ``frames``, ``rooms``, ``attempts``, ``rejections`` (by reason),
        ``kept`` (rooms already complete).
    """
    if config.rooms < 1 or config.frames_per_room < 1 or config.people < 1:
        raise InputError("--rooms, --frames-per-room and --people must be at least 1")
    if not (32 <= config.width <= 4096 and 32 <= config.height <= 4096):
        raise InputError(
            f"--size {config.width}x{config.height}: each side must be 32..4096"
        )
    out = Path(out)
    _check_output(out, config, overwrite)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(
        out / MANIFEST,
        json.dumps({"format": FORMAT_VERSION, "config": asdict(config)}, indent=1),
    )
    write_atomic(out / SPLITS, json.dumps(splits(config), indent=1))
    body = load_body_model("anny")
    renderer = Renderer(config.width, config.height)
    finder = PoseFinder() if config.keypoints else None
    index, count = shard
    rooms = range(index, config.rooms, count)
    summary = {"rooms": 0, "frames": 0, "attempts": 0, "rejections": {}}
    for r in tqdm(rooms, desc="rooms", unit="room", disable=not progress):
        folder = out / room_name(r)
        if (folder / "room.json").exists() and not overwrite:
            summary["kept"] = summary.get("kept", 0) + 1
            continue  # finished by an earlier run: room.json comes last
        room, frames, placer = generate_room(config, r, body, renderer)
        if finder is not None:
            see_people(frames, finder)
        folder.mkdir(parents=True, exist_ok=True)
        for j, frame in enumerate(frames):
            write_frame(folder / f"frame_{j:03d}", frame)
        record = {**room_record(room), "frames": len(frames)}
        write_atomic(folder / "room.json", json.dumps(record))
        summary["rooms"] += 1
        summary["frames"] += len(frames)
        summary["attempts"] += placer.attempts
        for reason, n in placer.rejections.items():
            summary["rejections"][reason] = summary["rejections"].get(reason, 0) + n
    return summary
