import json
import math

import pytest
import torch

from humanscene import Box3D, Camera, Human, Scene, SceneFormatError, SceneObject
from humanscene.cli import main
from humanscene.geometry import rotation_z
from humanscene.scene import mask_from_rle, mask_to_rle


def make_scene() -> Scene:
    camera = Camera(
        K=torch.tensor([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]),
        width=640,
        height=480,
        world_from_camera=torch.tensor(
            [[1.0, 0, 0, 0], [0, 0, 1, -3], [0, -1, 0, 1.5], [0, 0, 0, 1]]
        ),
    )
    mask = torch.zeros(480, 640, dtype=torch.bool)
    mask[100:200, 50:90] = True
    chair = SceneObject(
        "chair",
        Box3D.from_yaw(
            torch.tensor([0.5, 1.0, 0.45]), torch.tensor([0.5, 0.5, 0.9]), 0.3
        ),
        torch.tensor([50.0, 100, 90, 200]),
        mask=mask,
        mesh_vertices=torch.rand(8, 3),
        mesh_faces=torch.tensor([[0, 1, 2], [2, 3, 4]]),
        params={"legs": 4},
    )
    table = SceneObject(
        "table",
        Box3D.from_yaw(torch.zeros(3) + 0.4, torch.tensor([1.2, 0.8, 0.75]), -1.0),
        torch.tensor([300.0, 200, 500, 300]),
    )
    pose = torch.eye(3).repeat(24, 1, 1)
    pose[0] = rotation_z(torch.tensor(0.7))
    human = Human(
        "anny",
        pose,
        torch.full((6,), 0.5),
        torch.tensor([0.0, 1.0, 0.9]),
        torch.tensor([200.0, 50, 300, 400]),
        keypoints2d=torch.rand(17, 3),
        interaction="sit",
        contact={"gluteus": True, "back": False},
    )
    return Scene(camera, [chair, table], [human], image="rgb.png", meta={"seed": 3})


def assert_same_scene(a: Scene, b: Scene) -> None:
    assert a.to_dict() == b.to_dict()
    assert torch.equal(a.camera.K, b.camera.K)
    assert torch.equal(a.objects[0].mask, b.objects[0].mask)
    assert torch.equal(a.humans[0].pose, b.humans[0].pose)
    assert torch.equal(a.objects[1].box.rotation, b.objects[1].box.rotation)


def test_json_round_trip_is_exact():
    scene = make_scene()
    again = Scene.from_json(scene.to_json())
    assert_same_scene(scene, again)
    assert again.objects[0].params == {"legs": 4}
    assert again.humans[0].contact == {"gluteus": True, "back": False}
    assert again.image == "rgb.png" and again.meta == {"seed": 3}


def test_save_load_round_trip_leaves_no_temporary_files(tmp_path):
    scene = make_scene()
    path = scene.save(tmp_path / "out" / "scene.json")
    assert_same_scene(scene, Scene.load(path))
    assert sorted(p.name for p in path.parent.iterdir()) == ["scene.json"]


def test_rle_round_trip_and_coco_layout():
    mask = torch.zeros(3, 4, dtype=torch.bool)
    mask[0, 0] = mask[1, 0] = mask[2, 3] = True
    rle = mask_to_rle(mask)
    # column-major, starting with a (possibly empty) run of zeros
    assert rle == {"size": [3, 4], "counts": [0, 2, 9, 1]}
    assert torch.equal(mask_from_rle(rle), mask)


def test_object_boxes_stack():
    boxes = make_scene().object_boxes()
    assert boxes.batch_shape == (2,)
    assert torch.allclose(boxes.yaw, torch.tensor([0.3, -1.0]))


