"""A dataset split as network inputs: one dict per frame, batches of frames,
and their loaders (for training and for evaluating one network).

:class:`ObjectFrames` gives a frame's image, its objects' 2D boxes,
categories, occlusion masks, camera and true 3D boxes, and its person's
true contact-segment boxes (for the graph discriminator); :class:`HumanFrames`
adds the person's box, body, interaction kind and what BlazePose saw of them
(``blazepose.npz``; zeros where a frame has none); :class:`LayoutFrames`
gives the whole image, the camera and the room's size.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor

from humanscene.body.segments import person_segment_boxes
from humanscene.constants import CONTACT_SEGMENTS, WALL_HEIGHT, interaction_kind
from humanscene.data.crops import image_tensor, occlusion_masks
from humanscene.data.detect import estimate_tensors
from humanscene.data.detections import category_ids
from humanscene.data.images import read_rgb
from humanscene.data.synth import SynthDataset, read_blazepose, read_masks
from humanscene.errors import InputError
from humanscene.geometry.boxes import Box3D


@dataclass
class ObjectBatch:
    """The objects of B frames, ready for ObjectNet.

    ``frames`` maps each of the K objects to its frame; camera tensors are per
    object; ``human`` holds each frame's 7 contact-segment boxes (B, 7).
    """

    images: Tensor  # (B, 3, H, W) in [0, 1]
    boxes2d: Tensor  # (K, 4)
    categories: Tensor  # (K,)
    frames: Tensor  # (K,)
    occlusion: Tensor  # (K, H, W) bool
    K: Tensor  # (K, 3, 3)
    world_from_camera: Tensor  # (K, 4, 4)
    gt: Box3D  # (K,)
    human: Box3D  # (B, 7)
    person_masks: Tensor  # (B, H, W) bool, the visible person; (B, 0, 0) unread
    parts: Box3D | None = None  # (B, P) each frame's true furniture parts, padded

    def to(self, device) -> ObjectBatch:
        tensors = ("images", "boxes2d", "categories", "frames", "occlusion", "K")
        return ObjectBatch(
            *(getattr(self, name).to(device) for name in tensors),
            self.world_from_camera.to(device),
            self.gt.to(device),
            self.human.to(device),
            self.person_masks.to(device),
            None if self.parts is None else self.parts.to(device),
        )


@dataclass
class HumanBatch:
    """B frames with one person each, and the frames' objects."""

    objects: ObjectBatch
    person_boxes: Tensor  # (B, 4)
    K: Tensor  # (B, 3, 3)
    world_from_camera: Tensor  # (B, 4, 4)
    pose: Tensor  # (B, J, 3, 3) world frame
    shape: Tensor  # (B, S)
    transl: Tensor  # (B, 3) world root
    kinds: list[str]
    keypoints: Tensor  # (B, 33, 3) BlazePose's, pixels and visibility (0: none)
    world: Tensor  # (B, 33, 3) its world landmarks, metres
    masks: Tensor  # (B, H, W) bool, its person masks
    contact: Tensor  # (B, 7) 1 touching, 0 not, -1 unknown (CONTACT_SEGMENTS)

    TENSORS = ("person_boxes", "K", "world_from_camera", "pose", "shape", "transl")

    def to(self, device) -> HumanBatch:
        return HumanBatch(
            self.objects.to(device),
            *(getattr(self, n).to(device) for n in self.TENSORS),
            self.kinds,
            *(getattr(self, n).to(device) for n in ("keypoints", "world", "masks")),
            self.contact.to(device),
        )

    def seen(self) -> dict:
        """BlazePose's inputs, as ``human_net_inputs`` takes them."""
        return {"keypoints": self.keypoints, "world": self.world, "masks": self.masks}


