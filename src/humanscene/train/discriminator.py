"""``humanscene train discriminator``: does the graph discriminator learn plausibility?

It learns to tell ground-truth scene graphs (real) from corrupted copies of them
(``train.corruptions``) on the training rooms, and reports ROC AUC on the unseen
test rooms, per corruption kind and magnitude. This checks the graph features
and gives users a plausibility scorer; the paper's adversarial training uses
predictions as the fakes instead (ObjectNet and HumanNet).

Outputs in the run folder: ``discriminator.pt`` (weights, degree histogram and
config; read it with :func:`humanscene.models.discriminator.load_discriminator`),
``config.json``, ``metrics.json`` and ``auc.md``, and Lightning's CSV and
TensorBoard logs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import lightning as L
import numpy as np
import torch
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from torch import Tensor
from torch_geometric.data import Batch, Data

from humanscene.body import load_body_model
from humanscene.body.segments import person_segment_boxes
from humanscene.config import DiscriminatorTrainConfig, save_config
from humanscene.constants import CONTACT_SEGMENTS
from humanscene.data.frames import process_ranks
from humanscene.data.synth import SynthDataset
from humanscene.files import write_atomic
from humanscene.geometry.boxes import Box3D
from humanscene.graph.scene_graph import (
    build_scene_graph,
    degree_histogram,
    node_dim,
    node_type_ids,
)
from humanscene.losses.adversarial import discriminator_loss
from humanscene.metrics.report import auc_markdown
from humanscene.models.discriminator import (
    GraphDiscriminator,
    build_discriminator,
    save_discriminator,
)
from humanscene.train.corruptions import (
    CORRUPTIONS,
    corrupt,
    random_corruption,
    random_rigid_motion,
)
from humanscene.train.recipe import placement

CHECKPOINT = "discriminator.pt"


@dataclass
class SceneBoxes:
    """One ground-truth frame as the boxes of its graph."""

    boxes: Box3D  # (P,): objects, then the 7 contact segments
    types: Tensor  # (P,) indices into NODE_TYPES
    num_objects: int


def frame_boxes(
    scenes: list, body, method: str = "plane", batch_size: int = 64
) -> list[SceneBoxes]:
    """Scenes (one human each) as their P boxes."""
    out = []
    segments = person_segment_boxes(scenes, body, method, batch_size=batch_size)
    for scene, person in zip(scenes, segments, strict=True):
        boxes = Box3D.cat([scene.object_boxes(), person])
        names = [o.category for o in scene.objects] + list(CONTACT_SEGMENTS)
        out.append(SceneBoxes(boxes.detach(), node_type_ids(names), len(scene.objects)))
    return out


def make_graph(item: SceneBoxes, boxes: Box3D, graph) -> Data:
    """The graph of a frame's (possibly corrupted) boxes, per the graph config."""
    return build_scene_graph(
        boxes, item.types if graph.node_type else None, graph.center
    )


class DiscriminatorModule(L.LightningModule):
    """Real ground truth (label 1) against corrupted copies (label 0).

    Real and corrupted graphs go through the network in one batch: with
    separate batches, BatchNorm would normalise each by its own statistics and
    erase the very shifts that tell them apart.
    """

    def __init__(self, config: DiscriminatorTrainConfig, deg: Tensor) -> None:
        super().__init__()
        self.config = config
        self.model = build_discriminator(
            config.model, deg, node_dim(config.graph.node_type)
        )
        # the compiled module shares the model's parameters; the model is saved
        self.net = (
            torch.compile(self.model, dynamic=True) if config.compile else self.model
        )

    def training_step(self, batch, _):
        graphs, real = batch
        logits = self.net(graphs)
        loss = discriminator_loss(logits[real], logits[~real])
        self.log("train/loss", loss, batch_size=graphs.num_graphs, prog_bar=True)
        return loss

    def validation_step(self, batch, _):
        graphs, real = batch
        logits = self.net(graphs)
        auc = roc_auc(logits[real], logits[~real])
        self.log("val/auc", auc, batch_size=graphs.num_graphs, prog_bar=True)

    def configure_optimizers(self):
        return torch.optim.Adam(
            self.parameters(), lr=self.config.lr, weight_decay=self.config.weight_decay
        )


def roc_auc(real_scores: Tensor, fake_scores: Tensor) -> Tensor:
    """ROC AUC of "real scores higher than fake" (ties count half)."""
    real = real_scores.detach().float()[:, None]
    fake = fake_scores.detach().float()[None, :]
    return ((real > fake).float() + 0.5 * (real == fake).float()).mean()


