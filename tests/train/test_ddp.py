"""Lightning's DDP on two CPU processes (gloo): the data split across ranks,
the ranks in step, and 2 ranks x batch B/2 the same step as 1 rank x batch B."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from humanscene.data.synth import SynthDataset
from humanscene.synth.generate import SynthConfig, run_synth

STEP = Path(__file__).with_name("ddp_step.py")


def one_step(data: str, out: Path, devices: int, batch: int) -> list[dict]:
    subprocess.run(
        [sys.executable, str(STEP), data, str(out), str(devices), str(batch)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    return [torch.load(out / f"rank_{r}.pt") for r in range(devices)]


@pytest.mark.slow  # three processes, each importing Lightning
def test_two_ranks_take_the_step_of_one_with_the_whole_batch(synth_root, tmp_path):
    # 3 training frames of 3 objects and 1 of 4: the ranks' halves of the
    # batch hold 6 and 7 objects, so each rank's mean weighs by its share
    other = tmp_path / "other"
    run_synth(other, SynthConfig(rooms=3, frames_per_room=1, seed=3, keypoints=False),
              progress=False)  # fmt: skip
    counts = [len(SynthDataset(root, "train").scene(0).objects)
              for root in (synth_root, other)]  # fmt: skip
    assert counts[0] != counts[1]
    data = f"{synth_root},{other}"
    (alone,) = one_step(data, tmp_path / "one", 1, 4)
    first, second = one_step(data, tmp_path / "two", 2, 4)
    for name, weight in first["weights"].items():
        assert torch.equal(weight, second["weights"][name]), name
    assert first["gradients"].keys() == alone["gradients"].keys()
    for name, gradient in alone["gradients"].items():
        # some gradients are zero but for rounding (a key's bias in attention)
        torch.testing.assert_close(
            first["gradients"][name], gradient, rtol=1e-4, atol=1e-4, msg=name
        )
        # Adam's first step is lr * g / (|g| + 1e-8): the same where g is not tiny
        clear = gradient.abs() > 1e-5
        torch.testing.assert_close(
            first["weights"][name][clear], alone["weights"][name][clear],
            rtol=0, atol=1e-7,
        )  # fmt: skip
    assert (tmp_path / "two" / "objectnet.pt").exists()  # rank 0 saved the network
    assert not (tmp_path / "two" / "checkpoints" / ".last.ckpt.tmp").exists()
