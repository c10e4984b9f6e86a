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
from collections.abc import Sequence
from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from torch import Tensor

from humanscene.config import NetworkTrainConfig, TrainerConfig, save_config
from humanscene.data.frames import ObjectFrames, frame_loader, split_frames
from humanscene.errors import InputError
from humanscene.files import read_torch_file, write_atomic
from humanscene.graph.scene_graph import degree_histogram, frame_graphs
from humanscene.models.checkpoints import load_weights_into, save_network
from humanscene.train.adversarial import AdversarialModule


class TimeBudget(L.Callback):
    """Stop training once ``minutes`` of training have passed (0: no limit);
    across processes, rank 0's clock decides for all."""

    def __init__(self, minutes: float) -> None:
        self.minutes = minutes
        self.started: float | None = None

    def on_train_batch_end(self, trainer, *_) -> None:
        if not self.minutes:
            return
        if self.started is None:
            self.started = time.monotonic()
        spent = time.monotonic() - self.started > 60 * self.minutes
        if trainer.strategy.broadcast(spent, src=0):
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
        trainer.save_checkpoint(staging)  # written by rank 0, all ranks wait
        if trainer.is_global_zero:
            os.replace(staging, self.path)


def placement(where: TrainerConfig) -> dict:
    """Lightning Trainer arguments of the ``trainer`` settings: where and how
    long training runs (every trainer's, the discriminator's too)."""
    return {
        "max_steps": where.max_steps,
        "accelerator": where.accelerator,
        "devices": where.devices,
        "num_nodes": where.num_nodes,
        "strategy": where.strategy,
    }


def make_trainer(
    out: Path,
    config: NetworkTrainConfig,
    steps_per_epoch: int,
    progress: bool,
    callbacks: Sequence[L.Callback] = (),
) -> L.Trainer:
    """A Lightning trainer on the config's devices and nodes (its DDP when
    ``trainer.strategy`` is "ddp"; on GPUs batch norm synchronised across
    processes, which torch supports there only; with ``gan``, DDP looks for
    the parameters a backward pass leaves unused):
    CSV and TensorBoard logs under ``out`` and ``checkpoints/last.ckpt`` for
    resuming, both from rank 0, and the config's time budget."""
    where = config.trainer
    settings = placement(where)
    if where.strategy == "ddp" and config.gan:  # the discriminator's own step
        settings["strategy"] = "ddp_find_unused_parameters_true"
    processes = where.devices * where.num_nodes
    return L.Trainer(
        max_epochs=config.epochs,
        **settings,
        sync_batchnorm=on_gpu(where.accelerator) and processes > 1,
        use_distributed_sampler=False,  # the loaders shard themselves
        precision=config.precision,
        logger=[
            CSVLogger(out, name="logs"),
            TensorBoardLogger(out, name="tensorboard"),
        ],
        callbacks=[
            EpochCheckpoint(out / "checkpoints"),
            TimeBudget(config.minutes),
            *callbacks,
        ],
        enable_checkpointing=False,
        enable_progress_bar=progress,
        enable_model_summary=False,
        log_every_n_steps=min(10, max(1, steps_per_epoch)),
    )


def on_gpu(accelerator: str) -> bool:
    """Whether Lightning's ``accelerator`` setting picks GPUs here."""
    gpu = accelerator in ("gpu", "cuda")
    return gpu or (accelerator == "auto" and torch.cuda.is_available())


def rank_batch(config: NetworkTrainConfig, world_size: int) -> int:
    """Each process's share of the global ``batch_size``."""
    if config.batch_size % world_size:
        raise InputError(
            f"batch_size {config.batch_size} does not split over {world_size} "
            "processes; make it a multiple of trainer.devices * trainer.num_nodes"
        )
    return config.batch_size // world_size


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
    callbacks: Sequence[L.Callback] = (),
) -> dict | None:
    """Train ``module_class``'s network on the training rooms (validating on the
    validation rooms), save it and evaluate it on the test rooms. Ctrl-C
    stops it as KeyboardInterrupt, its last finished epoch kept to resume.
    Across processes, rank 0 saves and evaluates; the others return None."""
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
    steps = len(train) // config.batch_size
    trainer = make_trainer(out, config, steps, progress, callbacks)
    batch = rank_batch(config, trainer.world_size)
    try:
        trainer.fit(
            module,
            train_dataloaders=frame_loader(train, batch, True, config.seed, True),
            val_dataloaders=frame_loader(val, batch, shard=True),
            ckpt_path=last,
            weights_only=True,  # a checkpoint never runs code
        )
    except SystemExit:  # Lightning's answer to Ctrl-C
        if trainer.interrupted:
            raise KeyboardInterrupt from None
        raise
    if trainer.interrupted:
        raise KeyboardInterrupt
    if not trainer.is_global_zero:
        return None
    net = module.net.cpu().to(memory_format=torch.contiguous_format)
    save_network(net, config.model, out / module_class.MODEL_FILE)
    test = split_frames(module_class.FRAMES, data, "test", body, method)
    metrics = module_class.evaluate(net, body, test)
    metrics["train_frames"], metrics["epochs_run"] = len(train), trainer.current_epoch
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=1))
    write_atomic(out / "metrics.md", module_class.markdown(metrics))
    return metrics
