"""Network files: the weights with the config that built the network, in one
file read without running code (``torch.load(weights_only=True)``, or the
compact ``.safetensors`` format of :mod:`humanscene.weights`)."""

from __future__ import annotations

import contextlib
import io
import json
from collections.abc import Callable
from pathlib import Path

import torch
from torch import nn

from humanscene.config import (
    HumanNetConfig,
    LayoutNetConfig,
    ObjectNetConfig,
    saved_config,
    to_dict,
)
from humanscene.errors import InputError
from humanscene.files import read_torch_file, write_atomic
from humanscene.models.human_net import HumanNet, build_human_net
from humanscene.models.layout_net import LayoutNet, build_layout_net
from humanscene.models.object_net import ObjectNet, build_object_net
from humanscene.weights import (
    HUMAN_WEIGHTS,
    LAYOUT_WEIGHTS,
    OBJECT_WEIGHTS,
    load_compact,
    shipped,
)


def save_network(net: nn.Module, config, path: str | Path) -> Path:
    """Weights and the network's config in one file, loadable with ``weights_only``."""
    buffer = io.BytesIO()
    torch.save(
        {"state_dict": net.state_dict(), "config": json.dumps(to_dict(config))}, buffer
    )
    return write_atomic(path, buffer.getvalue())


def _network_file(path: Path) -> dict:
    """``{"state_dict", "config"}`` of a ``.pt`` or packed ``.safetensors`` file."""
    return (
        load_compact(path) if path.suffix == ".safetensors" else read_torch_file(path)
    )


# torch.nn.init's random initialisations, which module constructors call
RANDOM_INITS = ("uniform_", "normal_", "trunc_normal_", "kaiming_uniform_",
                "kaiming_normal_", "xavier_uniform_", "xavier_normal_")  # fmt: skip


@contextlib.contextmanager
def random_init_skipped():
    """Module constructors leave their weights as allocated (``torch.nn.init``'s
    random initialisations do nothing), for a network whose every weight a
    strict ``load_state_dict`` then replaces: a few tenths of a second of
    the shipped networks' loading (transformers' ``no_init_weights`` does the
    same). Weights copied from a package in a constructor (the trunks'
    ImageNet ones) still are."""
    saved = {name: getattr(nn.init, name) for name in RANDOM_INITS}
    try:
        for name in RANDOM_INITS:
            setattr(nn.init, name, lambda tensor, *args, **kwargs: tensor)
        yield
    finally:
        for name, function in saved.items():
            setattr(nn.init, name, function)


def load_network(path: str | Path, config_cls, build: Callable, what: str):
    """A network saved by :func:`save_network` (or packed compactly):
    ``build(config)`` makes it (without random initialisation:
    :func:`random_init_skipped`), then the weights are loaded, strictly.
    Errors name the file."""
    path = Path(path)
    data = _network_file(path)
    try:
        with random_init_skipped():
            net = build(saved_config(config_cls, json.loads(data["config"])))
        net.load_state_dict(data["state_dict"])
    except (
        KeyError,
        TypeError,
        RuntimeError,
        ValueError,
        InputError,
        json.JSONDecodeError,
    ) as error:
        raise InputError(
            f"{path}: not a {what} checkpoint of this humanscene ({error})"
        ) from None
    state = net.state_dict().values()
    if not all(torch.isfinite(t).all() for t in state if t.is_floating_point()):
        raise InputError(
            f"{path}: its weights hold NaN or infinity (a diverged or damaged "
            "run); retrain, or pass another checkpoint"
        )
    return net.eval()


# heads a network may gain in fine-tuning (HumanNet's contact head)
NEW_HEADS = ("contact.",)


def load_weights_into(net: nn.Module, path: str | Path) -> nn.Module:
    """``net`` with the weights of the network file ``path`` (fine-tuning's
    start); the file must hold the same architecture, but for heads it lacks
    (``NEW_HEADS``), which keep their initialisation. Errors name the file."""
    path = Path(path)
    data = _network_file(path)
    try:
        missing, unexpected = net.load_state_dict(data["state_dict"], strict=False)
        missing = [k for k in missing if not k.startswith(NEW_HEADS)]
        if missing or unexpected:
            raise KeyError(f"missing {missing[:5]}, unexpected {unexpected[:5]}")
    except (KeyError, TypeError, RuntimeError, ValueError) as error:
        raise InputError(
            f"{path}: its weights do not fit the configured network (set the "
            f"model settings it was trained with; {str(error)[:300]})"
        ) from None
    return net


def load_object_net(path: str | Path | None = None) -> ObjectNet:
    """An ObjectNet saved with its config; the shipped weights when ``path`` is None."""
    path = shipped(OBJECT_WEIGHTS) if path is None else path
    return load_network(path, ObjectNetConfig, build_object_net, "ObjectNet")


def load_human_net(path: str | Path | None = None) -> HumanNet:
    """A HumanNet saved with its config; the shipped weights when ``path`` is None."""
    path = shipped(HUMAN_WEIGHTS) if path is None else path
    return load_network(path, HumanNetConfig, build_human_net, "HumanNet")


def load_layout_net(path: str | Path | None = None) -> LayoutNet:
    """A LayoutNet saved with its config; the shipped weights when ``path`` is None."""
    path = shipped(LAYOUT_WEIGHTS) if path is None else path
    return load_network(path, LayoutNetConfig, build_layout_net, "LayoutNet")
