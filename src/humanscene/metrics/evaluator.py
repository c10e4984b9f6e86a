"""Whole-reconstruction evaluation over (predicted Scene, ground-truth Scene)
pairs (SPEC §2 and §9), as ``humanscene eval`` reports it.

Objects are matched one to one by detection: the i-th predicted object is the
reconstruction of the i-th ground-truth detection (the Reconstructor keeps
their order). Bodies are compared in each scene's own camera frame, so a
reconstruction with an estimated camera pose is judged like one with the true
pose. The image IoU compares the image boxes of the predicted and the true 3D
boxes (1 for a perfect box, as IoU3D). Physical scores of the predicted body
are taken twice: against the predicted objects and floor (is the output
plausible in itself?) and, carried into the true world through the camera,
against the true ones; the true body against the true scene gives the data's
own scores for reference.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable

import torch
from torch import Tensor

from humanscene.constants import INTERACTION_KINDS as KINDS
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.iou import iou_2d, iou_3d
from humanscene.geometry.transforms import camera_to_world, world_to_camera
from humanscene.metrics.boxes import box_errors, image_boxes
from humanscene.metrics.physical import (
    contact,
    contact_tolerant,
    floating_height,
    non_collision,
    objects_collision_scene,
    penetration_depth,
)
from humanscene.metrics.pose import mpjpe, pa_mpjpe, pa_v2v, v2v
from humanscene.scene import Scene

BOX_COLUMNS = ("iou3d", "iou_bev", "iou_2d", "size_error", "yaw_error", "center_error")
POSE_COLUMNS = ("mpjpe", "v2v", "pa_mpjpe", "pa_v2v")
PHYSICAL_COLUMNS = (
    "non_collision",
    "contact",
    "contact_tolerant",
    "penetration_max",
    "penetration_mean",
    "floating_height",
)


def interaction_kind(label: str | None) -> str:
    """The coarse kind (stand, sit, lie, touch) of an interaction label."""
    from humanscene.synth.people import INTERACTIONS

    if label is None:
        return "other"
    return INTERACTIONS.get(label, label)


def physical_scores(vertices: Tensor, objects) -> dict[str, float]:
    """SPEC §9 scores of one body (V, 3) against objects and the floor (z = 0)."""
    scene = objects_collision_scene(objects)
    depth = penetration_depth(vertices, scene)
    return {
        "non_collision": float(non_collision(vertices, scene)),
        "contact": float(contact(vertices, scene)),
        "contact_tolerant": float(contact_tolerant(vertices, scene)),
        "penetration_max": float(depth.max.view(-1)[0]),
        "penetration_mean": float(depth.mean.view(-1)[0]),
        "floating_height": float(floating_height(vertices, scene)[0]),
    }


def overlapping_pairs(boxes: Box3D) -> tuple[int, int]:
    """(pairs whose volumes intersect, all pairs) among one frame's boxes."""
    count = boxes.batch_shape[0]
    if count < 2:
        return 0, 0
    a, b = torch.triu_indices(count, count, offset=1)
    first = Box3D(boxes.center[a], boxes.size[a], boxes.rotation[a])
    second = Box3D(boxes.center[b], boxes.size[b], boxes.rotation[b])
    return int((iou_3d(first, second) > 0).sum()), len(a)


def _boxes(scene: Scene) -> Box3D:
    return Box3D.cat([o.box.to(torch.float32)[None] for o in scene.objects])


def _finite_mean(values: Iterable[float]) -> float | None:
    kept = [v for v in values if math.isfinite(v)]
    return statistics.fmean(kept) if kept else None


