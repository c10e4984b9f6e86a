import dataclasses

import numpy as np
import pytest
import torch

from humanscene.constants import CONTACT_SEGMENTS
from humanscene.data.detections import Detections
from humanscene.data.synth import SynthDataset
from humanscene.errors import InputError
from humanscene.infer import (
    camera_pose_from_body,
    default_intrinsics,
    predicted_contact,
    touching,
)


@pytest.fixture(scope="module")
def reconstructor(tiny_reconstructor):
    return tiny_reconstructor


@pytest.fixture(scope="module")
def frame(synth_root):
    sample = SynthDataset(synth_root, "all")[0]
    return sample.image.numpy(), sample.scene


def test_default_intrinsics():
    K = default_intrinsics(300, 400)
    assert K[0, 0] == K[1, 1] == 500 and K[0, 2] == 150 and K[1, 2] == 200


def test_camera_pose_from_a_standing_body(frame, anny_body):
    """The true body seen by the true camera: the estimate puts world z along the
    body's up and the floor under its lowest vertex, as the true camera does."""
    _, scene = frame
    human = scene.humans[0]
    world = anny_body(human.pose[None], human.shape[None], human.transl[None])
    camera_from_world = scene.camera.camera_from_world
    vertices_cam = scene.camera.to_camera(world.vertices[0])
    up_cam = camera_from_world[:3, :3] @ torch.tensor([0.0, 0, 1])
    estimate = camera_pose_from_body(vertices_cam, up_cam)
    assert torch.allclose(
        estimate[:3, :3] @ up_cam, torch.tensor([0.0, 0, 1]), atol=1e-5
    )
    lowest = world.vertices[0, :, 2].min()
    true_height = scene.camera.world_from_camera[2, 3]
    assert torch.allclose(estimate[2, 3], true_height - lowest, atol=1e-4)
    assert torch.allclose(
        estimate[:3, :3] @ estimate[:3, :3].T, torch.eye(3), atol=1e-5
    )


@pytest.mark.parametrize("with_camera", [True, False])
def test_reconstruct_a_frame_and_export_it(reconstructor, frame, tmp_path, with_camera):
    import trimesh

    from humanscene.export import export_scene

    image, truth = frame
    detections = Detections.from_scene(truth)
    camera = truth.camera if with_camera else None
    scene = reconstructor(image, detections, camera)
    assert len(scene.objects) == len(truth.objects) and len(scene.humans) == 1
    assert all(torch.isfinite(o.box.center).all() for o in scene.objects)
    assert scene.objects[0].params["template"] and scene.objects[0].params["parts"]
    if with_camera:
        assert torch.equal(
            scene.camera.world_from_camera, truth.camera.world_from_camera
        )
    else:
        assert "estimated" in scene.meta["camera_pose"]
        assert scene.camera.K[0, 0] == pytest.approx(np.hypot(*image.shape[:2]))
    assert scene.meta["seconds"]["total"] > 0
    assert scene.meta["networks"] == f"trunks on torch, {reconstructor.precision}"
    written = export_scene(scene, image, tmp_path, reconstructor.body)
    names = {p.name for p in written}
    assert names == {"scene.json", "scene.glb", "views.png", "overlay.png"}
    glb = trimesh.load(tmp_path / "scene.glb")
    assert len(glb.geometry) == len(scene.objects) + 2  # objects, body, floor