class ObjectFrames(torch.utils.data.Dataset):
    """A split of a humanscene dataset as ObjectNet inputs (one dict per frame).

    Frames without objects or without exactly one person are left out. The
    person's contact-segment boxes come from the true body and are computed
    once here. ``occlusion=False`` skips reading the masks (an empty
    (K, 0, 0) tensor stands in).
    """

    def __init__(
        self,
        root,
        split: str,
        body,
        segment_method: str = "plane",
        occlusion: bool = True,
    ) -> None:
        self.occlusion = occlusion
        self.data = SynthDataset(root, split)
        scenes = [self.data.scene(i) for i in range(len(self.data))]
        keep = [i for i, s in enumerate(scenes) if s.objects and s.humans]
        self.indices, self.scenes = keep, [scenes[i] for i in keep]
        self.people = [0] * len(keep)  # the person of each item (its graph's)
        self.human = person_segment_boxes(self.scenes, body, segment_method)

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> dict:
        scene = self.scenes[i]
        folder = self.data.frames[self.indices[i]]
        count = len(scene.objects)
        if self.occlusion:
            masks = read_masks(folder / "masks.npz", count + len(scene.humans))
            person_mask = masks[0][count:].any(dim=0)  # everyone's visible mask
            occlusion = occlusion_masks(masks[1][:count], person_mask)
        else:
            occlusion = torch.zeros(count, 0, 0, dtype=torch.bool)
            person_mask = torch.zeros(0, 0, dtype=torch.bool)
        return {
            "image": image_tensor(
                torch.from_numpy(read_rgb(folder / "rgb.png").copy())
            ),
            "boxes2d": torch.stack([o.box2d for o in scene.objects]),
            "categories": category_ids([o.category for o in scene.objects]),
            "occlusion": occlusion,
            "person_mask": person_mask,
            "K": scene.camera.K,
            "world_from_camera": scene.camera.world_from_camera,
            "gt": Box3D.stack([o.box for o in scene.objects]),
            "human": self.human[i],
            "parts": scene_parts(scene.objects),
        }


class HumanFrames(ObjectFrames):
    """A split as HumanNet inputs: ObjectNet's frame dict (without occlusion
    masks) plus the person's box, body parameters and interaction kind."""

    def __init__(self, root, split: str, body, segment_method: str = "plane") -> None:
        super().__init__(root, split, body, segment_method, occlusion=False)
        # one item per person: a frame's lists repeat for its second person on
        pairs = [
            (i, p) for i, s in enumerate(self.scenes) for p in range(len(s.humans))
        ]
        extra = [(i, p) for i, p in pairs if p > 0]
        if extra:
            more = person_segment_boxes(
                [self.scenes[i] for i, _ in extra], body, segment_method,
                [p for _, p in extra],
            )  # fmt: skip
            boxes = dict(zip(extra, more, strict=True))
            self.human = [self.human[i] if p == 0 else boxes[i, p] for i, p in pairs]
            self.indices = [self.indices[i] for i, _ in pairs]
            self.scenes = [self.scenes[i] for i, _ in pairs]
            self.people = [p for _, p in pairs]
        self.root = root
        self.without_blazepose = sum(
            not (self.data.frames[k] / "blazepose.npz").exists() for k in self.indices
        )

    def require_blazepose(self) -> None:
        """Raise unless every frame has ``blazepose.npz`` (a network reads it)."""
        if self.without_blazepose:
            raise InputError(
                f"{self.root}: {self.without_blazepose} of {len(self)} frames have "
                "no blazepose.npz, which this HumanNet reads; run `humanscene "
                f"synth --add-keypoints {self.root}`"
            )

    def __getitem__(self, i: int) -> dict:
        item = super().__getitem__(i)
        person = self.scenes[i].humans[self.people[i]]
        item.update(
            person_box=person.box2d,
            pose=person.pose,
            shape=person.shape,
            transl=person.transl,
            kind=interaction_kind(person.interaction),
            contact=contact_targets(person.contact),
        )
        path = self.data.frames[self.indices[i]] / "blazepose.npz"
        seen = read_blazepose(path)[self.people[i]] if path.exists() else None
        tensors = estimate_tensors([seen], *item["image"].shape[-2:])
        item.update({name: value[0] for name, value in tensors.items()})
        return item


def contact_targets(contact: dict[str, bool] | None) -> Tensor:
    """(7,) per contact segment: 1 touching, 0 not, -1 where not recorded."""
    contact = contact or {}
    return torch.tensor(
        [float(contact[name]) if name in contact else -1.0 for name in CONTACT_SEGMENTS]
    )


def scene_parts(objects) -> Box3D:
    """(K,) float32 world boxes of the objects' parts (an object without
    parts: its box)."""
    parts = [o.part_boxes() for o in objects]
    parts = [
        o.box.to(torch.float64)[None] if p is None else p
        for o, p in zip(objects, parts, strict=True)
    ]
    return Box3D.cat(parts).to(torch.float32)


