"""anny's model data, built once per machine and cached.

anny's first model build takes about a minute and writes 0.8 GB; it is built
once into a temporary folder and only the compact float32 model data (about
25 MB) is kept in the humanscene cache folder, so later loads take well under
a second. :class:`~humanscene.body.anny_body.AnnyBody` and the segment
derivation (:mod:`humanscene.body.derive_segments`) both build their model from it.
"""

from __future__ import annotations

import dataclasses
import logging
import tempfile
from pathlib import Path

import anny
from anny.models.model_data import ModelData
from anny.paths import get_anny_cache_path, set_anny_cache_path
from torch import Tensor

from humanscene.cache import cache_dir

logger = logging.getLogger(__name__)


def anny_model(skinning: str | None = None) -> anny.Anny:
    """An ``anny.Anny`` from the cached model data, posed SMPL-style: local
    rotations, cached bone orientations, the root not reset to identity.

    Args:
        skinning: ``"warp_lbs"`` (default when warp-lang is installed) or ``"lbs"``.
    """
    return anny.Anny.from_model_data(
        load_anny_model_data(),
        skinning_method=skinning,
        pose_parameterization="local-ref",
        bone_orientation="cached",
        root_identity_orientation=False,
    )


def anny_model_data_path() -> Path:
    """Where the compact model data of this anny version is cached."""
    return cache_dir() / f"anny-{anny.__version__}-compact-float32.safetensors"


def load_anny_model_data():
    """anny's compact model data in float32, built once and cached.

    Returns:
        ``anny.models.model_data.ModelData``.
    """
    path = anny_model_data_path()
    if path.exists():
        try:
            return ModelData.load_safetensors(path)
        except Exception as error:  # corrupt or from another anny data version
            logger.warning("rebuilding the anny cache %s (%s)", path, error)
    return _build_anny_model_data(path)


def _build_anny_model_data(path: Path):
    logger.warning("building the anny body model once (about a minute): %s", path)
    previous = get_anny_cache_path()
    with tempfile.TemporaryDirectory(dir=path.parent, prefix=".anny-build-") as tmp:
        set_anny_cache_path(tmp)
        try:
            model = anny.Anny(phenotypes="default", pose_parameterization="local-ref")
        finally:
            set_anny_cache_path(previous)
        data = model.to_model_data()
        data = dataclasses.replace(
            data,
            **{
                f.name: value.float()
                for f in dataclasses.fields(data)
                if isinstance(value := getattr(data, f.name), Tensor)
                and value.is_floating_point()
            },
        )
        staged = Path(tmp) / path.name
        data.save_safetensors(staged)
        staged.replace(path)
    return data
