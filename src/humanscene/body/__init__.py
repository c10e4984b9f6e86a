"""Body models behind one protocol: anny (open, default), SMPL and SMPL-X.

Each backend is imported by :func:`load_body_model` when it is asked for: anny's
import alone takes about a second, and SMPL and SMPL-X need licensed files.
"""

from __future__ import annotations

from humanscene.body.base import BodyModel, BodyOutput
from humanscene.body.segments import person_segment_boxes, segment_boxes
from humanscene.errors import InputError

BODY_MODELS = ("anny", "smpl", "smplx")


def load_body_model(name: str = "anny", **kwargs) -> BodyModel:
    """The one factory for body models.

    Args:
        name: ``"anny"`` (default; open, needs no files), ``"smpl"`` or ``"smplx"``.
        **kwargs: passed to the backend: :class:`AnnyBody` (``skinning``) or
            :class:`SmplxBody` (``model_path`` (required), ``gender``,
            ``num_betas``, ``segments_dir``).
    """
    if name == "anny":
        from humanscene.body.anny_body import AnnyBody

        return AnnyBody(**kwargs)
    if name in ("smpl", "smplx"):
        from humanscene.body.smplx_body import SmplxBody

        if "model_path" not in kwargs:
            raise InputError(
                f"the {name.upper()} body model needs model_path=<folder with the "
                "licensed model files>; the open model 'anny' needs none"
            )
        return SmplxBody(model_type=name, **kwargs)
    raise InputError(f"unknown body model {name!r}; choose one of {BODY_MODELS}")


__all__ = [
    "BODY_MODELS",
    "BodyModel",
    "BodyOutput",
    "load_body_model",
    "person_segment_boxes",
    "segment_boxes",
]
