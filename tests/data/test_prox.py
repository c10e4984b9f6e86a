"""The PROX reader on a small fake PROX tree the test writes."""

import json
import math
import pickle

import numpy as np
import pytest
import torch
from PIL import Image

from humanscene.body import load_body_model
from humanscene.constants import CONTACT_SEGMENTS
from humanscene.data import ProxDataset
from humanscene.errors import InputError
from humanscene.geometry import axis_angle_to_matrix, rotation_z

RECORDING = "MPH16_00034_01"
FRAME = "s001_frame_00001__00.00.00.029"
K = [[150.0, 0.0, 96.0], [0.0, 150.0, 54.0], [0.0, 0.0, 1.0]]


def cam2world() -> np.ndarray:
    # a camera 2 m up looking along world +y, pitched down 20 degrees
    pitch = math.radians(20)
    forward = np.array([0.0, math.cos(pitch), -math.sin(pitch)])
    right = np.array([1.0, 0.0, 0.0])
    down = np.cross(forward, right)
    out = np.eye(4)
    out[:3, :3] = np.stack([right, down, forward], axis=1)
    out[:3, 3] = [0.2, -1.0, 2.0]
    return out


@pytest.fixture(scope="module")
def prox_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("prox")
    color = root / "recordings" / RECORDING / "Color"
    color.mkdir(parents=True)
    image = np.zeros((108, 192, 3), dtype=np.uint8)
    image[:, :20] = 255  # a white band on the left of the stored (mirrored) image
    Image.fromarray(image).save(color / f"{FRAME}.jpg", quality=100)
    Image.fromarray(image).save(color / "s001_frame_00002__00.00.00.062.jpg")  # no fit
    (root / "recordings" / "BasementSittingBooth_00142_01" / "Color").mkdir(
        parents=True
    )
    (root / "cam2world").mkdir()
    (root / "cam2world" / "MPH16.json").write_text(json.dumps(cam2world().tolist()))
    (root / "calibration").mkdir()
    (root / "calibration" / "Color.json").write_text(json.dumps({"camera_mtx": K}))
    fit_dir = root / "PROXD" / RECORDING / "results" / FRAME
    fit_dir.mkdir(parents=True)
    fit = {
        "global_orient": np.array([[math.pi, 0.0, 0.0]]),  # upright in the camera frame
        "body_pose": np.random.default_rng(0).normal(0, 0.2, (1, 63)),
        "betas": np.random.default_rng(1).normal(0, 1, (1, 10)),
        "transl": np.array([[0.1, 0.3, 3.0]]),
    }
    with open(fit_dir / "000.pkl", "wb") as f:
        pickle.dump(fit, f)
    boxes = root / "bbox3d" / RECORDING
    boxes.mkdir(parents=True)
    basis = rotation_z(torch.tensor(0.4)).double().numpy().T  # rows: box x, y, z axes
    basis = basis[[0, 2, 1]]  # the vertical axis second, as Total3D's y-up boxes
    objects = [
        {
            "category": "sofa",
            "centroid": [0.5, 2.5, 0.4],
            "basis": basis.tolist(),
            "coeffs": [0.9, 0.45, 0.4],
        }
    ]
    (boxes / "bbox3d.json").write_text(json.dumps(objects))
    segments = root / "body_segments"
    segments.mkdir()
    for i, name in enumerate(CONTACT_SEGMENTS):
        (segments / f"{name}.json").write_text(
            json.dumps({"verts_ind": list(range(i, i + 5))})
        )
    return root, fit


@pytest.fixture(scope="module")
def smplx_body(fake_smplx_file):
    return load_body_model("smplx", model_path=fake_smplx_file)


def test_reads_the_test_split_with_fits(prox_root, smplx_body):
    root, _ = prox_root
    data = ProxDataset(root, smplx_body, split="test")
    assert len(data) == 1  # the frame without a fit and the train scene are left out
    with pytest.raises(InputError, match="no train frames"):
        ProxDataset(root, smplx_body, split="train")


def test_image_is_unmirrored_and_camera_comes_from_the_files(prox_root, smplx_body):
    root, _ = prox_root
    sample = ProxDataset(root, smplx_body)[0]
    assert sample.image.shape == (108, 192, 3)
    assert (
        sample.image[:, -10:].float().mean() > 250
        and sample.image[:, :10].float().mean() < 5
    )
    assert torch.allclose(sample.scene.camera.K, torch.tensor(K))
    assert torch.allclose(
        sample.scene.camera.world_from_camera,
        torch.tensor(cam2world(), dtype=torch.float32),
    )


