"""``humanscene demo``: one unseen synthetic room, reconstructed frame by frame
with the shipped weights, its exports written and its metrics printed.

Each frame is reconstructed from its image, the true camera and the true 2D
detections (boxes; the objects' amodal masks and the person's visible mask),
the paper's Table 1 protocol, and scored by the
:class:`~humanscene.metrics.evaluator.Evaluator`: IoU3D and BEV IoU of the
object boxes (matched by detection), MPJPE and PA-MPJPE of the body (mm), and
the body's non-collision and contact against the true furniture and floor.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from humanscene.constants import interaction_kind
from humanscene.data.detections import Detections
from humanscene.export import export_scene, png_bytes
from humanscene.files import write_atomic
from humanscene.infer import Reconstructor
from humanscene.metrics.evaluator import Evaluator
from humanscene.metrics.report import demo_markdown
from humanscene.physics.refine import RefineConfig
from humanscene.render import Renderer
from humanscene.scene import Scene
from humanscene.synth.calibration import calibration_frames
from humanscene.synth.generate import SynthConfig, generate_room

DEMO_SEED = 20261213  # no training set is made with it: the room is unseen
COLUMNS = ("iou3d", "iou_bev", "mpjpe", "pa_mpjpe", "non_collision", "contact")


def frame_metrics(evaluator: Evaluator, pred: Scene, truth: Scene) -> dict:
    """The demo's metrics of one frame: its row of the Evaluator, the body's
    physical scores taken against the true scene."""
    row = evaluator.add(pred, truth, pred.meta["seconds"]["total"])
    out = {c: row[c] for c in COLUMNS[:4] if c in row}
    if "against_truth" in row:
        out.update({c: row["against_truth"][c] for c in COLUMNS[4:]})
    return out


def run_demo(
    out: str | Path,
    frames: int = 4,
    object_ckpt=None,
    human_ckpt=None,
    precision: str = "auto",
    seed: int = DEMO_SEED,
    refine: bool | RefineConfig = True,
    runtime: str | None = None,
) -> str:
    """Make the room, reconstruct and export each frame under ``out/frame_NN``;
    write ``out/metrics.json`` and ``out/metrics.md``. Returns the table."""
    out = Path(out)
    reconstructor = Reconstructor.from_checkpoint(
        object_ckpt,
        human_ckpt,
        precision,
        refine=refine,
        runtime=runtime,
        calibration=calibration_frames,
    )
    body = reconstructor.body
    config = SynthConfig(rooms=1, frames_per_room=frames, seed=seed)
    renderer = Renderer(config.width, config.height)
    _, room_frames, _ = generate_room(config, 0, body, renderer)
    evaluator = Evaluator(body)
    rows, names = [], []
    for i, frame in enumerate(room_frames):
        truth = frame.scene
        detections = Detections.from_scene(
            truth, torch.from_numpy(frame.amodal), torch.from_numpy(frame.visible)
        )
        pred = reconstructor(frame.color, detections, truth.camera)
        pred.image, pred.meta["ground_truth"] = "image.png", "truth.json"
        folder = out / f"frame_{i:02d}"
        export_scene(pred, frame.color, folder, body)
        write_atomic(folder / "image.png", png_bytes(frame.color))
        truth.image = "image.png"
        truth.save(folder / "truth.json")
        row = frame_metrics(evaluator, pred, truth)
        row["interaction"] = interaction_kind(truth.humans[0].interaction)
        row["seconds"] = pred.meta["seconds"]["total"]
        rows.append(row)
        names.append(folder.name)
    text = demo_markdown(rows, names, COLUMNS)
    summary = {"seed": seed, "frames": dict(zip(names, rows, strict=True))}
    write_atomic(out / "metrics.json", json.dumps(summary, indent=1))
    write_atomic(out / "metrics.md", text)
    return text