class _PairLoader:
    """Batches of real graphs and a corrupted copy of each, with ``is_real``
    labels: (Batch of 2n graphs, (2n,) bool).

    With ``augment``, every graph is first moved rigidly (turned about the
    vertical, slid on the floor) at random. Across processes (torch.distributed
    set up by Lightning's DDP), each takes every ``world``-th frame of the
    shared order and its share of ``batch_size``.
    """

    def __init__(
        self,
        items,
        graph,
        batch_size: int,
        seed: int,
        shuffle: bool,
        augment: bool = False,
    ) -> None:
        self.items, self.graph, self.batch_size = items, graph, batch_size
        self.seed, self.epoch = seed, 0
        self.rng = np.random.default_rng(seed)
        self.shuffle, self.augment = shuffle, augment

    def _share(self) -> tuple[int, int]:
        """(frames of this process per epoch, its batch size)."""
        _, world = process_ranks()
        count = len(self.items) if world == 1 else len(self.items) // world
        return count, max(1, self.batch_size // world)

    def __len__(self) -> int:
        count, batch = self._share()
        return -(-count // batch)

    def _moved(self, boxes: Box3D) -> Box3D:
        return random_rigid_motion(boxes, self.rng) if self.augment else boxes

    def __iter__(self):
        rank, world = process_ranks()
        count, batch = self._share()
        order = np.arange(len(self.items))
        if world > 1:  # the same order on every rank, its own corruptions
            shared = np.random.default_rng([self.seed, self.epoch])
            order = shared.permutation(order) if self.shuffle else order
            self.rng = np.random.default_rng([self.seed, self.epoch, rank])
            order = order[rank::world][:count]
        elif self.shuffle:
            order = self.rng.permutation(order)
        self.epoch += 1
        for start in range(0, count, batch):
            chosen = [self.items[i] for i in order[start : start + batch]]
            real = [
                make_graph(item, self._moved(item.boxes), self.graph) for item in chosen
            ]
            fake = []
            for item in chosen:
                boxes = random_corruption(item.boxes, item.num_objects, self.rng)[0]
                fake.append(make_graph(item, self._moved(boxes), self.graph))
            labels = torch.tensor([True] * len(real) + [False] * len(fake))
            yield Batch.from_data_list(real + fake), labels


@torch.no_grad()
def evaluate(
    model: GraphDiscriminator, items: list[SceneBoxes], graph, copies: int, seed: int
) -> dict:
    """ROC AUC of real test frames against each corruption kind and magnitude."""
    model.eval()
    rng = np.random.default_rng(seed)

    def scores(graphs) -> Tensor:
        return torch.cat(
            [
                model(Batch.from_data_list(graphs[i : i + 256]))
                for i in range(0, len(graphs), 256)
            ]
        )

    real = scores([make_graph(item, item.boxes, graph) for item in items])
    table: dict[str, dict[str, float]] = {}
    for kind, magnitudes in CORRUPTIONS.items():
        table[kind] = {}
        for magnitude in magnitudes:
            fakes = []
            for item in items:
                for _ in range(copies):
                    boxes = corrupt(item.boxes, item.num_objects, kind, magnitude, rng)
                    if boxes is not None:
                        fakes.append(make_graph(item, boxes, graph))
            if fakes:
                table[kind][f"{magnitude:g}"] = float(roc_auc(real, scores(fakes)))
    return {
        "auc": table,
        "test_frames": len(items),
        "real_score_mean": float(real.mean()),
    }


def run_train_discriminator(
    data: str | Path,
    out: str | Path,
    config: DiscriminatorTrainConfig,
    progress: bool = True,
) -> dict | None:
    """Train on the training rooms, pick nothing on the test rooms, report AUC
    there (rank 0 of several processes; the others return None)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(config.seed)
    body = load_body_model("anny")
    splits = {}
    for name in ("train", "val", "test"):
        dataset = SynthDataset(data, name)
        scenes = [dataset.scene(i) for i in range(len(dataset))]
        splits[name] = frame_boxes(scenes, body, config.graph.segment_box)
    graph = config.graph
    train_graphs = [make_graph(item, item.boxes, graph) for item in splits["train"]]
    module = DiscriminatorModule(config, degree_histogram(train_graphs))
    save_config(config, out / "config.json")
    train_loader = _PairLoader(
        splits["train"], graph, config.batch_size, config.seed, True, config.augment
    )
    trainer = L.Trainer(
        max_epochs=config.epochs,
        **placement(config.trainer),
        logger=[
            CSVLogger(out, name="logs"),
            TensorBoardLogger(out, name="tensorboard"),
        ],
        enable_checkpointing=False,
        enable_progress_bar=progress,
        enable_model_summary=False,
        log_every_n_steps=min(5, len(train_loader)),
        deterministic=True,
    )
    trainer.fit(
        module,
        train_dataloaders=train_loader,
        val_dataloaders=_PairLoader(splits["val"], graph, 512, config.seed + 1, False),
    )
    if not trainer.is_global_zero:
        return None
    model = module.model.cpu()
    save_discriminator(model, config, out / CHECKPOINT)
    metrics = evaluate(
        model, splits["test"], graph, config.eval_copies, config.seed + 2
    )
    metrics["train_frames"] = len(splits["train"])
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=1))
    write_atomic(out / "auc.md", auc_markdown(metrics))
    return metrics
