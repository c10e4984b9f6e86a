"""The one scorer: every metric of a reconstructed frame (docs/spec.md §2 and
§9) is computed here, for ``humanscene eval``, ``demo``, and the trainers'
validation and test alike.

Objects are matched one to one by detection: the i-th predicted object is the
reconstruction of the i-th ground-truth detection (the Reconstructor keeps
their order). Bodies are compared in each scene's own camera frame (their posture
against the true gravity: thigh elevation and pelvis height), so a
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

from humanscene.constants import CONTACT_SEGMENTS, interaction_kind
from humanscene.constants import INTERACTION_KINDS as KINDS
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.iou import iou_2d, iou_3d
from humanscene.geometry.transforms import camera_to_world, world_to_camera
from humanscene.metrics.boxes import box_errors, image_boxes
from humanscene.metrics.columns import (
    BOX_COLUMNS,
    PHYSICAL_COLUMNS,
    POSE_COLUMNS,
    POSTURE_COLUMNS,
)
from humanscene.metrics.physical import (
    contact,
    contact_tolerant,
    floating_height,
    non_collision,
    objects_collision_scene,
    penetration_depth,
)
from humanscene.metrics.pose import (
    mpjpe,
    pa_mpjpe,
    pa_v2v,
    pelvis_height_error,
    thigh_error,
    v2v,
)
from humanscene.scene import Camera, Scene


def physical_scores(vertices: Tensor, objects) -> dict[str, float]:
    """docs/spec.md §9 scores of one body (V, 3) against objects and the floor
    (z = 0)."""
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


def camera_bodies(scene: Scene, body) -> tuple[Tensor, Tensor]:
    """The scene's people in its camera frame: vertices (P, V, 3), joints
    (P, 24, 3), through ``body``, the model their parameters are of."""
    names = {h.body_model for h in scene.humans}
    if body is None or names != {body.name}:
        have = None if body is None else body.name
        raise ValueError(
            f"the scene's bodies are {sorted(names)}, the evaluator's {have}"
        )
    humans = scene.humans
    with torch.no_grad():
        out = body(
            torch.stack([h.pose for h in humans]).float(),
            torch.stack([h.shape for h in humans]).float(),
            torch.stack([h.transl for h in humans]).float(),
        )
    pose = scene.camera.world_from_camera.float()
    return world_to_camera(out.vertices, pose), world_to_camera(out.joints, pose)


class Evaluator:
    """Accumulates metrics over reconstructed frames; :meth:`summary` reports.

    Whole frames go in through :meth:`add` (predicted and true Scenes); one
    network's outputs through :meth:`add_objects` (boxes) and
    :meth:`add_people` (camera-frame bodies).

    Args:
        body: the body model of the scenes' humans (both must use it); needed
            by :meth:`add` for frames with people.
        physical: also score bodies against their scenes (signed distances,
            the slow part); off, the physical columns stay None.
    """

    def __init__(self, body=None, physical: bool = True) -> None:
        self.body = body
        self.physical = physical
        self.objects: list[dict] = []
        self.people: list[dict] = []
        self.frames: list[dict] = []
        self.contact_predictions: list[tuple[Tensor, Tensor]] = []

    def add(self, pred: Scene, truth: Scene, seconds: float | None = None) -> dict:
        """Add one frame; returns its own row: the means of its objects' box
        metrics, and its person's pose metrics and physical scores
        (``physical`` against the predicted scene, ``against_truth``, and
        ``ground_truth`` of the true body)."""
        if len(pred.objects) != len(truth.objects):
            raise ValueError(
                f"{len(pred.objects)} predicted objects for {len(truth.objects)} "
                "detections: objects are matched by detection, one to one"
            )
        row: dict = {"seconds": seconds}
        if truth.objects:
            categories = [o.category for o in truth.objects]
            row.update(
                self.add_objects(_boxes(pred), _boxes(truth), categories, truth.camera)
            )
        if pred.humans and truth.humans:
            if len(pred.humans) != len(truth.humans):
                raise ValueError(
                    f"{len(pred.humans)} predicted people for {len(truth.humans)} "
                    "detections: people are matched by detection, one to one"
                )
            vertices, joints = camera_bodies(pred, self.body)
            gt_vertices, gt_joints = camera_bodies(truth, self.body)
            count = len(truth.humans)
            people = self.add_people(
                vertices, joints, gt_vertices, gt_joints,
                [interaction_kind(h.interaction) for h in truth.humans],
                truth.camera.world_from_camera.float().expand(count, 4, 4),
                [truth.objects] * count,
                pred.camera.world_from_camera.float().expand(count, 4, 4),
                [pred.objects] * count,
            )  # fmt: skip
            row.update(people[0])  # a frame's row holds its first person
        self.frames.append(row)
        return row

    def add_objects(
        self, pred: Box3D, true: Box3D, categories: list[str], camera: Camera
    ) -> dict:
        """Add one frame's objects: predicted and true boxes (K,) matched one to
        one, their categories and the frame's camera. Returns the frame's means
        and its counts of overlapping box pairs."""
        errors = box_errors(pred, true)
        view = (camera.K, camera.world_from_camera, camera.width, camera.height)
        projected, true_projected = image_boxes(pred, *view), image_boxes(true, *view)
        added = []
        for k, category in enumerate(categories):
            row = {name: float(values[k]) for name, values in errors.items()}
            row["iou_2d"] = float(iou_2d(projected[k], true_projected[k]))
            added.append({"category": category, **row})
        self.objects += added
        overlaps = overlapping_pairs(pred)
        true_overlaps = overlapping_pairs(true)
        return {
            **_means(added, BOX_COLUMNS),
            "object_pairs": overlaps[1],
            "overlapping_pairs": overlaps[0],
            "true_overlapping_pairs": true_overlaps[0],
        }

    def add_people(
        self,
        vertices: Tensor,
        joints: Tensor,
        true_vertices: Tensor,
        true_joints: Tensor,
        kinds: list[str],
        true_world_from_camera: Tensor | None = None,
        true_objects: list | None = None,
        world_from_camera: Tensor | None = None,
        objects: list | None = None,
    ) -> list[dict]:
        """Add B people: predicted and true bodies in the camera frame, vertices
        (B, V, 3) and joints (B, 24, 3), and their interaction kinds.

        With ``physical`` and ``true_objects`` (a list of objects per person),
        each predicted body is also scored against its frame's true objects
        and floor, placed by the true camera poses (B, 4, 4), and against the
        predicted objects placed by the predicted poses (``objects``,
        ``world_from_camera``; None: the prediction's scene is the true one).
        Returns one row per person.
        """
        errors = {
            "mpjpe": mpjpe(joints, true_joints),
            "v2v": v2v(vertices, true_vertices),
            "pa_mpjpe": pa_mpjpe(joints, true_joints),
            "pa_v2v": pa_v2v(vertices, true_vertices),
        }
        if true_world_from_camera is not None:  # gravity in the camera frame
            up = true_world_from_camera[:, 2, :3].to(joints)
            errors["thigh_error"] = thigh_error(joints, true_joints, up)
            errors["pelvis_height_error"] = pelvis_height_error(
                joints, true_joints, up
            ).abs()
        rows = []
        for k, kind in enumerate(kinds):
            row: dict = {"kind": kind}
            row.update({name: float(values[k]) for name, values in errors.items()})
            if self.physical and true_objects is not None:
                row.update(
                    _physical_rows(
                        vertices[k], true_vertices[k], true_world_from_camera[k],
                        true_objects[k],
                        None if world_from_camera is None else world_from_camera[k],
                        None if objects is None else objects[k],
                    )
                )  # fmt: skip
            rows.append(row)
        self.people += rows
        return rows

    def add_contact_predictions(self, logits: Tensor, truth: Tensor) -> None:
        """A contact head's logits (P, 7) against the true contact (P, 7; 1
        touching, 0 not, -1 unknown), scored in ``summary()["contact_head"]``."""
        self.contact_predictions.append((logits.float(), truth.float()))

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
        seconds = [f["seconds"] for f in self.frames if f.get("seconds") is not None]
        out["seconds_per_frame"] = statistics.fmean(seconds) if seconds else None
        if self.contact_predictions:
            logits = torch.cat([pair[0] for pair in self.contact_predictions])
            truth = torch.cat([pair[1] for pair in self.contact_predictions])
            out["contact_head"] = contact_head_scores(logits > 0, truth)
        return out


def contact_head_scores(predicted: Tensor, truth: Tensor) -> dict:
    """Accuracy, precision, recall and F1 of contact flags (P, 7) against the
    truth (P, 7; -1 unknown, left out), overall and F1 per segment."""

    def scores(hit: Tensor, true: Tensor) -> dict:
        tp = float((hit & true).sum())
        precision = tp / max(float(hit.sum()), 1.0)
        recall = tp / max(float(true.sum()), 1.0)
        f1 = 2 * precision * recall / (precision + recall) if tp else 0.0
        accuracy = float((hit == true).float().mean()) if len(hit) else None
        return {"accuracy": accuracy, "precision": precision, "recall": recall,
                "f1": f1}  # fmt: skip

    known = truth >= 0
    out = scores(predicted[known], truth[known] > 0)
    out["per_segment"] = {
        name: scores(predicted[:, j][known[:, j]], truth[:, j][known[:, j]] > 0)["f1"]
        for j, name in enumerate(CONTACT_SEGMENTS)
    }
    return out


def _physical_rows(
    vertices: Tensor,
    true_vertices: Tensor,
    true_pose: Tensor,
    true_objects: list,
    pose: Tensor | None,
    objects: list | None,
) -> dict:
    """One person's physical scores (see :meth:`Evaluator.add_people`)."""
    against_truth = physical_scores(camera_to_world(vertices, true_pose), true_objects)
    own = against_truth
    if objects is not None:
        placed = camera_to_world(vertices, true_pose if pose is None else pose)
        own = physical_scores(placed, objects)
    true_world = camera_to_world(true_vertices, true_pose)
    return {
        "physical": own,
        "against_truth": against_truth,
        "ground_truth": physical_scores(true_world, true_objects),
    }


def _means(rows: list[dict], columns) -> dict:
    return {c: _finite_mean(r[c] for r in rows) if rows else None for c in columns}


def _group(rows: list[dict], columns, chosen) -> dict:
    kept = [r for r in rows if chosen(r)]
    return {**_means(kept, columns), "count": len(kept)}


def _person_means(people: list[dict]) -> dict:
    """Pose errors, the physical scores against the prediction at the top level,
    and the same against the truth and of the true bodies, nested."""
    out = _means(people, POSE_COLUMNS)
    out.update(_means([p for p in people if "thigh_error" in p], POSTURE_COLUMNS))
    scored = [p for p in people if "physical" in p]
    out.update(_means([p["physical"] for p in scored], PHYSICAL_COLUMNS))
    for key in ("against_truth", "ground_truth"):
        out[key] = _means([p[key] for p in scored], PHYSICAL_COLUMNS)
    return out
