"""File helpers shared by every writer: outputs appear whole or not at all."""

from __future__ import annotations

import os
import pickle
import tempfile
from pathlib import Path

import torch

from humanscene.errors import InputError


def write_atomic(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder.

    The file appears under its name only once complete (``os.replace``), so a
    crash never leaves a half-written output. Parent folders are created.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode() if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
        os.chmod(tmp, 0o666 & ~umask())
        os.replace(tmp, path)
    except BaseException as error:
        Path(tmp).unlink(missing_ok=True)
        _name_the_file(error, path)
        raise
    return path


def _name_the_file(error: BaseException, path: Path) -> None:
    """An OSError from writing through a descriptor (a full disk) names no
    file; give it the one being written."""
    if isinstance(error, OSError) and error.strerror and error.filename is None:
        error.filename = str(path)


def write_all_atomic(
    folder: str | os.PathLike, files: dict[str, bytes | str]
) -> list[Path]:
    """Write several files into ``folder`` all or none: each goes to a
    temporary file first; only once every one is complete are they renamed
    into place (a full disk or Ctrl-C leaves none of them)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    staged: list[tuple[str, Path]] = []
    try:
        for name, data in files.items():
            payload = data.encode() if isinstance(data, str) else data
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
            staged.append((name, Path(tmp)))
            with os.fdopen(fd, "wb") as f:
                f.write(payload)
            os.chmod(tmp, 0o666 & ~umask())
        for name, tmp in staged:
            os.replace(tmp, folder / name)
    except BaseException as error:
        for _, tmp in staged:
            tmp.unlink(missing_ok=True)
        _name_the_file(error, folder / staged[-1][0] if staged else folder)
        raise
    return [folder / name for name in files]


def check_writable(folder: str | os.PathLike) -> Path:
    """``folder`` once it is known that it can be made and written to (its
    nearest existing parent a writable folder; nothing is created): a
    command checks its ``--out`` before the work rather than after it."""
    folder = Path(folder)
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{folder}: {existing} is a file, not a folder; choose "
                         "another --out")  # fmt: skip
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(
            f"{folder}: cannot write into {existing}; choose another --out"
        )
    return folder


def umask() -> int:
    """The process's file-creation mask (read without changing it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def read_torch_file(path: str | os.PathLike, what: str = "checkpoint"):
    """A torch file loaded on the CPU with ``weights_only`` (no code runs); a
    missing or foreign file is one InputError naming it as a ``what``."""
    path = Path(path)
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what}") from None
    except pickle.UnpicklingError as error:
        reason = str(error).lower()
        if "unsupported global" in reason or "blocked" in reason:  # code, or objects
            raise InputError(
                f"{path}: not a {what} of plain weights (it holds objects that "
                "only unpickling with code execution would read); use a file "
                "written by humanscene"
            ) from None
        raise InputError(f"{path}: not a readable {what} (damaged)") from None
    except Exception as error:  # torch.load fails in many ways on foreign files
        first = str(error).strip().splitlines()[0] if str(error).strip() else ""
        raise InputError(f"{path}: not a readable {what} ({first})") from None
