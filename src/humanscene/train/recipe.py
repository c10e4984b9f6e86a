"""The one training recipe of ObjectNet and HumanNet: seed, read the splits,
build the module (with the graph discriminator's degree histogram when
``gan``), fit with Lightning (CSV and TensorBoard logs, ``last.ckpt`` to
resume, a wall-clock budget), save the network with its config, evaluate it
on the test rooms and write ``metrics.json`` and ``metrics.md``.

Run folder: ``objectnet.pt`` or ``humannet.pt`` (weights + config; read by
:func:`humanscene.models.load_object_net` / ``load_human_net``),
``config.json``, ``checkpoints/last.ckpt``, ``logs/``, ``tensorboard/``,
``metrics.json`` and ``metrics.md``.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from torch import Tensor

from humanscene.config import NetworkTrainConfig, save_config
from humanscene.data.frames import ObjectFrames, frame_loader, split_frames
from humanscene.errors import InputError
from humanscene.files import read_torch_file, write_atomic
from humanscene.graph.scene_graph import degree_histogram, frame_graphs
from humanscene.models.checkpoints import load_weights_into, save_network
from humanscene.train.adversarial import AdversarialModule


class TimeBudget(L.Callback):
    """Stop training once ``minutes`` of training have passed (0: no limit)."""

    def __init__(self, minutes: float) -> None:
        self.minutes = minutes
        self.started: float | None = None

    def on_train_batch_end(self, trainer, *_) -> None:
        if self.started is None:
            self.started = time.monotonic()
        if self.minutes and time.monotonic() - self.started > 60 * self.minutes:
            trainer.should_stop = True


class EpochCheckpoint(L.Callback):
    """``checkpoints/last.ckpt`` after every training epoch, written whole
    (a temporary file renamed), so an interrupted run resumes from its last
    finished epoch."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / "last.ckpt"

    def on_train_epoch_end(self, trainer, module) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        staging = self.path.with_name(".last.ckpt.tmp")
        trainer.save_checkpoint(staging)
        os.replace(staging, self.path)


def make_trainer(
    out: Path, config: NetworkTrainConfig, steps_per_epoch: int, progress: bool
) -> L.Trainer:
    """A CPU/GPU Lightning trainer: CSV and TensorBoard logs under ``out``,
    ``checkpoints/last.ckpt`` for resuming, and the config's time budget."""
    return L.Trainer(
        max_epochs=config.epochs,
        accelerator="auto",
        devices=1,
        precision=config.precision,
        logger=[
            CSVLogger(out, name="logs"),
            TensorBoardLogger(out, name="tensorboard"),
        ],
        callbacks=[EpochCheckpoint(out / "checkpoints"), TimeBudget(config.minutes)],
        enable_checkpointing=False,
        enable_progress_bar=progress,
        enable_model_summary=False,
        log_every_n_steps=min(10, max(1, steps_per_epoch)),
    )


def last_checkpoint(
    out: Path, resume: bool, model_file: str = "", overwrite: bool = False
) -> Path | None:
    """``out/checkpoints/last.ckpt`` when resuming (an error if there is none).
    Not resuming, a folder that holds a run is refused unless ``overwrite``
    (its checkpoints are then removed)."""
    last = out / "checkpoints" / "last.ckpt"
    if resume:
        if not last.exists():
            raise InputError(f"{out}: nothing to resume (no checkpoints/last.ckpt)")
        read_torch_file(last)  # refused here, with its name, if not plain weights
        return last
    finished = bool(model_file) and (out / model_file).exists()
    if (finished or last.exists()) and not overwrite:
        kind = "finished" if finished else "started"
        raise InputError(
            f"{out} holds a {kind} run; pass --resume to continue it or "
            "--overwrite to train it again from the start"
        )
    shutil.rmtree(out / "checkpoints", ignore_errors=True)
    return None


def training_degrees(frames: ObjectFrames, config: NetworkTrainConfig) -> Tensor:
    """The in-degree histogram of the true scene graphs of the training frames."""
    graph = config.graph
    graphs = []
    for batch in frame_loader(frames, 64):
        objects = getattr(batch, "objects", batch)  # a HumanBatch holds its objects
        graphs += frame_graphs(
            objects.gt, objects.frames, objects.categories, objects.human,
            graph.center, graph.node_type,
        )  # fmt: skip
    return degree_histogram(graphs)


def run_training(
    module_class: type[AdversarialModule],
    data: str | Path | list,
    out: str | Path,
    config: NetworkTrainConfig,
    resume: bool = False,
    progress: bool = True,
    overwrite: bool = False,
) -> dict:
    """Train ``module_class``'s network on the training rooms (validating on the
    validation rooms), save it and evaluate it on the test rooms. Ctrl-C
    stops it as KeyboardInterrupt, its last finished epoch kept to resume."""
    out = Path(out)
    last = last_checkpoint(out, resume, module_class.MODEL_FILE, overwrite)
    out.mkdir(parents=True, exist_ok=True)
    L.seed_everything(config.seed, verbose=False)
    body = module_class.body_model(config)
    method = config.graph.segment_box
    train = split_frames(module_class.FRAMES, data, "train", body, method)
    val = split_frames(module_class.FRAMES, data, "val", body, method)
    deg = training_degrees(train, config) if config.gan else None
    module = module_class(config, body, deg)
    if config.init and last is None:
        load_weights_into(module.net, config.init)
    save_config(config, out / "config.json")
    trainer = make_trainer(out, config, len(train) // config.batch_size, progress)
    try:
        trainer.fit(
            module,
            train_dataloaders=frame_loader(train, config.batch_size, True, config.seed),
            val_dataloaders=frame_loader(val, config.batch_size),
            ckpt_path=last,
            weights_only=True,  # a checkpoint never runs code
        )
    except SystemExit:  # Lightning's answer to Ctrl-C
        if trainer.interrupted:
            raise KeyboardInterrupt from None
        raise
    if trainer.interrupted:
        raise KeyboardInterrupt
    net = module.net.cpu().to(memory_format=torch.contiguous_format)
    save_network(net, config.model, out / module_class.MODEL_FILE)
    test = split_frames(module_class.FRAMES, data, "test", body, method)
    metrics = module_class.evaluate(net, body, test)
    metrics["train_frames"], metrics["epochs_run"] = len(train), trainer.current_epoch
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=1))
    write_atomic(out / "metrics.md", module_class.markdown(metrics))
    return metrics
