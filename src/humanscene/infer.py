"""The Reconstructor: one image and its 2D detections -> a Scene.

Per frame: BlazePose runs in each person's box (their keypoints, world
landmarks and mask: the shipped HumanNet's inputs); HumanNet regresses every
person in the camera frame in one batch (each one's relation feature reads
all the object boxes). The camera's pose is the given one; without one, the
largest person's in view (gravity = its up as HumanNet gives it, before the
keypoint fit; the floor under its lowest vertex; focal length from the
image size, docs/spec.md §7), or without
people LayoutNet's from the whole image where one is loaded (docs/spec.md
§12), else level at 1.5 m. LayoutNet also gives the room's layout box.
ObjectNet then turns every object crop (one batch) into a world box; once
the boxes are final, each gets its category's template piece stretched to
fill it (parametric parts, kept in ``SceneObject.params``; the refinement
reads the same parts as fractions of the box). Each person's consistency with
BlazePose (projected joints against its keypoints, the rendered body against
its mask) goes into ``meta["consistency"]``. With ``refine`` (the default
of ``from_checkpoint``) each person is first turned and moved onto
BlazePose's torso keypoints (:mod:`humanscene.physics.keypoint_fit`), and
the frame is refined at the end (:mod:`humanscene.physics.refine`); without
it the output is the networks' alone. Preprocessing is the training code's
(``object_net_inputs``, ``human_net_inputs``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from humanscene.body import BodyModel
from humanscene.body.derivatives import shape_derivatives
from humanscene.compiled import default_runtime
from humanscene.constants import BLAZEPOSE_LANDMARKS as LANDMARKS
from humanscene.constants import CONTACT_SEGMENTS
from humanscene.data.crops import box_masks, image_tensor, occlusion_masks
from humanscene.data.detect import PoseFinder, estimate_tensors
from humanscene.data.detections import Detection, Detections, category_ids, clip_box
from humanscene.errors import InputError
from humanscene.furniture import template_furniture
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.boxes2d import box_size
from humanscene.geometry.rotations import matrix_to_axis_angle
from humanscene.metrics.consistency import keypoint_error, mask_iou
from humanscene.models.checkpoints import (
    load_human_net,
    load_layout_net,
    load_object_net,
)
from humanscene.models.human_net import (
    CAMERA_FROM_BODY,
    HumanNet,
    body_model_for,
    camera_frame_body,
    human_net_inputs,
    object_crops,
    pose_in_world,
)
from humanscene.models.layout_net import (
    LayoutNet,
    camera_pose_from_layout,
    layout_inputs,
)
from humanscene.models.object_boxes import decode_boxes
from humanscene.models.object_net import ObjectNet, object_net_inputs
from humanscene.models.runtime import (
    AUTO,
    PRECISIONS,
    auto_precision,
    use_bf16_linears,
    use_runtime,
)
from humanscene.physics.articulation import Articulation, turned_pose
from humanscene.physics.keypoint_fit import fit_to_keypoints
from humanscene.physics.refine import RefineConfig, refine_config, refine_scene
from humanscene.physics.terms import PartLayout
from humanscene.render.renderer import RenderMesh, View, shared_renderer
from humanscene.scene import Camera, Human, Scene, SceneObject, check_intrinsics
from humanscene.weights import LAYOUT_WEIGHTS

DEFAULT_CAMERA_HEIGHT = 1.5  # metres, when neither camera nor person tells


def default_intrinsics(width: int, height: int) -> Tensor:
    """K with ``f = sqrt(W^2 + H^2)`` and the principal point at the centre."""
    f = float(np.hypot(width, height))
    return torch.tensor([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1]])


def camera_pose_from_body(vertices_cam: Tensor, up_cam: Tensor) -> Tensor:
    """world_from_camera (4, 4) with z along ``up_cam`` (camera frame), the
    camera's heading along world +y, and the floor (z = 0) under the lowest
    body vertex."""
    z = torch.nn.functional.normalize(up_cam, dim=0)
    height = -(vertices_cam @ z).min()
    return camera_pose_from_layout(z[None], height[None])[0]


def furnished(category: str, box: Box3D, box2d: Tensor) -> SceneObject:
    """A predicted box with its category's template piece stretched to fill it."""
    piece = template_furniture(category, box.size.double().numpy())
    params = {**piece.params(), "template": True}
    return SceneObject(category, box, box2d, params=params)


