import pytest

from humanscene.config import ObjectTrainConfig
from humanscene.data.frames import ObjectFrames
from humanscene.errors import InputError
from humanscene.train.recipe import TimeBudget, last_checkpoint, training_degrees


def test_resuming_needs_a_last_checkpoint(tmp_path):
    assert last_checkpoint(tmp_path, resume=False) is None
    with pytest.raises(InputError, match="nothing to resume"):
        last_checkpoint(tmp_path, resume=True)
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "last.ckpt").write_bytes(b"x")
    assert last_checkpoint(tmp_path, resume=True) == tmp_path / "checkpoints/last.ckpt"


def test_the_time_budget_stops_training(monkeypatch):
    class Trainer:
        should_stop = False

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


def test_degrees_of_the_training_graphs(synth_root, anny_body):
    frames = ObjectFrames(synth_root, "all", anny_body)
    deg = training_degrees(frames, ObjectTrainConfig())
    nodes = [len(s.objects) + 7 for s in frames.scenes]
    assert int(deg.sum()) == sum(nodes)  # every node counted once
    assert all(deg[n - 1] >= nodes.count(n) * n for n in set(nodes))