def test_human_matches_the_fit_moved_into_the_world(
    prox_root, smplx_body, fake_smplx_file
):
    import smplx

    root, fit = prox_root
    human = ProxDataset(root, smplx_body)[0].scene.humans[0]
    ours = smplx_body(human.pose[None], human.shape[None], human.transl[None]).vertices[
        0
    ]
    raw = smplx.SMPLXLayer(str(fake_smplx_file), ext="npz")(
        betas=torch.tensor(fit["betas"], dtype=torch.float32),
        global_orient=axis_angle_to_matrix(
            torch.tensor(fit["global_orient"], dtype=torch.float32)
        ),
        body_pose=axis_angle_to_matrix(
            torch.tensor(fit["body_pose"], dtype=torch.float32).reshape(1, 21, 3)
        ),
        transl=torch.tensor(fit["transl"], dtype=torch.float32),
    ).vertices[0]
    transform = torch.tensor(cam2world(), dtype=torch.float32)
    expected = raw @ transform[:3, :3].T + transform[:3, 3]
    assert torch.allclose(ours, expected, atol=1e-4)
    assert (human.box2d[2:] > human.box2d[:2]).all()


def test_object_boxes_become_gravity_aligned(prox_root, smplx_body):
    root, _ = prox_root
    (sofa,) = ProxDataset(root, smplx_body)[0].scene.objects
    assert sofa.category == "sofa"
    assert torch.allclose(sofa.box.size, torch.tensor([1.8, 0.8, 0.9]))
    assert float(sofa.box.yaw) == pytest.approx(0.4, abs=1e-5)
    assert torch.allclose(sofa.box.center, torch.tensor([0.5, 2.5, 0.4]))


def test_object_classes_map_onto_ours_and_others_are_left_out(prox_root, smplx_body):
    root, _ = prox_root
    path = root / "bbox3d" / RECORDING / "bbox3d.json"
    (sofa,) = json.loads(path.read_text())
    objects = [sofa, {**sofa, "class": "Night_Stand"}, {**sofa, "category": "lamp"}]
    objects[1].pop("category")
    path.write_text(json.dumps(objects))
    try:
        scene = ProxDataset(root, smplx_body)[0].scene
    finally:
        path.write_text(json.dumps([sofa]))  # the module's tree as it was
    assert [o.category for o in scene.objects] == ["sofa", "cabinet"]


def test_bad_trees_give_clear_errors(tmp_path, prox_root, smplx_body):
    with pytest.raises(InputError, match="no recordings/ folder"):
        ProxDataset(tmp_path, smplx_body)
    root, _ = prox_root
    fit = root / "PROXD" / RECORDING / "results" / FRAME / "000.pkl"
    saved = fit.read_bytes()
    try:
        with open(fit, "wb") as f:
            pickle.dump({"pose_embedding": np.zeros((1, 32))}, f)
        with pytest.raises(InputError, match="decode it with VPoser"):
            ProxDataset(root, smplx_body)[0]
    finally:
        fit.write_bytes(saved)


def test_eval_reads_a_prox_tree_with_an_smplx_human_net(
    prox_root, fake_smplx_file, tiny_checkpoints, tmp_path, capsys
):
    """``humanscene eval`` on a PROX root: its test frame through the
    Reconstructor with an SMPL-X HumanNet, scored against the PROX fit; an
    anny HumanNet is refused with the fix named."""
    from humanscene.cli import main
    from humanscene.config import HumanNetConfig
    from humanscene.models import build_human_net, save_network

    root, _ = prox_root
    config = HumanNetConfig(
        body_model="smplx", body_model_path=str(fake_smplx_file),
        backbone="resnet18", crop_size=64, object_backbone="resnet18",
        object_crop_size=32, hidden=64,
    )  # fmt: skip
    human = build_human_net(config)
    save_network(human, config, tmp_path / "humannet.pt")
    args = ["eval", "--data", str(root), "--split", "test", "--precision", "32",
            "--object-ckpt", str(tiny_checkpoints / "objectnet.pt")]  # fmt: skip
    out = tmp_path / "eval"
    code = main(
        [*args, "--human-ckpt", str(tmp_path / "humannet.pt"), "--out", str(out)]
    )
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["frames"] == 1 and metrics["people"] == 1
    assert metrics["per_category"]["sofa"]["count"] == 1
    assert 0 <= metrics["iou3d"] <= 1 and metrics["mpjpe"] > 0
    assert (out / "report.md").exists() and (out / "qualitative.png").exists()
    anny = tiny_checkpoints / "humannet.pt"
    capsys.readouterr()
    refused = main([*args, "--human-ckpt", str(anny), "--out", str(tmp_path / "no")])
    assert refused != 0
    assert "SMPL-X" in capsys.readouterr().err and not (tmp_path / "no").exists()