def broken(edit) -> dict:
    data = make_scene().to_dict()
    edit(data)
    return data


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["objects"][1].pop("box"), "objects[1].box is missing"),
        (lambda d: d.pop("camera"), "camera is missing"),
        (
            lambda d: d["objects"][0]["box"].update(size=[0.5, 0.0, 1.0]),
            "objects[0].box.size must be positive",
        ),
        (
            lambda d: d["objects"][0]["box"].update(center=[1.0, 2.0]),
            "objects[0].box.center must have shape 3",
        ),
        (
            lambda d: d["humans"][0].update(transl=[0.0, math.nan, 1.0]),
            "humans[0].transl must be finite",
        ),
        (
            lambda d: d["camera"].update(K=[[1, 0, 0], [0, 0, 0], [0, 0, 1]]),
            "camera.K must have positive focal lengths",
        ),
        (
            lambda d: d["camera"].update(K=[[-5, 0, 0], [0, 5, 0], [0, 0, 1]]),
            "camera.K must have positive focal lengths",
        ),
        (
            lambda d: d["camera"].update(K=[[5, 0, 0], [0, 5, 0], [0, 1, 1]]),
            "last row 0 0 1",
        ),
        (lambda d: d["camera"].update(width=-5), "camera.width must be a positive"),
        (lambda d: d["camera"].update(width=10**30), "camera.width must be at most"),
        (
            lambda d: d["objects"][0].update(category="spaceship"),
            "objects[0].category must be one of chair, sofa",
        ),
        (
            lambda d: d["humans"][0].update(body_model="smurf"),
            "body_model must be one of",
        ),
        (
            lambda d: d["humans"][0].update(pose=d["humans"][0]["pose"][:3]),
            "humans[0].pose must have shape 24x3x3",
        ),
        (
            lambda d: d["humans"][0].update(shape=[0.5, 0.5]),
            "humans[0].shape must have shape 6",
        ),
        (
            lambda d: d["humans"][0]["pose"][3][0].__setitem__(0, 2.0),
            "humans[0].pose[3] must be a rotation",
        ),
        (
            lambda d: d["objects"][1].update(box2d=[600, 10, 700, 50]),
            "outside the 640x480 image",
        ),
        (
            lambda d: d["objects"][1].update(box2d=[60, 10, 50, 50]),
            "x0 < x1",
        ),
        (
            lambda d: d["objects"][0]["box"].update(
                rotation=[[1, 0, 0], [0, 0, -1], [0, 1, 0]]
            ),
            "gravity-aligned",
        ),
        (
            lambda d: d["objects"][0]["mask"].update(size=[10, 10], counts=[100]),
            "mask must be a (height, width) = (480, 640)",
        ),
        (lambda d: d.update(version=99), "version 99 is not supported"),
        (lambda d: d.update(format="other"), "format must be 'humanscene.scene'"),
    ],
)
def test_bad_scenes_are_rejected_with_the_field_named(edit, message):
    with pytest.raises(SceneFormatError, match="^my.json: ") as error:
        Scene.from_dict(broken(edit), source="my.json")
    assert message in str(error.value)


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(SceneFormatError, match="no such file"):
        Scene.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SceneFormatError, match=r"bad.json: not valid JSON .* line 1"):
        Scene.load(bad)


def test_cli_validate_reports_without_traceback(tmp_path, capsys):
    good = make_scene().save(tmp_path / "good.json")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(broken(lambda d: d["humans"][0].pop("shape"))))
    assert main(["validate", str(good)]) == 0
    assert main(["validate", str(good), str(bad)]) == 1
    out = capsys.readouterr()
    assert "ok: " in out.out and "2 objects, 1 humans, 640x480" in out.out
    assert "humans[0].shape is missing" in out.err
    assert "Traceback" not in out.err


def test_json_that_breaks_parsers_is_one_error_per_file(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    huge = tmp_path / "huge.json"
    huge.write_text('{"format": "humanscene.scene", "version": ' + "9" * 5000 + "}")
    good = make_scene().save(tmp_path / "good.json")
    assert main(["validate", str(deep), str(huge), str(good)]) == 1
    out = capsys.readouterr()
    assert out.err.count("invalid: ") == 2 and "ok: " in out.out
    assert "Traceback" not in out.err
