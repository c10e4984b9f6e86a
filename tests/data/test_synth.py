import json
import shutil

import numpy as np
import pytest

from humanscene.data.synth import SynthDataset, read_masks
from humanscene.errors import InputError


def test_splits_hold_every_frame_once(synth_root):
    counts = {s: len(SynthDataset(synth_root, s)) for s in ("train", "val", "test")}
    assert sum(counts.values()) == len(SynthDataset(synth_root, "all")) == 9
    sample = SynthDataset(synth_root, "test")[0]
    count = len(sample.scene.objects) + 1
    assert sample.visible.shape[0] == sample.amodal.shape[0] == count
    assert sample.depth is None and sample.image.shape[-1] == 3


def test_bad_datasets_are_named(synth_root, tmp_path):
    with pytest.raises(InputError, match="no splits.json"):
        SynthDataset(tmp_path)
    with pytest.raises(InputError, match="split must be one of"):
        SynthDataset(synth_root, "dev")
    copy = tmp_path / "copy"
    shutil.copytree(synth_root, copy)
    (copy / "splits.json").write_text(json.dumps({"train": ["room_99999"]}))
    with pytest.raises(
        InputError, match="1 of 1 rooms of split 'train' are incomplete"
    ):
        SynthDataset(copy, "train")
    (copy / "splits.json").write_text(json.dumps({"train": []}))
    with pytest.raises(InputError, match="has no frames"):
        SynthDataset(copy, "train")
    folder = next(copy.glob("room_*/frame_*"))
    np.savez(
        folder / "masks.npz", visible=np.zeros((1, 2, 2)), amodal=np.zeros((1, 2, 2))
    )
    with pytest.raises(InputError, match="expected 3 visible"):
        read_masks(folder / "masks.npz", 3)