def test_without_a_camera_pose_layoutnet_gives_it_and_the_room(
    reconstructor, frame, tmp_path
):
    """With a LayoutNet and no camera pose: the scene carries its layout box
    (saved in scene.json, drawn as floor and walls in scene.glb); without
    people the camera stands at its height over the floor with its up; the
    meta says so."""
    import trimesh

    from humanscene.export import export_scene
    from humanscene.infer import Reconstructor
    from humanscene.models.layout_net import LayoutNet
    from humanscene.scene import Scene

    torch.manual_seed(0)
    with_layout = Reconstructor(
        reconstructor.object_net, reconstructor.human_net, reconstructor.body,
        "32", LayoutNet(backbone="resnet18"),
    )  # fmt: skip
    image, truth = frame
    scene = with_layout(image, Detections.from_scene(truth))
    assert scene.meta["layout"].startswith("LayoutNet: pitch")
    assert "the largest person in view" in scene.meta["camera_pose"]  # with people
    furniture = with_layout(
        image, Detections(objects=Detections.from_scene(truth).objects)
    )
    assert furniture.meta["camera_pose"] == "estimated by LayoutNet"
    height = float(furniture.meta["layout"].split(" m over")[0].split()[-1])
    assert float(furniture.camera.world_from_camera[2, 3]) == pytest.approx(
        height, abs=0.01
    )
    layout = scene.layout
    assert layout is not None and float(layout.center[2]) == pytest.approx(
        float(layout.size[2]) / 2
    )
    pose = scene.camera.world_from_camera
    assert torch.allclose(pose[:3, :3] @ pose[:3, :3].T, torch.eye(3), atol=1e-5)
    export_scene(scene, image, tmp_path, with_layout.body)
    saved = Scene.load(tmp_path / "scene.json").layout
    assert torch.allclose(saved.size, layout.size)
    glb = trimesh.load(tmp_path / "scene.glb")
    assert {f"wall_{k}" for k in range(4)} <= set(glb.graph.nodes)
    with_camera = with_layout(image, Detections.from_scene(truth), truth.camera)
    assert with_camera.layout is None


def test_bad_image_is_named(reconstructor, frame):
    image, truth = frame
    with pytest.raises(InputError, match="uint8 RGB"):
        reconstructor(image[..., 0], Detections.from_scene(truth))


def reconstruct_args(folder, detections: str, checkpoints) -> list[str]:
    """``reconstruct`` of ``folder/photo.png`` with a detections file there and
    the tiny networks."""
    return [
        "reconstruct", str(folder / "photo.png"),
        "--detections", str(folder / detections),
        "--object-ckpt", str(checkpoints / "objectnet.pt"),
        "--human-ckpt", str(checkpoints / "humannet.pt"),
    ]  # fmt: skip


