"""The per-machine cache folder (built model data and other derived files)."""

from __future__ import annotations

import os
from pathlib import Path

import platformdirs

CACHE_ENV = "HUMANSCENE_CACHE"


def cache_dir() -> Path:
    """The cache folder: ``$HUMANSCENE_CACHE`` if set, else the user cache dir.

    The folder is created if missing.
    """
    env = os.environ.get(CACHE_ENV)
    if env:
        path = Path(env).expanduser()
    else:
        path = Path(platformdirs.user_cache_dir("humanscene"))
    path.mkdir(parents=True, exist_ok=True)
    return path
