"""``humanscene demo``: one unseen synthetic room, reconstructed frame by frame
with the shipped weights, its exports written and its metrics printed.

Each frame is reconstructed from its image, the true camera and the true 2D
detections (boxes; the objects' amodal masks and the person's visible mask),
the paper's Table 1 protocol. Metrics per frame against the room's ground
truth: IoU3D and BEV IoU of the object boxes (matched by detection), MPJPE and
PA-MPJPE of the body (mm), and the body's non-collision and contact against the
true furniture and floor.
"""

from __future__ import annotations

import json
from pathlib import Path
from statistics import mean

import torch

from humanscene.data.detections import Detections
from humanscene.export import export_scene, png_bytes
from humanscene.files import write_atomic
from humanscene.geometry.boxes import Box3D
from humanscene.metrics.boxes import box_errors
from humanscene.metrics.physical import contact, non_collision, objects_collision_scene
from humanscene.metrics.pose import mpjpe, pa_mpjpe
from humanscene.scene import Scene

DEMO_SEED = 20261213  # no training set is made with it: the room is unseen
COLUMNS = ("iou3d", "iou_bev", "mpjpe", "pa_mpjpe", "non_collision", "contact")


def frame_metrics(pred: Scene, truth: Scene, body) -> dict[str, float]:
    """The demo's metrics of one reconstructed frame (objects in detection order)."""
    out = {}
    if truth.objects:
        boxes = box_errors(
            Box3D.cat([o.box.to(torch.float32)[None] for o in pred.objects]),
            Box3D.cat([o.box.to(torch.float32)[None] for o in truth.objects]),
        )
        out = {name: float(boxes[name].mean()) for name in ("iou3d", "iou_bev")}
    (p,), (t,) = pred.humans, truth.humans
    with torch.no_grad():
        pb = body(p.pose[None], p.shape[None], p.transl[None])
        tb = body(t.pose[None], t.shape[None], t.transl[None])
    # A rigid change of frame keeps distances: world-frame errors are the
    # camera-frame ones, as long as both scenes share the camera (they do).
    out["mpjpe"] = float(mpjpe(pb.joints, tb.joints)[0])
    out["pa_mpjpe"] = float(pa_mpjpe(pb.joints, tb.joints)[0])
    scene = objects_collision_scene(truth.objects)
    out["non_collision"] = float(non_collision(pb.vertices[0], scene))
    out["contact"] = float(contact(pb.vertices[0], scene))
    return out


def table(rows: list[dict], names: list[str]) -> str:
    """A Markdown table of per-frame metrics with their mean."""
    head = "| frame | interaction | " + " | ".join(COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for name, row in zip(names, rows, strict=True):
        values = " | ".join(f"{row[c]:.3f}" if c in row else "-" for c in COLUMNS)
        lines.append(f"| {name} | {row['interaction']} | {values} |")
    means = {c: mean([r[c] for r in rows if c in r]) for c in COLUMNS}
    lines.append("| mean | | " + " | ".join(f"{means[c]:.3f}" for c in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def run_demo(
    out: str | Path,
    frames: int = 4,
    object_ckpt=None,
    human_ckpt=None,
    precision: str = "bf16",
    seed: int = DEMO_SEED,
) -> str:
    """Make the room, reconstruct and export each frame under ``out/frame_NN``;
    write ``out/metrics.json`` and ``out/metrics.md``. Returns the table."""
    from humanscene.infer import Reconstructor
    from humanscene.render import Renderer
    from humanscene.synth.generate import SynthConfig, generate_room

    out = Path(out)
    reconstructor = Reconstructor.from_checkpoint(object_ckpt, human_ckpt, precision)
    body = reconstructor.body
    config = SynthConfig(rooms=1, frames_per_room=frames, seed=seed)
    renderer = Renderer(config.width, config.height)
    _, room_frames, _ = generate_room(config, 0, body, renderer)
    rows, names = [], []
    for i, frame in enumerate(room_frames):
        truth = frame.scene
        count = len(truth.objects)
        detections = Detections.from_scene(
            truth,
            list(torch.from_numpy(frame.amodal[:count])),
            [torch.from_numpy(frame.visible[count])],
        )
        pred = reconstructor(frame.color, detections, truth.camera)
        pred.image, pred.meta["ground_truth"] = "image.png", "truth.json"
        folder = out / f"frame_{i:02d}"
        export_scene(pred, frame.color, folder, body)
        write_atomic(folder / "image.png", png_bytes(frame.color))
        truth.image = "image.png"
        truth.save(folder / "truth.json")
        row = frame_metrics(pred, truth, body)
        row["interaction"] = truth.meta["interaction_kind"]
        row["seconds"] = pred.meta["seconds"]["total"]
        rows.append(row)
        names.append(folder.name)
    text = table(rows, names)
    summary = {"seed": seed, "frames": dict(zip(names, rows, strict=True))}
    write_atomic(out / "metrics.json", json.dumps(summary, indent=1))
    write_atomic(out / "metrics.md", text)
    return text