def test_reconstruct_command_and_its_errors(
    reconstructor, tiny_checkpoints, frame, tmp_path, capsys
):
    import json

    from PIL import Image

    from humanscene.cli import main

    image, truth = frame
    Image.fromarray(image).save(tmp_path / "photo.png")
    detections = {
        "objects": [
            {"category": o.category, "box": o.box2d.tolist()} for o in truth.objects
        ],
        "people": [{"box": truth.humans[0].box2d.tolist()}],
    }
    (tmp_path / "det.json").write_text(json.dumps(detections))
    (tmp_path / "camera.json").write_text(json.dumps(truth.camera.to_dict()))
    args = reconstruct_args(tmp_path, "det.json", tiny_checkpoints)
    out = tmp_path / "out"
    assert (
        main([*args, "--camera", str(tmp_path / "camera.json"), "--out", str(out)]) == 0
    )
    assert (out / "scene.glb").exists() and (out / "overlay.png").exists()
    capsys.readouterr()

    (tmp_path / "bad.json").write_text("{oops")
    detections["people"][0]["box"] = [1000, 1000, 1100, 1100]
    (tmp_path / "outside.json").write_text(json.dumps(detections))
    cases = [
        ([args[0], str(tmp_path / "none.png"), *args[2:]], "no such image file"),
        ([*args[:3], str(tmp_path / "bad.json"), *args[4:]], "not valid JSON"),
        ([*args[:3], str(tmp_path / "outside.json"), *args[4:]], "outside the"),
        (
            [*args[:-1], str(tiny_checkpoints / "objectnet.pt")],
            "not a HumanNet checkpoint",
        ),
        ([*args, "--camera", str(tmp_path / "det.json")], "camera"),
    ]
    for i, (case, message) in enumerate(cases):
        failed = tmp_path / f"failed_{i}"
        assert main([*case, "--out", str(failed)]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (message, err)
        assert not failed.exists()
    (tmp_path / "a_file").write_text("not a folder")
    assert main([*args, "--out", str(tmp_path / "a_file")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("humanscene: error:") and "a_file" in err


def test_reconstructs_total3d_inputs(tiny_checkpoints, frame, tmp_path, capsys):
    """Total3D's detections.json (NYU-40 classes) and cam_K.txt, end to end: the
    file's K is the camera's, the pose is estimated, unknown classes are named."""
    import json

    from PIL import Image

    from humanscene.cli import main
    from humanscene.scene import Scene

    image, truth = frame
    Image.fromarray(image).save(tmp_path / "photo.png")
    nyu = {"cabinet": "night_stand", "shelf": "bookshelf"}
    detections = [
        {"bbox": o.box2d.tolist(), "class": nyu.get(o.category, o.category)}
        for o in truth.objects
    ]
    detections += [{"bbox": truth.humans[0].box2d.tolist(), "class": "person"}]
    detections += [{"bbox": [1, 1, 20, 20], "class": "lamp"}]
    (tmp_path / "detections.json").write_text(json.dumps(detections))
    K = truth.camera.K
    np.savetxt(tmp_path / "cam_K.txt", K.numpy())
    args = reconstruct_args(tmp_path, "detections.json", tiny_checkpoints)
    out = tmp_path / "out"
    assert (
        main([*args, "--intrinsics", str(tmp_path / "cam_K.txt"), "--out", str(out)])
        == 0
    )
    printed = capsys.readouterr().out
    assert "skipped detections" in printed and "lamp" in printed
    scene = Scene.load(out / "scene.json")
    assert torch.allclose(scene.camera.K, K)
    assert "estimated" in scene.meta["camera_pose"]
    assert [o.category for o in scene.objects] == [o.category for o in truth.objects]
    assert len(scene.humans) == 1

    pose_less = {
        k: v for k, v in truth.camera.to_dict().items() if k != "world_from_camera"
    }
    (tmp_path / "camera.json").write_text(json.dumps(pose_less))
    out = tmp_path / "out_camera"
    assert (
        main([*args, "--camera", str(tmp_path / "camera.json"), "--out", str(out)]) == 0
    )
    assert "estimated" in Scene.load(out / "scene.json").meta["camera_pose"]
    capsys.readouterr()

    bad = {
        "short.txt": ("1 0 0\n0 1 0\n", "3 lines of 3 numbers"),
        "words.txt": ("a b c\n0 1 0\n0 0 1\n", "not 3 lines of 3 numbers"),
        "negative.txt": ("-500 0 10\n0 500 10\n0 0 1\n", "positive focal lengths"),
        "missing.txt": (None, "no such intrinsics file"),
    }
    for name, (text, message) in bad.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        failed = tmp_path / f"failed_{name}"
        code = main([*args, "--intrinsics", str(tmp_path / name), "--out", str(failed)])
        err = capsys.readouterr().err
        assert code == 2 and message in err and "Traceback" not in err, (name, err)
        assert not failed.exists()


def reconstruct_grace_hopper(tmp_path, finder: str):
    """Grace Hopper's portrait (matplotlib's sample photo) reconstructed by
    the command line with the shipped weights; her Human, their joints and
    the Scene."""
    import json
    from pathlib import Path

    import matplotlib

    from humanscene.body import load_body_model
    from humanscene.cli import main
    from humanscene.scene import Scene

    photo = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    args = ["reconstruct", str(photo), "--out", str(tmp_path / "out")]
    if finder == "hand-written box":
        (tmp_path / "det.json").write_text(json.dumps({"people": [{"box": BOX}]}))
        args += ["--detections", str(tmp_path / "det.json")]
    assert main(args) == 0
    scene = Scene.load(tmp_path / "out" / "scene.json")
    (human,) = scene.humans
    body = load_body_model(human.body_model)
    out = body(human.pose[None], human.shape[None], human.transl[None])
    return human, out.joints[0], scene


@pytest.mark.parametrize("finder", ["hand-written box", "found"])
def test_reconstructs_a_real_photo_with_the_shipped_weights(tmp_path, finder):
    """With a box of her visible, cut-off body or the one found (NanoDet's,
    made BlazePose's, which extends past the frame to the whole body): the
    body stands upright in the camera's view and its head projects onto her
    face or cap."""
    _, joints, scene = reconstruct_grace_hopper(tmp_path, finder)
    joints_cam = scene.camera.to_camera(joints)
    up_cam = joints_cam[15] - joints_cam[0]  # pelvis to head
    assert up_cam[1] < -0.8 * up_cam.norm()  # upright: the head above the pelvis
    head = scene.camera.project(joints[15:16])[0]
    assert FACE[0] < head[0] < FACE[2] and FACE[1] < head[1] < FACE[3], head
    assert scene.meta["consistency"][0]["keypoint_error"] is not None
    if finder == "found":
        assert scene.meta["detections"].startswith("found by NanoDet")


def test_a_portrait_body_has_her_shoulders(tmp_path):
    """The body's shoulders project onto hers, where BlazePose puts them,
    within a tenth of the box (HumanNet alone puts them 80 px apart, hers are
    340: the keypoint fit turns and moves the body onto her torso)."""
    human, joints, scene = reconstruct_grace_hopper(tmp_path, "hand-written box")
    assert scene.meta["keypoint_fit"][0]["move_m"] > 0.2
    shoulders = scene.camera.project(joints[[16, 17]])
    seen = human.keypoints2d[[11, 12], :2]  # BlazePose's left and right shoulder
    side = float((human.box2d[2:] - human.box2d[:2]).max())
    assert ((shoulders - seen).norm(dim=1) < 0.1 * side).all(), (shoulders, seen)


BOX = [10, 24, 512, 600]  # her visible body, by eye
FACE = [150, 15, 390, 340]  # her face and cap (its top at y = 15), by eye


def test_every_person_is_reconstructed_and_none_gives_the_furniture(
    reconstructor, frame
):
    """Two people go through HumanNet in one batch, each related to the
    objects alone: the first comes out as it does on its own. No person: the
    furniture alone, on an assumed camera, and the meta says so."""
    image, truth = frame
    alone = Detections.from_scene(truth)
    both = Detections.from_scene(truth)
    second = both.people[0].box2d + torch.tensor([-20.0, 0, -20, 0])
    both.people.append(type(both.people[0])("person", second.clamp_min(0)))
    one, two = reconstructor(image, alone), reconstructor(image, both)
    assert len(one.humans) == 1 and len(two.humans) == 2
    assert torch.allclose(one.humans[0].pose, two.humans[0].pose, atol=1e-4)
    assert torch.allclose(one.humans[0].transl, two.humans[0].transl, atol=1e-4)
    assert len(two.meta["consistency"]) == 2
    score = two.meta["consistency"][0]
    assert set(score) == {"keypoint_error", "mask_iou"}
    nobody = reconstructor(image, Detections(objects=alone.objects))
    assert nobody.humans == [] and len(nobody.objects) == len(truth.objects)
    assert "furniture alone" in nobody.meta["people"]
    assert "assumed" in nobody.meta["camera_pose"]


def test_a_scene_without_people_exports_and_scores(reconstructor, frame, tmp_path):
    """Furniture alone: scene.json, the glTF, the views and the overlay are
    written, and the evaluator scores its boxes with no person columns."""
    import trimesh

    from humanscene.export import export_scene
    from humanscene.metrics.evaluator import Evaluator

    image, truth = frame
    empty = type(truth)(truth.camera, truth.objects, [], meta={})
    objects = Detections(objects=Detections.from_scene(truth).objects)
    scene = reconstructor(image, objects, truth.camera)
    names = {p.name for p in export_scene(scene, image, tmp_path, reconstructor.body)}
    assert names == {"scene.json", "scene.glb", "views.png", "overlay.png"}
    assert len(trimesh.load(tmp_path / "scene.glb").geometry) == len(scene.objects) + 1
    row = Evaluator(reconstructor.body).add(scene, empty)
    assert 0 <= row["iou3d"] <= 1 and "mpjpe" not in row


def test_the_joint_refinement_moves_people_and_furniture_toward_plausible(
    reconstructor, frame
):
    """With the refinement on: its terms fall (penetration, objects off the
    floor), the objects come down to the floor, each still its template piece,
    and the camera-frame body follows (its consistency is scored after)."""
    from humanscene.infer import Reconstructor
    from humanscene.physics.refine import RefineConfig

    image, truth = frame
    refining = Reconstructor(
        reconstructor.object_net, reconstructor.human_net, reconstructor.body,
        "32", refine=RefineConfig(keypoint_fit=False),
    )  # fmt: skip
    detections = Detections.from_scene(truth)
    plain = reconstructor(image, detections, truth.camera)
    scene = refining(image, detections, truth.camera)
    energy = scene.meta["refine"]
    total = {k: sum(v[k] for v in energy.values()) for k in ("before", "after")}
    assert total["after"] < total["before"]
    assert energy["floor"]["after"] <= energy["floor"]["before"]

    def off_floor(objects):
        return sum(abs(float(o.box.center[2] - o.box.size[2] / 2)) for o in objects)

    assert off_floor(scene.objects) < 0.9 * off_floor(plain.objects)
    assert all(obj.params["template"] for obj in scene.objects)
    assert "refine" in scene.meta["seconds"] and "refine" not in plain.meta
    assert "keypoint_fit" not in scene.meta and "keypoint_fit" not in plain.meta
    moved = scene.humans[0].transl - plain.humans[0].transl
    assert float(moved.norm()) < 0.5


def test_the_refinement_turns_only_the_articulated_joints(reconstructor, frame):
    """With ``articulated`` joints, the people's local rotations change at
    those joints alone, a little; with ``reshape``, their shape alone."""
    from humanscene.constants import SMPL_JOINT_NAMES
    from humanscene.infer import Reconstructor
    from humanscene.physics.articulation import ARTICULATED
    from humanscene.physics.refine import RefineConfig

    image, truth = frame
    detections = Detections.from_scene(truth)
    scenes = {}
    for name, joints, reshape in (
        ("rigid", (), False), ("turned", ARTICULATED, False), ("reshaped", (), True)
    ):  # fmt: skip
        config = RefineConfig(keypoint_fit=False, articulated=joints, reshape=reshape)
        refining = Reconstructor(
            reconstructor.object_net, reconstructor.human_net, reconstructor.body,
            "32", refine=config,
        )  # fmt: skip
        scenes[name] = refining(image, detections, truth.camera)
    rigid, turned = (scenes[n].humans[0].pose for n in ("rigid", "turned"))
    chosen = torch.tensor([n in ARTICULATED for n in SMPL_JOINT_NAMES])
    assert torch.allclose(rigid[~chosen], turned[~chosen], atol=1e-5)
    change = (rigid[chosen] - turned[chosen]).abs().amax()
    assert 0 < float(change) < 0.3
    assert "person_bend" in scenes["turned"].meta["refine"]
    assert "person_bend" not in scenes["rigid"].meta["refine"]
    rigid, reshaped = scenes["rigid"].humans[0], scenes["reshaped"].humans[0]
    assert torch.allclose(rigid.pose, reshaped.pose)
    assert 1e-4 < float((rigid.shape - reshaped.shape).abs().max()) < 0.1
    assert "person_reshape" in scenes["reshaped"].meta["refine"]
    assert scenes["turned"].meta["consistency"][0].keys() == {
        "keypoint_error",
        "mask_iou",
    }


def test_the_contact_heads_verdicts_go_to_the_people_and_the_refinement():
    from humanscene.scene import Human

    logits = torch.full((2, 7), -4.0)
    logits[0, CONTACT_SEGMENTS.index("gluteus")] = 2.0
    meta = {}
    contact = predicted_contact(logits, meta)
    assert contact[0]["gluteus"] and not any(contact[1].values())
    assert meta["contact"][0]["gluteus"] == pytest.approx(0.881, abs=1e-3)
    assert predicted_contact(None, meta) is None
    person = Human("anny", torch.eye(3).expand(24, 3, 3), torch.full((6,), 0.5),
                   torch.zeros(3), torch.tensor([0.0, 0, 10, 10]))  # fmt: skip
    flags = touching([dataclasses.replace(person, contact=c) for c in contact])
    assert flags.shape == (2, 7) and flags.sum() == 1
    assert touching([person]) is None  # no head, no verdicts


def test_the_openvino_runtime_gives_the_eager_scene(
    reconstructor, frame, tmp_path, monkeypatch
):
    """The trunks compiled by OpenVINO (float32) reconstruct the frame as the
    eager ones do; the networks' weights stay."""
    pytest.importorskip("openvino")
    from humanscene.infer import Reconstructor

    monkeypatch.setenv("HUMANSCENE_CACHE", str(tmp_path))
    image, truth = frame
    detections = Detections.from_scene(truth)
    nets = reconstructor.object_net, reconstructor.human_net, reconstructor.body
    state = {k: v.clone() for k, v in nets[1].state_dict().items()}
    try:
        eager = Reconstructor(*nets, "32", runtime="torch")(
            image, detections, truth.camera
        )
        compiled = Reconstructor(*nets, "32", runtime="openvino")
        assert compiled.runtime == "openvino"
        scene = compiled(image, detections, truth.camera)
    finally:  # the shared networks back as the fixture made them
        Reconstructor(*nets, reconstructor.precision, runtime="torch")
    assert len(list((tmp_path / "openvino").glob("*/model.xml"))) == 4
    for a, b in zip(scene.objects, eager.objects, strict=True):
        assert torch.allclose(a.box.center, b.box.center, atol=1e-3)
        assert torch.allclose(a.box.size, b.box.size, atol=1e-3)
    for a, b in zip(scene.humans, eager.humans, strict=True):
        assert torch.allclose(a.transl, b.transl, atol=1e-3)
        assert torch.allclose(a.pose, b.pose, atol=1e-3)
    assert all(torch.equal(v, nets[1].state_dict()[k]) for k, v in state.items())


def test_int8_calibrates_every_trunk_on_synthetic_frames_once(
    reconstructor, frame, tmp_path, monkeypatch
):
    """--precision int8: each trunk quantized from its inputs on the
    calibration frames (LayoutNet's too), cached; a second Reconstructor
    reads the cache and calibrates nothing."""
    pytest.importorskip("nncf")
    import functools

    from humanscene.infer import Reconstructor
    from humanscene.models.layout_net import LayoutNet
    from humanscene.synth.calibration import calibration_frames

    monkeypatch.setenv("HUMANSCENE_CACHE", str(tmp_path))
    image, truth = frame
    detections = Detections.from_scene(truth)
    nets = reconstructor.object_net, reconstructor.human_net, reconstructor.body
    torch.manual_seed(0)
    layout = LayoutNet(backbone="resnet18", hidden=32)
    made = []

    def frames(body):
        made.append(body)
        return calibration_frames(body, rooms=1, frames_per_room=2)

    try:
        eager = Reconstructor(*nets, "32", runtime="torch")(
            image, detections, truth.camera
        )
        scene = Reconstructor(
            *nets, "int8", layout, runtime="openvino", calibration=frames
        )(image, detections, truth.camera)
        assert made == [nets[2]]
        assert len(list((tmp_path / "openvino").glob("*-int8/model.xml"))) == 5
        never = functools.partial(pytest.fail, "calibrated again")
        Reconstructor(*nets, "int8", layout, runtime="openvino", calibration=never)
        from humanscene.models import runtime

        monkeypatch.setattr(runtime, "cpu_flags", lambda: {"avx512_vnni"})
        auto = Reconstructor(*nets, layout_net=layout, runtime="openvino",
                             calibration=never)  # fmt: skip
        assert auto.precision == "int8"  # VNNI, no AMX: read from the cache
        assert Reconstructor(*nets, runtime="torch").precision == "bf16"
        with pytest.raises(InputError, match="openvino only"):
            Reconstructor(*nets, "int8", runtime="torch")
    finally:  # the shared networks back as the fixture made them
        Reconstructor(*nets, reconstructor.precision, runtime="torch")
    assert len(scene.objects) == len(eager.objects) > 0
    for a, b in zip(scene.objects, eager.objects, strict=True):
        assert not torch.equal(a.box.size, b.box.size)  # quantized
        assert torch.allclose(a.box.size, b.box.size, atol=0.1)
