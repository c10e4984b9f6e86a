"""The frameworks' own chatter kept from users: Lightning's tips and device
lines, and deprecation warnings raised inside torch_geometric and Lightning
(not in humanscene), and what native code writes to stderr. ``humanscene
-v`` leaves the first two on."""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
import warnings

# (category, message regex) of warnings raised inside the frameworks
FRAMEWORK_WARNINGS = (
    (FutureWarning, r"`torch\.jit\.script` is deprecated"),
    (Warning, r".*isinstance\(treespec, LeafSpec\)"),
    (UserWarning, r"The '\w+_dataloader' does not have many workers"),
)
# the loggers of Lightning's info lines; importing Lightning resets the level
# of "lightning.pytorch" itself, not of these
FRAMEWORK_LOGGERS = (
    "lightning.pytorch.utilities.rank_zero",
    "lightning.fabric.utilities.rank_zero",
)


def quiet_frameworks() -> None:
    """Lightning logs only warnings and errors; the frameworks' own deprecation
    warnings are not shown."""
    for name in FRAMEWORK_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)
    for category, message in FRAMEWORK_WARNINGS:
        warnings.filterwarnings("ignore", message=message, category=category)


_SILENCING = threading.Lock()
_silenced = [0, -1]  # how many callers are inside, the saved stderr


@contextlib.contextmanager
def native_stderr_silenced():
    """Silence what native code writes to stderr (file descriptor 2: mediapipe's
    TFLite and absl start-up lines, warp's CUDA-driver notice); safe from
    several threads at once (the first in redirects, the last out restores)."""
    with _SILENCING:
        if _silenced[0] == 0:
            if sys.stderr is not None:  # its Python buffer out first
                sys.stderr.flush()
            try:
                saved = os.dup(2)
            except OSError:  # no stderr to silence
                saved = -1
            if saved >= 0:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 2)
                os.close(devnull)
            _silenced[1] = saved
        _silenced[0] += 1
    try:
        yield
    finally:
        with _SILENCING:
            _silenced[0] -= 1
            if _silenced[0] == 0 and _silenced[1] >= 0:
                os.dup2(_silenced[1], 2)
                os.close(_silenced[1])
                _silenced[1] = -1
