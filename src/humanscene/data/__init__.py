"""Dataset readers: humanscene's own format and PROX, both yielding Scenes."""

from humanscene.data.prox import PROX_TEST_SCENES, ProxDataset, ProxLayout
from humanscene.data.synth import FrameSample, SynthDataset

__all__ = [
    "PROX_TEST_SCENES",
    "FrameSample",
    "ProxDataset",
    "ProxLayout",
    "SynthDataset",
]
