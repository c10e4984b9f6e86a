import json
import pickle

import numpy as np
import pytest
import torch

from humanscene.body import BodyModel, load_body_model
from humanscene.body.smplx_body import pose_from_smpl, pose_to_smpl
from humanscene.constants import CONTACT_SEGMENTS, SMPL_PARENTS
from humanscene.errors import InputError
from humanscene.geometry import axis_angle_to_matrix


@pytest.fixture(scope="module")
def smpl_folder(tmp_path_factory):
    """A fake SMPL model: random arrays with SMPL's keys and sizes, y up like SMPL."""
    rng = np.random.default_rng(0)
    vertices, joints = 6890, 24
    template = rng.uniform(-0.15, 0.15, (vertices, 3))
    template[:, 1] = rng.uniform(-1.0, 0.7, vertices)  # tall along SMPL's up axis, y
    regressor = rng.random((joints, vertices))
    weights = rng.random((vertices, joints)) ** 8
    data = {
        "v_template": template,
        "shapedirs": rng.normal(0, 0.01, (vertices, 3, 10)),
        "posedirs": rng.normal(0, 0.001, (vertices, 3, 207)),
        "J_regressor": regressor / regressor.sum(1, keepdims=True),
        "kintree_table": np.array([list(SMPL_PARENTS), list(range(joints))]),
        "weights": weights / weights.sum(1, keepdims=True),
        "f": rng.integers(0, vertices, (13776, 3)),
    }
    folder = tmp_path_factory.mktemp("models")
    (folder / "smpl").mkdir()
    with open(folder / "smpl" / "SMPL_NEUTRAL.pkl", "wb") as f:
        pickle.dump(data, f)
    segments = folder / "body_segments"
    segments.mkdir()
    for i, name in enumerate(CONTACT_SEGMENTS):
        (segments / f"{name}.json").write_text(
            json.dumps({"verts_ind": list(range(i * 10, i * 10 + 10))})
        )
    return folder


@pytest.fixture(scope="module")
def smpl(smpl_folder):
    return load_body_model(
        "smpl", model_path=smpl_folder, segments_dir=smpl_folder / "body_segments"
    )


def random_smpl_params(batch, rng):
    global_orient = axis_angle_to_matrix(torch.randn(batch, 3, generator=rng))
    body_pose = axis_angle_to_matrix(0.3 * torch.randn(batch, 23, 3, generator=rng))
    return global_orient, body_pose


def test_follows_the_protocol(smpl):
    assert isinstance(smpl, BodyModel)
    assert smpl.name == "smpl" and len(smpl.pose_joints) == 24 and smpl.shape_dim == 10
    out = smpl(torch.eye(3).repeat(2, 24, 1, 1), torch.zeros(2, 10), torch.zeros(2, 3))
    assert out.vertices.shape == (2, 6890, 3) and out.joints.shape == (2, 24, 3)


def test_canonical_frame_is_z_up_with_root_at_transl(smpl):
    transl = torch.tensor([[0.5, 1.0, 0.9]])
    out = smpl(torch.eye(3).repeat(1, 24, 1, 1), torch.zeros(1, 10), transl)
    extent = out.vertices[0].max(0).values - out.vertices[0].min(0).values
    assert extent[2] > 1.5 > 0.4 > extent[1]  # SMPL's y (up) became z
    assert torch.allclose(out.joints[:, 0], transl, atol=1e-6)


def test_matches_raw_smpl_after_the_frame_change(smpl, smpl_folder, rng):
    import smplx

    raw_model = smplx.SMPLLayer(str(smpl_folder / "smpl" / "SMPL_NEUTRAL.pkl"))
    global_orient, body_pose = random_smpl_params(3, rng)
    betas = torch.randn(3, 10, generator=rng)
    raw = raw_model(
        betas=betas,
        global_orient=global_orient,
        body_pose=body_pose,
        transl=torch.randn(3, 3, generator=rng),
    )
    pose = pose_from_smpl(global_orient, body_pose)
    ours = smpl(pose, betas, raw.joints[:, 0])
    assert torch.allclose(ours.vertices, raw.vertices, atol=1e-5)
    assert torch.allclose(ours.joints, raw.joints[:, :24], atol=1e-5)
    back = pose_to_smpl(pose)
    assert torch.allclose(back[0], global_orient, atol=1e-6)
    assert torch.allclose(back[1], body_pose, atol=1e-6)


def test_segments_come_from_the_given_folder(smpl, smpl_folder):
    assert torch.equal(smpl.segments["L_Hand"], torch.arange(20, 30))
    bare = load_body_model("smpl", model_path=smpl_folder)
    with pytest.raises(InputError, match="segments_dir"):
        _ = bare.segments


def test_bad_segment_files_are_named(smpl_folder, tmp_path):
    folder = tmp_path / "segments"
    folder.mkdir()
    for name in CONTACT_SEGMENTS:
        (folder / f"{name}.json").write_text(json.dumps({"verts_ind": [0, 1, 99999]}))
    body = load_body_model("smpl", model_path=smpl_folder, segments_dir=folder)
    with pytest.raises(InputError, match="L_Leg.json: verts_ind must index"):
        _ = body.segments


def test_missing_and_corrupt_model_files_give_clear_errors(tmp_path):
    with pytest.raises(InputError, match=r"no SMPLX model file found .*licensed"):
        load_body_model("smplx", model_path=tmp_path)
    with pytest.raises(InputError, match="needs model_path"):
        load_body_model("smpl")
    with pytest.raises(InputError, match="unknown body model 'smpl-h'"):
        load_body_model("smpl-h")
    corrupt = tmp_path / "SMPL_NEUTRAL.pkl"
    corrupt.write_bytes(b"not a pickle")
    with pytest.raises(InputError, match="not a readable SMPL model file"):
        load_body_model("smpl", model_path=corrupt)


def test_smplx_drives_22_joints_and_maps_the_hands(fake_smplx_file, rng):
    import smplx

    body = load_body_model("smplx", model_path=fake_smplx_file)
    assert body.name == "smplx" and len(body.pose_joints) == 22
    global_orient, body_pose = random_smpl_params(2, rng)
    body_pose = body_pose[:, :21]
    raw = smplx.SMPLXLayer(str(fake_smplx_file), ext="npz")(
        global_orient=global_orient, body_pose=body_pose, transl=torch.zeros(2, 3)
    )
    ours = body(
        pose_from_smpl(global_orient, body_pose), torch.zeros(2, 10), raw.joints[:, 0]
    )
    assert ours.joints.shape == (2, 24, 3)
    assert torch.allclose(ours.vertices, raw.vertices, atol=1e-5)
    # SMPL's hand joints are SMPL-X's middle-finger knuckles (28, 43)
    assert torch.allclose(ours.joints[:, 22:], raw.joints[:, [28, 43]], atol=1e-5)
