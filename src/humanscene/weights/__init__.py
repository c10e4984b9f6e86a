"""The shipped weights, and the compact file format they ship in.

This folder holds the default ObjectNet, HumanNet and LayoutNet
(``objectnet.safetensors``, ``humannet.safetensors``, ``layoutnet.safetensors``;
README.md here says what they are, docs/results.md how they were trained).
Every command that takes a checkpoint uses them when none is given.

Compact format: a safetensors file whose metadata carries the network's config
(``config``) and the format name (``format``). Matrices and convolution kernels
(tensors of two or more dimensions) are stored as int8 with one float16 scale
per output channel (symmetric: ``w = q * scale``, ``scale = max|w| / 127``),
or as float16 in a file packed with ``--float16``; other floating tensors as
float16; integer tensors as they are. Loading turns them back into float32,
so inference runs as with the full checkpoint (docs/results.md gives the
test-room metrics both ways).
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import save
from torch import Tensor

from humanscene.errors import InputError
from humanscene.files import write_atomic

FOLDER = Path(__file__).parent
OBJECT_WEIGHTS = FOLDER / "objectnet.safetensors"
HUMAN_WEIGHTS = FOLDER / "humannet.safetensors"
LAYOUT_WEIGHTS = FOLDER / "layoutnet.safetensors"
FORMAT = "humanscene-int8-v1"
SCALE = ".__scale"


def pack(state_dict: dict[str, Tensor], int8: bool = True) -> dict[str, Tensor]:
    """A state dict in the compact form (see the module docstring); without
    ``int8`` every floating tensor is float16 (for networks whose outputs
    int8 moves too far: LayoutNet's pitch)."""
    out = {}
    for name, value in state_dict.items():
        value = value.detach().cpu().contiguous()
        if int8 and value.is_floating_point() and value.dim() >= 2:
            flat = value.float().reshape(len(value), -1)
            scale = (flat.abs().amax(dim=1) / 127).clamp(1e-7).half()
            q = (flat / scale.float()[:, None]).round().clamp(-127, 127)
            out[name] = q.to(torch.int8).view_as(value)
            out[name + SCALE] = scale
        elif value.is_floating_point():
            out[name] = value.half()
        else:
            out[name] = value
    return out


def unpack(tensors: dict[str, Tensor]) -> dict[str, Tensor]:
    """The float32 state dict of a compact one."""
    out = {}
    for name, value in tensors.items():
        if name.endswith(SCALE):
            continue
        if name + SCALE in tensors:
            scale = tensors[name + SCALE].float()
            shape = (len(value),) + (1,) * (value.dim() - 1)
            out[name] = value.float() * scale.view(shape)
        elif value.is_floating_point():
            out[name] = value.float()
        else:
            out[name] = value
    return out


def save_compact(
    state_dict: dict[str, Tensor], config: dict, path: Path, int8: bool = True
) -> Path:
    """Write ``state_dict`` and its network ``config`` (a dict) compactly."""
    metadata = {"format": FORMAT, "config": json.dumps(config)}
    return write_atomic(path, save(pack(state_dict, int8), metadata=metadata))


def load_compact(path: Path) -> dict:
    """``{"state_dict", "config"}`` of a compact file, like a torch checkpoint's
    (the config as a JSON string); errors name the file."""
    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    except FileNotFoundError:
        raise InputError(f"{path}: no such weights file") from None
    except Exception as error:  # safetensors raises its own errors on bad files
        raise InputError(f"{path}: not a readable weights file ({error})") from None
    if metadata.get("format") != FORMAT or "config" not in metadata:
        raise InputError(
            f"{path}: not a humanscene weights file (format "
            f"{metadata.get('format')!r}, expected {FORMAT!r}); pack a checkpoint "
            "with `humanscene pack`"
        )
    return {"state_dict": unpack(tensors), "config": metadata["config"]}


def shipped(path: Path) -> Path:
    """A shipped weights file, or an error saying how to get a checkpoint."""
    if not path.is_file():
        raise InputError(
            f"{path}: the shipped weights are missing from this install; "
            "reinstall humanscene or pass a checkpoint trained with `humanscene train`"
        )
    return path
