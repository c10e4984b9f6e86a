"""The frameworks' own chatter kept from users: Lightning's tips and device
lines, and deprecation warnings raised inside torch_geometric and Lightning
(not in humanscene). ``humanscene -v`` leaves them on."""

from __future__ import annotations

import logging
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