FAR = 1e4  # metres: where padding parts sit, beyond any body


def padded_parts(parts: list[Box3D]) -> Box3D:
    """(B, P) boxes of B frames' parts (K_b,), padded with tiny boxes ``FAR``
    above the floor (they are never the nearest surface)."""
    longest = max([len(p) for p in parts] + [1])
    center = torch.zeros(len(parts), longest, 3)
    center[..., 2] = FAR
    size = torch.full((len(parts), longest, 3), 1e-3)
    rotation = torch.eye(3).repeat(len(parts), longest, 1, 1)
    for b, part in enumerate(parts):
        k = len(part)
        center[b, :k], size[b, :k] = part.center, part.size
        rotation[b, :k] = part.rotation
    return Box3D(center, size, rotation)


def collate_objects(frames: list[dict]) -> ObjectBatch:
    """An :class:`ObjectBatch` of :class:`ObjectFrames` items."""
    counts = [len(f["boxes2d"]) for f in frames]
    pairs = list(zip(frames, counts, strict=True))
    return ObjectBatch(
        images=torch.stack([f["image"] for f in frames]),
        boxes2d=torch.cat([f["boxes2d"] for f in frames]),
        categories=torch.cat([f["categories"] for f in frames]),
        frames=torch.repeat_interleave(torch.arange(len(frames)), torch.tensor(counts)),
        occlusion=torch.cat([f["occlusion"] for f in frames]),
        K=torch.cat([f["K"].expand(n, 3, 3) for f, n in pairs]),
        world_from_camera=torch.cat(
            [f["world_from_camera"].expand(n, 4, 4) for f, n in pairs]
        ),
        gt=Box3D.cat([f["gt"] for f in frames]),
        human=Box3D.stack([f["human"] for f in frames]),
        person_masks=torch.stack([f["person_mask"] for f in frames]),
        parts=padded_parts([f["parts"] for f in frames]),
    )


def collate_people(frames: list[dict]) -> HumanBatch:
    """A :class:`HumanBatch` of :class:`HumanFrames` items."""
    return HumanBatch(
        objects=collate_objects(frames),
        person_boxes=torch.stack([f["person_box"] for f in frames]),
        K=torch.stack([f["K"] for f in frames]),
        world_from_camera=torch.stack([f["world_from_camera"] for f in frames]),
        pose=torch.stack([f["pose"] for f in frames]),
        shape=torch.stack([f["shape"] for f in frames]),
        transl=torch.stack([f["transl"] for f in frames]),
        kinds=[f["kind"] for f in frames],
        keypoints=torch.stack([f["keypoints"] for f in frames]),
        world=torch.stack([f["world"] for f in frames]),
        masks=torch.stack([f["masks"] for f in frames]),
        contact=torch.stack([f["contact"] for f in frames]),
    )


@dataclass
class LayoutBatch:
    """B whole frames with their cameras and rooms, for LayoutNet."""

    images: Tensor  # (B, 3, H, W) in [0, 1]
    K: Tensor  # (B, 3, 3)
    world_from_camera: Tensor  # (B, 4, 4)
    rooms: Tensor  # (B, 3) width, depth, height of the room (centred, axis-aligned)

    def to(self, device) -> LayoutBatch:
        return LayoutBatch(*(getattr(self, f).to(device) for f in vars(self)))


class LayoutFrames(torch.utils.data.Dataset):
    """A split's frames as LayoutNet inputs: the image, the camera and the
    room's size (``room.json`` beside the frames; walls ``WALL_HEIGHT`` high).
    ``body`` and ``segment_method`` are taken for the training recipe's sake."""

    def __init__(self, root, split: str, body=None, segment_method=None) -> None:
        self.data = SynthDataset(root, split)
        self.scenes = [self.data.scene(i) for i in range(len(self.data))]
        sizes = {
            folder: _room_size(folder)
            for folder in {f.parent for f in self.data.frames}
        }
        self.rooms = [sizes[folder.parent] for folder in self.data.frames]

    def __len__(self) -> int:
        return len(self.scenes)

    def __getitem__(self, i: int) -> dict:
        folder, camera = self.data.frames[i], self.scenes[i].camera
        image = torch.from_numpy(read_rgb(folder / "rgb.png").copy())
        return {
            "image": image_tensor(image),
            "K": camera.K,
            "world_from_camera": camera.world_from_camera,
            "room": torch.tensor(self.rooms[i], dtype=torch.float32),
        }