def predicted_contact(logits: Tensor | None, meta: dict) -> list[dict] | None:
    """Per person, the contact head's verdict per segment (probability over
    a half), its probabilities into ``meta["contact"]``; None without a head."""
    if logits is None:
        return None
    chance = torch.sigmoid(logits.float())
    meta["contact"] = [
        {
            name: round(float(p), 3)
            for name, p in zip(CONTACT_SEGMENTS, row, strict=True)
        }
        for row in chance
    ]
    return [
        {name: bool(p > 0.5) for name, p in zip(CONTACT_SEGMENTS, row, strict=True)}
        for row in chance
    ]


def touching(humans: list[Human]) -> Tensor | None:
    """(P, 7) bool: the segments each person touches with, where every person
    has them (the contact head's), else None."""
    if not humans or any(h.contact is None for h in humans):
        return None
    return torch.tensor(
        [[bool(h.contact.get(name)) for name in CONTACT_SEGMENTS] for h in humans]
    )


class TrunkSamples:
    """The image trunks' calibration inputs, recorded once (on the first
    call) by reconstructing the calibration frames without the refinement,
    their camera's pose withheld so that LayoutNet's trunk runs too; a
    trunk's batches as float32 arrays."""

    def __init__(self, reconstructor, trunks: list[torch.nn.Module], frames) -> None:
        self.reconstructor, self.trunks, self.frames = reconstructor, trunks, frames
        self.batches: dict[int, list[np.ndarray]] | None = None

    def __call__(self, module: torch.nn.Module) -> list[np.ndarray]:
        if self.batches is None:
            self.batches = {id(m): [] for m in self.trunks}
            if self.frames is not None:
                self._record()
        return self.batches.get(id(module), [])

    def _record(self) -> None:
        def keep(module, args):
            if len(args[0]):
                batch = args[0].detach().float().contiguous().numpy().copy()
                self.batches[id(module)].append(batch)

        hooks = [m.register_forward_pre_hook(keep) for m in self.trunks]
        reconstructor = self.reconstructor
        refine, reconstructor.refine = reconstructor.refine, None
        try:
            for image, detections, camera in self.frames(reconstructor.body):
                reconstructor(image, detections, intrinsics=camera.K)
        finally:
            reconstructor.refine = refine
            for hook in hooks:
                hook.remove()