class Evaluator:
    """Accumulates metrics over reconstructed frames; :meth:`summary` reports.

    Args:
        body: the body model of the scenes' humans (both must use it).
    """

    def __init__(self, body) -> None:
        self.body = body
        self.objects: list[dict] = []
        self.people: list[dict] = []
        self.frames: list[dict] = []

    def _camera_body(self, scene: Scene):
        human = scene.humans[0]
        if human.body_model != self.body.name:
            raise ValueError(
                f"the scene's body is {human.body_model}, the evaluator's "
                f"{self.body.name}"
            )
        with torch.no_grad():
            out = self.body(
                human.pose[None].float(), human.shape[None].float(),
                human.transl[None].float(),
            )  # fmt: skip
        pose = scene.camera.world_from_camera.float()
        return world_to_camera(out.vertices[0], pose), world_to_camera(
            out.joints[0], pose
        )

    def add(self, pred: Scene, truth: Scene, seconds: float | None = None) -> dict:
        """Add one frame; returns its own summary row (means over its objects)."""
        if len(pred.objects) != len(truth.objects):
            raise ValueError(
                f"{len(pred.objects)} predicted objects for {len(truth.objects)} "
                "detections: objects are matched by detection, one to one"
            )
        row: dict = {"seconds": seconds}
        if truth.objects:
            row.update(self._add_objects(pred, truth))
        if pred.humans and truth.humans:
            row.update(self._add_person(pred, truth))
        self.frames.append(row)
        return row

    def _add_objects(self, pred: Scene, truth: Scene) -> dict:
        camera = truth.camera
        predicted, true = _boxes(pred), _boxes(truth)
        errors = box_errors(predicted, true)
        view = (camera.K, camera.world_from_camera, camera.width, camera.height)
        projected, true_projected = (
            image_boxes(predicted, *view),
            image_boxes(true, *view),
        )
        for k, obj in enumerate(truth.objects):
            row = {name: float(values[k]) for name, values in errors.items()}
            row["iou_2d"] = float(iou_2d(projected[k], true_projected[k]))
            self.objects.append({"category": obj.category, **row})
        overlaps = overlapping_pairs(predicted)
        true_overlaps = overlapping_pairs(true)
        return {
            "iou3d": float(errors["iou3d"].mean()),
            "object_pairs": overlaps[1],
            "overlapping_pairs": overlaps[0],
            "true_overlapping_pairs": true_overlaps[0],
        }

    def _add_person(self, pred: Scene, truth: Scene) -> dict:
        vertices, joints = self._camera_body(pred)
        gt_vertices, gt_joints = self._camera_body(truth)
        row: dict = {"kind": interaction_kind(truth.humans[0].interaction)}
        for name, metric, a, b in (
            ("mpjpe", mpjpe, joints, gt_joints),
            ("v2v", v2v, vertices, gt_vertices),
            ("pa_mpjpe", pa_mpjpe, joints, gt_joints),
            ("pa_v2v", pa_v2v, vertices, gt_vertices),
        ):
            row[name] = float(metric(a[None], b[None])[0])
        own = camera_to_world(vertices, pred.camera.world_from_camera.float())
        in_truth = camera_to_world(vertices, truth.camera.world_from_camera.float())
        true_world = camera_to_world(
            gt_vertices, truth.camera.world_from_camera.float()
        )
        row["physical"] = physical_scores(own, pred.objects)
        row["against_truth"] = physical_scores(in_truth, truth.objects)
        row["ground_truth"] = physical_scores(true_world, truth.objects)
        self.people.append(row)
        return {name: row[name] for name in ("kind", *POSE_COLUMNS)}

    def summary(self) -> dict:
        """All metrics: means overall, per category and per interaction kind."""
        out: dict = {"frames": len(self.frames), "objects": len(self.objects)}
        out.update(_means(self.objects, BOX_COLUMNS))
        categories = sorted({o["category"] for o in self.objects})
        out["per_category"] = {
            c: _group(self.objects, BOX_COLUMNS, lambda o, c=c: o["category"] == c)
            for c in categories
        }
        pairs = sum(f.get("object_pairs", 0) for f in self.frames)
        for key, name in (
            ("overlapping_pairs", "object_penetration_rate"),
            ("true_overlapping_pairs", "true_object_penetration_rate"),
        ):
            hits = sum(f.get(key, 0) for f in self.frames)
            out[name] = hits / pairs if pairs else None
        out["people"] = len(self.people)
        out.update(_person_means(self.people))
        kinds = {p["kind"] for p in self.people}
        out["per_interaction"] = {
            kind: {
                **_person_means([p for p in self.people if p["kind"] == kind]),
                "count": sum(p["kind"] == kind for p in self.people),
            }
            for kind in [*[k for k in KINDS if k in kinds], *sorted(kinds - set(KINDS))]
        }
        seconds = [f["seconds"] for f in self.frames if f["seconds"] is not None]
        out["seconds_per_frame"] = statistics.fmean(seconds) if seconds else None
        return out


def _means(rows: list[dict], columns) -> dict:
    return {c: _finite_mean(r[c] for r in rows) if rows else None for c in columns}


def _group(rows: list[dict], columns, chosen) -> dict:
    kept = [r for r in rows if chosen(r)]
    return {**_means(kept, columns), "count": len(kept)}


def _person_means(people: list[dict]) -> dict:
    """Pose errors, the physical scores against the prediction at the top level,
    and the same against the truth and of the true bodies, nested."""
    out = _means(people, POSE_COLUMNS)
    out.update(_means([p["physical"] for p in people], PHYSICAL_COLUMNS))
    for key in ("against_truth", "ground_truth"):
        out[key] = _means([p[key] for p in people], PHYSICAL_COLUMNS)
    return out