def _room_size(room: Path) -> list[float]:
    """A room folder's width, depth and wall height (``room.json``)."""
    path = room / "room.json"
    try:
        record = json.loads(path.read_text())
        return [record["width"], record["depth"], WALL_HEIGHT]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InputError(f"{path}: no readable room size ({error})") from None


def collate_layout(frames: list[dict]) -> LayoutBatch:
    """A :class:`LayoutBatch` of :class:`LayoutFrames` items."""
    return LayoutBatch(
        *(torch.stack([f[k] for f in frames]) for k in ("image", "K",
          "world_from_camera", "room"))
    )  # fmt: skip


def process_ranks() -> tuple[int, int]:
    """(this process's rank, the number of processes): torch.distributed's,
    once Lightning's DDP has set it up, else (0, 1)."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        return torch.distributed.get_rank(), torch.distributed.get_world_size()
    return 0, 1


class EpochShuffle(torch.utils.data.Sampler):
    """A new order each epoch, drawn from ``(seed, epoch)`` alone, so a run
    resumed at epoch k sees the order an uninterrupted one does (Lightning
    calls ``set_epoch``). With ``shard``, each of several processes takes
    every n-th frame of that order (padded to a multiple of n by its start),
    so n processes with batch B/n step through the batches one process with
    batch B does; ``shuffle=False`` keeps the frames' order."""

    def __init__(self, count: int, seed: int, shuffle: bool = True, shard=False):
        self.count, self.seed, self.epoch = count, seed, 0
        self.shuffle, self.shard = shuffle, shard

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def _ranks(self) -> tuple[int, int]:
        return process_ranks() if self.shard else (0, 1)

    def __len__(self) -> int:
        return -(-self.count // self._ranks()[1])

    def __iter__(self):
        rank, world = self._ranks()
        order = torch.arange(self.count)
        if self.shuffle:
            generator = torch.Generator().manual_seed(
                self.seed * 1_000_003 + self.epoch
            )
            order = torch.randperm(self.count, generator=generator)
        padded = order[torch.arange(len(self) * world) % max(self.count, 1)]
        return iter(padded[rank::world].tolist())


class ConcatFrames(torch.utils.data.ConcatDataset):
    """The same split of several datasets, one after the other, as one set of
    frames of their kind (``train --data A --data B``)."""

    def __init__(self, parts: list) -> None:
        super().__init__(parts)
        self.kind = type(parts[0])
        self.root = ", ".join(str(part.data.root) for part in parts)

    @property
    def scenes(self) -> list:
        return [scene for part in self.datasets for scene in part.scenes]

    def require_blazepose(self) -> None:
        for part in self.datasets:
            part.require_blazepose()


def split_frames(kind: type, roots, split: str, *args) -> ObjectFrames | ConcatFrames:
    """``kind(root, split, *args)`` for one dataset folder, or the
    :class:`ConcatFrames` of several."""
    roots = [roots] if isinstance(roots, (str, Path)) else list(roots)
    parts = [kind(root, split, *args) for root in roots]
    return parts[0] if len(parts) == 1 else ConcatFrames(parts)


def frame_loader(
    frames: ObjectFrames | ConcatFrames,
    batch: int,
    shuffle: bool = False,
    seed: int = 0,
    shard: bool = False,
) -> torch.utils.data.DataLoader:
    """Batches of :class:`ObjectFrames`, :class:`HumanFrames` or
    :class:`LayoutFrames` (collated to their batch type), in order or
    shuffled by :class:`EpochShuffle`; with ``shard``, this process's share
    of them (training across processes)."""
    kind = frames.kind if isinstance(frames, ConcatFrames) else type(frames)
    collate = collate_people if issubclass(kind, HumanFrames) else collate_objects
    if issubclass(kind, LayoutFrames):
        collate = collate_layout
    sampler = None
    if shuffle or shard:
        sampler = EpochShuffle(len(frames), seed, shuffle, shard)
    return torch.utils.data.DataLoader(
        frames, batch_size=batch, sampler=sampler, collate_fn=collate
    )