class Reconstructor:
    """ObjectNet + HumanNet + body model, ready for frames.

    Args:
        object_net, human_net: trained networks (``load_object_net``,
            ``load_human_net``).
        body: the body model HumanNet was trained with.
        precision: ``"bf16"`` (the image trunks in bfloat16, but HumanNet's
            and LayoutNet's EfficientNet-Lite0, and the large linear layers'
            weights, :func:`~humanscene.models.runtime.use_bf16_linears`; the
            rest in float32), ``"32"``, ``"int8"`` (OpenVINO: the trunks
            quantized, the large linear layers as under bf16, the rest
            float32), or ``"auto"`` (the default): int8 on OpenVINO where the
            CPU has int8 dot products but no AMX and ``calibration`` is
            given, else bf16 (:func:`~humanscene.models.runtime.auto_precision`);
            ``self.precision`` holds the one chosen.
        layout_net: optional LayoutNet (``load_layout_net``): without a camera
            pose, it gives the pose and the room's layout box.
        refine: the joint refinement's settings (:mod:`humanscene.physics.refine`),
            or None for the pure feed-forward output (the paper's protocol).
        runtime: where the networks' image trunks run
            (:mod:`humanscene.models.runtime`): ``"openvino"`` (the default
            where it is installed) or ``"torch"``. The networks' trunks are
            switched in place: networks shared by two Reconstructors run as
            the one made last sets them.
        calibration: for ``"int8"``, a callable of the body model giving
            calibration frames, (image, detections, camera) each
            (:func:`humanscene.synth.calibration.calibration_frames`); called
            only when a trunk's quantized IR is not cached yet.
    """

    def __init__(
        self,
        object_net: ObjectNet,
        human_net: HumanNet,
        body: BodyModel,
        precision: str = AUTO,
        layout_net: LayoutNet | None = None,
        refine: RefineConfig | None = None,
        runtime: str | None = None,
        calibration: Callable[[BodyModel], list] | None = None,
    ) -> None:
        if precision not in (AUTO, *PRECISIONS):
            raise InputError(
                f"precision must be one of {(AUTO, *PRECISIONS)}; got {precision!r}"
            )
        channels_last = torch.channels_last
        self.object_net = object_net.eval().to(memory_format=channels_last)
        self.human_net = human_net.eval().to(memory_format=channels_last)
        self.body = body
        self.layout_net = None if layout_net is None else layout_net.eval()
        self.refine = refine
        self.runtime = runtime or default_runtime()  # checked by use_runtime
        if precision == AUTO:
            precision = auto_precision(self.runtime, calibration is not None)
        self.precision = precision
        trunks = self.object_net.trunk_inputs() + self.human_net.trunk_inputs()
        if self.layout_net is not None:
            trunks += self.layout_net.trunk_inputs()
        self._pose_finder = None
        self._articulations: dict[tuple[str, ...], Articulation] = {}
        samples = None
        modules = [m for m, _ in trunks]
        if precision == "int8":
            samples = TrunkSamples(self, modules, calibration)
        use_runtime(trunks, self.runtime, precision, samples)
        for network in (self.object_net, self.human_net, self.layout_net):
            if network is not None:
                use_bf16_linears(network, precision, modules)

    @classmethod
    def from_checkpoint(
        cls,
        object_ckpt: str | Path | None = None,
        human_ckpt: str | Path | None = None,
        precision: str = AUTO,
        layout_ckpt: str | Path | None = None,
        refine: bool | RefineConfig = True,
        runtime: str | None = None,
        calibration: Callable[[BodyModel], list] | None = None,
    ) -> Reconstructor:
        """A Reconstructor from ``objectnet.pt`` and ``humannet.pt`` files (or
        packed ``.safetensors``); the shipped weights where one is None. The
        LayoutNet of ``layout_ckpt``, else the shipped one where there is one;
        the joint refinement with its default settings, or ``refine``'s, unless
        it is False; ``calibration`` as for the class."""
        human = load_human_net(human_ckpt)
        layout = None
        if layout_ckpt is not None or LAYOUT_WEIGHTS.is_file():
            layout = load_layout_net(layout_ckpt)
        return cls(load_object_net(object_ckpt), human, body_model_for(human.config),
                   precision, layout, refine_config(refine),
                   runtime, calibration)  # fmt: skip

    def pose_finder(self):
        """BlazePose on the Reconstructor's runtime, loaded on first use (None
        where mediapipe is missing and the HumanNet does not need it)."""
        if self._pose_finder is None:
            try:
                self._pose_finder = PoseFinder(runtime=self.runtime)
            except InputError:
                if self.human_net.reads_blazepose:
                    raise
                return None
        return self._pose_finder

    def see_people(self, image: np.ndarray, people: list[Detection]) -> list:
        """BlazePose in each person's box (:meth:`PoseFinder.in_boxes`, the
        people in parallel): what HumanNet reads and the consistency scores
        compare with; None for a person it finds nothing in, or for all when
        it is unavailable."""
        finder = self.pose_finder()
        if finder is None:
            return [None] * len(people)
        return finder.in_boxes(image, [person.box2d for person in people])

    def _silhouettes(self, vertices_world: Tensor, camera: Camera) -> Tensor:
        """(P, H, W) bool: each body drawn alone by ``camera``."""
        renderer = shared_renderer(camera.width, camera.height)
        faces = self.body.faces.numpy()
        meshes = [
            RenderMesh(v.double().numpy(), faces, instance=p)
            for p, v in enumerate(vertices_world)
        ]
        view = View.from_camera(camera)
        return torch.from_numpy(renderer.silhouettes(meshes, view, range(len(meshes))))

    @torch.no_grad()
    def __call__(
        self,
        image: np.ndarray | Tensor,
        detections: Detections,
        camera: Camera | None = None,
        intrinsics: Tensor | None = None,
    ) -> Scene:
        """Reconstruct one frame.

        Args:
            image: (H, W, 3) uint8 RGB.
            detections: its objects and people (every person is reconstructed,
                in one batch; none gives the furniture alone).
            camera: intrinsics and pose; estimated when None (see module doc).
            intrinsics: (3, 3) K when only the intrinsics are known (Total3D's
                ``cam_K.txt``): the pose is estimated as without a camera.
        """
        stages: dict[str, float] = {}
        start = time.perf_counter()
        image = torch.as_tensor(np.array(image))  # a writable copy
        if image.dim() != 3 or image.shape[2] != 3 or image.dtype != torch.uint8:
            raise InputError(
                f"image must be (H, W, 3) uint8 RGB; got {tuple(image.shape)} "
                f"{image.dtype}"
            )
        height, width = image.shape[:2]
        images = image_tensor(image)[None]
        meta: dict = {
            "generator": "humanscene.Reconstructor",
            "networks": f"trunks on {self.runtime}, {self.precision}",
        }
        if detections.skipped:
            meta["skipped_detections"] = (
                f"classes without a counterpart here: {sorted(set(detections.skipped))}"
            )
        if camera is not None and intrinsics is not None:
            raise InputError("give a camera or intrinsics, not both")
        if intrinsics is not None:
            K = check_intrinsics(intrinsics, "intrinsics").float()
        elif camera is None:
            K = default_intrinsics(width, height)
            meta["focal"] = "from the image size: f = sqrt(W^2 + H^2)"
        else:
            if (camera.width, camera.height) != (width, height):
                raise InputError(
                    f"camera is {camera.width}x{camera.height}, the image "
                    f"{width}x{height}"
                )
            K = camera.K.float()
        objects, people = detections.objects, detections.people
        boxes2d = (
            torch.stack([o.box2d for o in objects]) if objects else torch.zeros(0, 4)
        )
        world_from_camera, layout = None, None
        if camera is not None:
            world_from_camera = camera.world_from_camera.float()
        elif self.layout_net is not None:
            t0 = time.perf_counter()
            layout_pose, layout = self._layout(images, K, meta)
            stages["layout"] = time.perf_counter() - t0
            if not people:  # with people, theirs is better (docs/results.md)
                world_from_camera = layout_pose
                meta["camera_pose"] = "estimated by LayoutNet"
        humans, people_cam, seen = [], None, []
        if people:
            t0 = time.perf_counter()
            seen = self.see_people(image.numpy(), people)
            stages["blazepose"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            object_features = self._object_features(images, boxes2d)
            pred, people_cam = self._people(
                images, people, seen, boxes2d, K, world_from_camera, object_features
            )
            stages["human"] = time.perf_counter() - t0
            if world_from_camera is None and self.human_net.floor_encoder is not None:
                meta["person_floor"] = (
                    "camera pose unknown: the bodies were placed without floor "
                    "information"
                )
            network_roots = pred.pose[:, 0]
            if self.refine is not None and self.refine.keypoint_fit:
                t0 = time.perf_counter()
                pred, people_cam = self._keypoint_fit(
                    pred, people_cam, people, seen, K, meta
                )
                stages["keypoint_fit"] = time.perf_counter() - t0
            if world_from_camera is None:
                boxes = torch.stack([clip_box(p.box2d, width, height) for p in people])
                first = int(box_size(boxes).prod(dim=1).argmax())
                up = CAMERA_FROM_BODY @ network_roots[first] @ torch.tensor([0.0, 0, 1])
                world_from_camera = camera_pose_from_body(people_cam[0][first], up)
                meta["camera_pose"] = (
                    "estimated: gravity from the up direction HumanNet gave the "
                    "largest person in view, the floor under their lowest vertex"
                )
            count = len(people)
            pose, transl = pose_in_world(
                pred.pose, pred.transl, world_from_camera.expand(count, 4, 4)
            )
            contact = predicted_contact(pred.contact_logits, meta)
            for p, person in enumerate(people):
                found = seen[p]
                humans.append(
                    Human(self.body.name, pose[p], pred.shape[p], transl[p],
                          clip_box(person.box2d, width, height),
                          keypoints2d=person.keypoints if found is None
                          else found.keypoints,
                          mask=person.mask if found is None else found.mask,
                          contact=None if contact is None else contact[p])
                )  # fmt: skip
        else:
            meta["people"] = "none given or found: the furniture alone"
        if world_from_camera is None:
            world_from_camera = torch.eye(4)
            world_from_camera[:3, :3] = torch.tensor(
                [[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]
            )  # level camera looking along +y
            world_from_camera[2, 3] = DEFAULT_CAMERA_HEIGHT
            meta["camera_pose"] = (
                f"assumed: level, {DEFAULT_CAMERA_HEIGHT} m above the floor"
            )
        out_camera = Camera(K, width, height, world_from_camera)
        boxes = Box3D.stack([])
        if objects:
            t0 = time.perf_counter()
            person_masks = [None if found is None else found.mask for found in seen]
            boxes = self._objects(
                images, objects, boxes2d, people, person_masks, K, world_from_camera
            )
            stages["objects"] = time.perf_counter() - t0
        if self.refine is not None and (humans or objects):
            t0 = time.perf_counter()
            humans, boxes, people_cam = self._refined(
                humans, objects, boxes, people_cam, out_camera, meta
            )
            stages["refine"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        scene_objects = [
            furnished(o.category, boxes[k], o.box2d) for k, o in enumerate(objects)
        ]
        stages["furniture"] = time.perf_counter() - t0
        if people:
            t0 = time.perf_counter()
            meta["consistency"] = self._consistency(
                people, seen, people_cam, out_camera
            )
            stages["consistency"] = time.perf_counter() - t0
        stages["total"] = time.perf_counter() - start
        meta["seconds"] = {k: round(v, 4) for k, v in stages.items()}
        return Scene(out_camera, scene_objects, humans, meta=meta, layout=layout)

    def _layout(self, images, K, meta: dict):
        """LayoutNet's camera pose (its level frame as the world) and the
        room's layout box in it; what it estimated goes into ``meta``."""
        pred = self.layout_net(*layout_inputs(images, K[None]))
        pitch, roll = (float(torch.rad2deg(a[0])) for a in pred.pitch_roll())
        height = float(pred.height[0])
        meta["layout"] = (
            f"LayoutNet: pitch {pitch:.1f} deg, roll {roll:.1f} deg, the camera "
            f"{height:.2f} m over the floor"
        )
        pose = camera_pose_from_layout(pred.up, pred.height)[0]
        return pose, pred.box()[0]

    def _object_features(self, images, boxes2d) -> Tensor | None:
        """HumanNet's features of the frame's objects (each once, however
        many people they are related to; None without a relation)."""
        if self.human_net.relation is None:
            return None
        frames = torch.zeros(len(boxes2d), dtype=torch.long)
        crops = object_crops(self.human_net, images, boxes2d, frames)
        return self.human_net.object_features(crops)

    def _people(
        self, images, people, seen, boxes2d, K, world_from_camera, object_features
    ):
        """HumanNet on every person at once, each against all the objects
        (their features from :meth:`_object_features`); its output and the
        bodies' camera-frame vertices and joints."""
        count = len(people)
        person_boxes = torch.stack([p.box2d for p in people])
        objects = len(boxes2d)
        pose = (
            None if world_from_camera is None else world_from_camera.expand(count, 4, 4)
        )
        zeros = torch.zeros(count * objects, dtype=torch.long)
        inputs = human_net_inputs(
            self.human_net, images, person_boxes, K.expand(count, 3, 3),
            boxes2d.repeat(count, 1),
            torch.arange(count).repeat_interleave(objects),
            pose, **estimate_tensors(seen, *images.shape[-2:]),
            person_images=torch.zeros(count, dtype=torch.long),
            object_images=zeros,
            object_features=None if object_features is None
            else object_features.repeat(count, 1),
        )  # fmt: skip
        pred = self.human_net(**inputs)
        return pred, camera_frame_body(self.body, pred)

    @staticmethod
    def _keypoint_fit(pred, people_cam, people, seen, K, meta: dict):
        """HumanNet's output and bodies with each person BlazePose sees turned
        and moved onto its torso keypoints (a Detection's own keypoints
        stand in for BlazePose's where it found nothing)."""
        vertices, joints = people_cam
        keypoints = torch.zeros(len(people), LANDMARKS, 3)
        for p, person in enumerate(people):
            given = person.keypoints if seen[p] is None else seen[p].keypoints
            if given is not None:
                keypoints[p] = given
        boxes = torch.stack([p.box2d for p in people])
        seated = None
        if pred.contact_logits is not None:  # the contact head's seated people
            seated = pred.contact_logits[:, CONTACT_SEGMENTS.index("gluteus")] > 0
        fit = fit_to_keypoints(joints, keypoints, boxes, K, seated=seated)
        pelvis = joints[:, 0].float()
        moved = (fit.apply(vertices.float(), pelvis), fit.apply(joints.float(), pelvis))
        turn = CAMERA_FROM_BODY
        root = turn.T @ fit.rotation @ turn @ pred.pose[:, 0].float()
        pose = torch.cat([root[:, None].to(pred.pose), pred.pose[:, 1:]], dim=1)
        transl = (pred.transl.float() + fit.translation).to(pred.transl)
        angles = torch.rad2deg(matrix_to_axis_angle(fit.rotation).norm(dim=-1))
        meta["keypoint_fit"] = [
            {"turn_deg": round(float(a), 1), "move_m": round(float(m), 3)}
            if done else None
            for a, m, done in zip(
                angles, fit.translation.norm(dim=-1), fit.fitted, strict=True
            )
        ]  # fmt: skip
        return dataclasses.replace(pred, pose=pose, transl=transl), moved

    def _consistency(self, people, seen, people_cam, camera: Camera) -> list[dict]:
        """Per person: the 2D joint error against BlazePose's keypoints (over
        the box's longer side) and the silhouette's IoU with its mask."""
        vertices_cam, joints_cam = people_cam
        masked = [p for p, f in enumerate(seen) if f is not None and f.mask is not None]
        silhouettes = {}  # only the bodies with a mask to score are drawn
        if masked:
            bodies = vertices_cam[masked]
            drawn = self._silhouettes(camera.to_world(bodies), camera)
            silhouettes = dict(zip(masked, drawn, strict=True))
        scores = []
        for p, found in enumerate(seen):
            if found is None:
                scores.append({"keypoint_error": None, "mask_iou": None})
                continue
            error = keypoint_error(
                joints_cam[p], camera.K, found.keypoints, people[p].box2d
            )
            iou = None if found.mask is None else mask_iou(silhouettes[p], found.mask)
            scores.append({
                "keypoint_error": None if error is None else round(error, 4),
                "mask_iou": None if iou is None else round(iou, 4),
            })  # fmt: skip
        return scores

    def _objects(
        self, images, objects, boxes2d, people, person_masks, K, world_from_camera
    ):
        height, width = images.shape[-2:]
        frames = torch.zeros(len(objects), dtype=torch.long)
        masks = torch.stack(
            [
                o.mask
                if o.mask is not None
                else box_masks(o.box2d[None], height, width)[0]
                for o in objects
            ]
        )
        if people:
            union = torch.zeros(height, width, dtype=torch.bool)
            for person, seen_mask in zip(people, person_masks, strict=True):
                mask = person.mask if person.mask is not None else seen_mask
                if mask is None:
                    mask = box_masks(person.box2d[None], height, width)[0]
                union |= mask
            masks = occlusion_masks(masks, union)
        categories = category_ids([o.category for o in objects])
        count = len(objects)
        intrinsics = K.expand(count, 3, 3)
        poses = world_from_camera.expand(count, 4, 4)
        crops, occlusion = object_net_inputs(
            self.object_net, images, boxes2d, frames, masks
        )
        pred = self.object_net(
            crops, occlusion, boxes2d, categories, frames, intrinsics, poses
        )
        return decode_boxes(pred.float(), boxes2d, categories, intrinsics, poses)

    def _refined(self, humans, objects, boxes, people_cam, camera: Camera, meta: dict):
        """The people, the objects' boxes and the camera-frame bodies after
        the joint refinement (the objects as their templates' parts); its
        terms before and after go into ``meta["refine"]``."""
        if people_cam is None:
            vertices = torch.zeros(0, int(self.body.faces.max()) + 1, 3)
            joints = torch.zeros(0, 1, 3)
        else:
            vertices, joints = people_cam
        count = len(humans)
        try:
            segments = self.body.segments
        except InputError:  # SMPL-X without PROX's segment files: no contact term
            segments = None
        articulation = self._articulation()
        shape_change, posed = None, {}  # posed: the turned or reshaped bodies
        if count and (articulation is not None or self.refine.reshape):
            pose0, shape0, transl0 = (
                torch.stack([getattr(h, k) for h in humans]).float()
                for k in ("pose", "shape", "transl")
            )
            if self.refine.reshape:
                shape_change = shape_derivatives(self.body, pose0, shape0, transl0)

        def posed_body(turns: Tensor | None, reshape: Tensor | None) -> Tensor:
            pose, shape = pose0, shape0
            if turns is not None:
                pose = turned_pose(pose, articulation.joints, turns)
            if reshape is not None:
                shape = shape + reshape
            with torch.autocast("cpu", enabled=False):
                posed["body"] = self.body(pose, shape, transl0)
            posed["pose"], posed["shape"] = pose, shape
            return posed["body"].vertices

        result = refine_scene(
            camera.to_world(vertices.reshape(-1, 3)).view(vertices.shape),
            camera.to_world(joints.reshape(-1, 3)).view(joints.shape),
            torch.stack([h.box2d for h in humans]) if count else torch.zeros(0, 4),
            segments, boxes,
            PartLayout.from_templates([o.category for o in objects]),
            torch.stack([o.box2d for o in objects]) if objects
            else torch.zeros(0, 4),
            camera.K, camera.world_from_camera, (camera.width, camera.height),
            self.refine, touching(humans), articulation, shape_change, posed_body,
        )  # fmt: skip
        meta["refine"] = {
            k: {"before": a, "after": b} for k, (a, b) in result.energy.items()
        }
        move = result.translation
        humans = [
            dataclasses.replace(
                h, transl=h.transl + move[p].to(h.transl),
                **({} if not posed else {"pose": posed["pose"][p].to(h.pose),
                                         "shape": posed["shape"][p].to(h.shape)}),
            )
            for p, h in enumerate(humans)
        ]  # fmt: skip
        if posed:
            out = posed["body"]
            people_cam = (
                camera.to_camera(out.vertices + move[:, None]),
                camera.to_camera(out.joints + move[:, None]),
            )
        elif people_cam is not None:
            offset = move @ camera.world_from_camera[:3, :3].float()
            people_cam = (vertices + offset[:, None], joints + offset[:, None])
        return humans, result.objects, people_cam

    def _articulation(self) -> Articulation | None:
        """The refinement's joints to turn for this body model, built once."""
        names = tuple(self.refine.articulated)
        if not names:
            return None
        if names not in self._articulations:
            self._articulations[names] = Articulation.of(self.body, names)
        return self._articulations[names]
