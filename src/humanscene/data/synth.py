"""Reader for humanscene's own dataset format (what ``humanscene synth`` writes)."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from humanscene.constants import BLAZEPOSE_LANDMARKS
from humanscene.data.detect import PoseEstimate, estimate_tensors
from humanscene.data.images import read_depth_mm, read_rgb
from humanscene.errors import InputError
from humanscene.scene import Scene

SPLIT_NAMES = ("train", "val", "test")


@dataclass
class FrameSample:
    """One frame of a dataset.

    Attributes:
        image: (H, W, 3) uint8.
        depth: (H, W) float32 metres (0 where unknown), or None.
        visible: (K, H, W) bool instance masks: ``scene.objects``, then the
            person; None when the dataset has no masks.
        amodal: (K, H, W) bool, each instance on its own.
        scene: the ground truth.
        path: the frame folder.
    """

    image: Tensor
    depth: Tensor | None
    visible: Tensor | None
    amodal: Tensor | None
    scene: Scene
    path: Path


def read_masks(path: Path, count: int) -> tuple[Tensor, Tensor]:
    """``masks.npz``: visible and amodal (K, H, W) masks for K instances."""
    try:
        with np.load(path, allow_pickle=False) as data:
            visible, amodal = data["visible"], data["amodal"]
    except FileNotFoundError:
        raise InputError(f"{path}: no such masks file") from None
    except (KeyError, ValueError, OSError, zipfile.BadZipFile) as error:
        raise InputError(
            f"{path}: not a masks file with 'visible' and 'amodal' arrays ({error})"
        ) from None
    if visible.shape != amodal.shape or len(visible) != count:
        raise InputError(
            f"{path}: expected {count} visible and amodal masks (objects, then the "
            f"people); got {visible.shape} and {amodal.shape}"
        )
    return torch.from_numpy(visible.astype(bool)), torch.from_numpy(amodal.astype(bool))


def blazepose_arrays(
    estimates: list[PoseEstimate | None], shape: tuple[int, int]
) -> dict:
    """``blazepose.npz``'s arrays for a frame's P people: ``found`` (P,),
    ``keypoints`` and ``world`` (P, 33, 3), ``mask`` (P, H, W) bool (zeros and
    ``found`` False where BlazePose found nobody)."""
    tensors = estimate_tensors(estimates, *shape)
    return {
        "found": np.array([e is not None for e in estimates]),
        "keypoints": tensors["keypoints"].numpy(),
        "world": tensors["world"].numpy(),
        "mask": tensors["masks"].numpy(),
    }


def read_blazepose(path: Path) -> list[PoseEstimate | None]:
    """A frame's ``blazepose.npz`` (written by ``humanscene synth``): what
    BlazePose saw of each of its people, None where it found nobody. Files
    of one person without the leading axis (an earlier layout) are read too."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = [data[k] for k in ("found", "keypoints", "world", "mask")]
    except FileNotFoundError:
        raise InputError(
            f"{path}: no such file; run `humanscene synth --add-keypoints "
            f"{path.parent.parent.parent}` to add BlazePose's keypoints"
        ) from None
    except (KeyError, ValueError, OSError, zipfile.BadZipFile) as error:
        raise InputError(f"{path}: not a blazepose.npz file ({error})") from None
    found, keypoints, world, mask = arrays
    if found.ndim == 0:  # one person, no leading axis
        found, keypoints, world, mask = (a[None] for a in arrays)
    count = len(found)
    shape = (count, BLAZEPOSE_LANDMARKS, 3)
    if keypoints.shape != shape or world.shape != shape or mask.shape[:1] != (count,):
        raise InputError(
            f"{path}: expected (P, 33, 3) keypoints and world, (P, H, W) masks"
        )
    return [
        PoseEstimate(
            torch.from_numpy(keypoints[p].astype(np.float32)),
            torch.from_numpy(world[p].astype(np.float32)),
            torch.from_numpy(mask[p].astype(bool)),
        )
        if found[p]
        else None
        for p in range(count)
    ]


def check_complete(root: Path, rooms: list, split: str) -> None:
    """Every listed room is complete: its ``room.json`` (written last) is there,
    and, where it counts them, all its frames; else an error saying how many
    are not and how to finish them."""
    broken = []
    for room in rooms:
        try:
            record = json.loads((root / room / "room.json").read_text())
        except (OSError, ValueError):
            broken.append(room)
            continue
        count = record.get("frames") if isinstance(record, dict) else None
        if count is not None:
            found = len(list((root / room).glob("frame_*/scene.json")))
            if found != count:
                broken.append(room)
    if broken:
        raise InputError(
            f"{root}: {len(broken)} of {len(rooms)} rooms of split {split!r} are "
            f"incomplete or missing (first: {broken[0]}); was `humanscene synth` "
            "interrupted? Run the same command again to finish them"
        )


class SynthDataset(torch.utils.data.Dataset):
    """The frames of one split of a humanscene dataset folder.

    Args:
        root: the dataset folder (holding ``splits.json``).
        split: ``"train"``, ``"val"``, ``"test"`` or ``"all"``.
        load_depth: also read ``depth.png``.
    """

    def __init__(
        self, root: str | Path, split: str = "train", load_depth: bool = False
    ) -> None:
        self.root = Path(root)
        self.load_depth = load_depth
        splits_path = self.root / "splits.json"
        try:
            splits = json.loads(splits_path.read_text())
        except FileNotFoundError:
            raise InputError(
                f"{self.root}: no splits.json; is this a dataset made by "
                "humanscene synth?"
            ) from None
        except json.JSONDecodeError as error:
            raise InputError(f"{splits_path}: not valid JSON ({error.msg})") from None
        lists = splits.values() if isinstance(splits, dict) else [None]
        if not all(isinstance(v, list) and all(isinstance(r, str) for r in v)
                   for v in lists):  # fmt: skip
            raise InputError(f"{splits_path}: each split must be a list of room names")
        if split == "all":
            rooms = [r for name in SPLIT_NAMES for r in splits.get(name, [])]
        elif split in SPLIT_NAMES:
            rooms = splits.get(split, [])
        else:
            raise InputError(
                f"split must be one of {SPLIT_NAMES + ('all',)}; got {split!r}"
            )
        check_complete(self.root, rooms, split)
        self.frames = sorted(
            folder.parent
            for room in rooms
            for folder in (self.root / room).glob("frame_*/scene.json")
        )
        if not self.frames:
            raise InputError(
                f"{self.root}: split {split!r} has no frames "
                f"(rooms listed: {len(rooms)}); "
                "was the dataset written completely?"
            )

    def __len__(self) -> int:
        return len(self.frames)

    def scene(self, index: int) -> Scene:
        """Only the ground-truth Scene of a frame (no image or masks read)."""
        return Scene.load(self.frames[index] / "scene.json")

    def __getitem__(self, index: int) -> FrameSample:
        folder = self.frames[index]
        scene = self.scene(index)
        image = torch.from_numpy(read_rgb(folder / "rgb.png").copy())
        if tuple(image.shape[:2]) != (scene.camera.height, scene.camera.width):
            raise InputError(
                f"{folder / 'rgb.png'}: image is {image.shape[1]}x{image.shape[0]}, "
                "the "
                f"camera {scene.camera.width}x{scene.camera.height}"
            )
        depth = None
        if self.load_depth:
            depth = torch.from_numpy(read_depth_mm(folder / "depth.png"))
        visible, amodal = read_masks(
            folder / "masks.npz", len(scene.objects) + len(scene.humans)
        )
        return FrameSample(image, depth, visible, amodal, scene, folder)
