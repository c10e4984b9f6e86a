import pytest
import torch

from humanscene.config import ObjectTrainConfig
from humanscene.data.frames import ObjectFrames
from humanscene.errors import InputError
from humanscene.train.recipe import TimeBudget, last_checkpoint, training_degrees


def test_resuming_needs_a_last_checkpoint(tmp_path):
    assert last_checkpoint(tmp_path, resume=False) is None
    with pytest.raises(InputError, match="nothing to resume"):
        last_checkpoint(tmp_path, resume=True)
    (tmp_path / "checkpoints").mkdir()
    torch.save({"epoch": 1}, tmp_path / "checkpoints" / "last.ckpt")
    assert last_checkpoint(tmp_path, resume=True) == tmp_path / "checkpoints/last.ckpt"

    class Payload:
        def __reduce__(self):
            return (print, ("this must never run",))

    torch.save({"epoch": Payload()}, tmp_path / "checkpoints" / "last.ckpt")
    with pytest.raises(InputError, match="last.ckpt: not a checkpoint of plain"):
        last_checkpoint(tmp_path, resume=True)


def test_a_folder_holding_a_run_is_kept_unless_asked(tmp_path):
    (tmp_path / "objectnet.pt").write_bytes(b"x")
    with pytest.raises(InputError, match="holds a finished run; pass --resume"):
        last_checkpoint(tmp_path, False, "objectnet.pt")
    (tmp_path / "objectnet.pt").unlink()
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "last.ckpt").write_bytes(b"x")
    with pytest.raises(InputError, match="holds a started run"):
        last_checkpoint(tmp_path, False, "objectnet.pt")
    assert last_checkpoint(tmp_path, False, "objectnet.pt", overwrite=True) is None
    assert not (tmp_path / "checkpoints").exists()


@pytest.mark.slow
def test_interrupted_training_resumes_to_the_same_weights(synth_root, tmp_path):
    """Ctrl-C in the second epoch (KeyboardInterrupt out of the training
    step) keeps the first epoch's checkpoint; resuming ends with the weights
    of an uninterrupted run of the same seed, equal within 1e-6."""
    import torch

    from humanscene.config import apply_overrides
    from humanscene.models.checkpoints import load_object_net
    from humanscene.train.object import ObjectModule, run_train_object

    config = apply_overrides(ObjectTrainConfig(), [
        "model.backbone=resnet18", "model.crop_size=64", "precision=32",
        "batch_size=3", "epochs=2", "model.mask=true",
    ])  # fmt: skip
    run_train_object(synth_root, tmp_path / "whole", config, progress=False)
    step = ObjectModule.training_step

    def interrupted(self, batch, index):
        if self.current_epoch == 1:
            raise KeyboardInterrupt
        return step(self, batch, index)

    ObjectModule.training_step = interrupted
    try:
        with pytest.raises(KeyboardInterrupt):
            run_train_object(synth_root, tmp_path / "cut", config, progress=False)
    finally:
        ObjectModule.training_step = step
    assert (tmp_path / "cut" / "checkpoints" / "last.ckpt").exists()
    assert not (tmp_path / "cut" / "objectnet.pt").exists()
    run_train_object(synth_root, tmp_path / "cut", config, resume=True, progress=False)
    whole = load_object_net(tmp_path / "whole" / "objectnet.pt").state_dict()
    resumed = load_object_net(tmp_path / "cut" / "objectnet.pt").state_dict()
    for name, value in whole.items():
        assert torch.allclose(resumed[name], value, atol=1e-6), name


class OneProcess:
    @staticmethod
    def broadcast(value, src=0):
        return value


class RankZeroStopped:
    @staticmethod
    def broadcast(value, src=0):
        return True  # rank 0's clock ran out


def test_the_time_budget_stops_training(monkeypatch):
    class Trainer:
        should_stop = False
        strategy = OneProcess()

    clock = iter([100.0, 100.0, 130.0, 200.0, 300.0])
    monkeypatch.setattr("humanscene.train.recipe.time.monotonic", lambda: next(clock))
    budget, trainer = TimeBudget(1.0), Trainer()
    budget.on_train_batch_end(trainer)  # starts the clock
    budget.on_train_batch_end(trainer)
    assert not trainer.should_stop
    budget.on_train_batch_end(trainer)  # 100 s after the start
    assert trainer.should_stop
    unlimited = TimeBudget(0.0)
    unlimited.on_train_batch_end(Trainer())
    other_rank = Trainer()
    other_rank.strategy = RankZeroStopped()
    clock = iter([500.0, 501.0])
    TimeBudget(1.0).on_train_batch_end(other_rank)  # its own clock: 1 s
    assert other_rank.should_stop


def test_degrees_of_the_training_graphs(synth_root, anny_body):
    frames = ObjectFrames(synth_root, "all", anny_body)
    deg = training_degrees(frames, ObjectTrainConfig())
    nodes = [len(s.objects) + 7 for s in frames.scenes]
    assert int(deg.sum()) == sum(nodes)  # every node counted once
    assert all(deg[n - 1] >= nodes.count(n) * n for n in set(nodes))


def test_the_shuffle_of_an_epoch_depends_on_the_seed_and_epoch_alone():
    from humanscene.data.frames import EpochShuffle

    sampler = EpochShuffle(20, seed=3)
    first = list(sampler)
    sampler.set_epoch(1)
    second = list(sampler)
    assert sorted(first) == list(range(20)) and first != second
    again = EpochShuffle(20, seed=3)
    again.set_epoch(1)
    assert list(again) == second


def test_sigterm_stops_training_like_ctrl_c(synth_root, tmp_path, capsys):
    """SIGTERM in the second epoch: exit 143, the first epoch's checkpoint
    kept and no model written; --resume then finishes the run."""
    import os
    import signal

    from humanscene.cli import main
    from humanscene.train.object import ObjectModule

    step = ObjectModule.training_step

    def terminated(self, batch, index):
        if self.current_epoch == 1:
            os.kill(os.getpid(), signal.SIGTERM)
        return step(self, batch, index)

    args = ["train", "object", "--data", str(synth_root), "--out", str(tmp_path)]
    for setting in ["model.backbone=resnet18", "model.crop_size=64", "precision=32",
                    "batch_size=3", "epochs=2"]:  # fmt: skip
        args += ["--set", setting]
    ObjectModule.training_step = terminated
    try:
        assert main(args) == 143
    finally:
        ObjectModule.training_step = step
    assert "humanscene: terminated" in capsys.readouterr().err
    assert (tmp_path / "checkpoints" / "last.ckpt").exists()
    assert not (tmp_path / "objectnet.pt").exists()
    assert signal.getsignal(signal.SIGTERM) is not None
    assert main(args + ["--resume"]) == 0
    assert (tmp_path / "objectnet.pt").exists()
