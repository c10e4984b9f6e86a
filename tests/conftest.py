"""Shared fixtures. The anny body model is built once per machine (cache folder).

The networks' trunks run eagerly here unless a test names a runtime
(``$HUMANSCENE_RUNTIME``, inherited by the CLI's subprocesses): converting
every freshly initialised network for OpenVINO would take seconds each.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from humanscene.constants import SMPL_PARENTS

os.environ.setdefault("HUMANSCENE_RUNTIME", "torch")


@pytest.fixture(scope="session")
def anny_body():
    from humanscene.body import load_body_model

    return load_body_model("anny")


@pytest.fixture(scope="session")
def grace_hopper() -> np.ndarray:
    """matplotlib's sample photo: a head-and-shoulders portrait, 512 x 600."""
    from pathlib import Path

    import matplotlib
    from PIL import Image

    path = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    return np.asarray(Image.open(path).convert("RGB"))


@pytest.fixture
def rng() -> torch.Generator:
    return torch.Generator().manual_seed(0)


@pytest.fixture(scope="session")
def synth_root(tmp_path_factory):
    """A small synthetic dataset (3 rooms x 3 frames), written once per test run."""
    from humanscene.synth.generate import SynthConfig, run_synth

    root = tmp_path_factory.mktemp("synth") / "data"
    run_synth(root, SynthConfig(rooms=3, frames_per_room=3, seed=0), progress=False)
    return root


@pytest.fixture(scope="session")
def fake_smplx_file(tmp_path_factory):
    """A fake SMPL-X model (.npz): 55 joints, flat-hand PCA, 10 betas."""
    rng = np.random.default_rng(1)
    vertices, joints, faces = 10475, 55, 20908
    parents = list(SMPL_PARENTS[:22]) + [15, 15, 15]  # jaw and eyes hang on the head
    for wrist, base in ((20, 25), (21, 40)):
        for finger in range(5):
            first = base + 3 * finger
            parents += [wrist, first, first + 1]
    template = rng.uniform(-0.15, 0.15, (vertices, 3))
    template[:, 1] = rng.uniform(-1.0, 0.7, vertices)
    regressor = rng.random((joints, vertices))
    weights = rng.random((vertices, joints)) ** 8
    path = tmp_path_factory.mktemp("smplx") / "SMPLX_NEUTRAL.npz"
    np.savez(
        path,
        v_template=template,
        shapedirs=rng.normal(0, 0.01, (vertices, 3, 20)),
        posedirs=rng.normal(0, 0.001, (vertices, 3, (joints - 1) * 9)),
        J_regressor=regressor / regressor.sum(1, keepdims=True),
        kintree_table=np.array([parents, list(range(joints))]),
        weights=weights / weights.sum(1, keepdims=True),
        f=rng.integers(0, vertices, (faces, 3)),
        hands_componentsl=np.eye(45),
        hands_meanl=np.zeros(45),
        hands_componentsr=np.eye(45),
        hands_meanr=np.zeros(45),
        lmk_faces_idx=rng.integers(0, faces, 51),
        lmk_bary_coords=np.full((51, 3), 1 / 3),
    )
    return path


@pytest.fixture(scope="session")
def tiny_reconstructor(anny_body):
    """A Reconstructor of small untrained networks (fast; not the shipped ones)."""
    from humanscene.config import HumanNetConfig, ObjectNetConfig
    from humanscene.infer import Reconstructor
    from humanscene.models import build_human_net, build_object_net

    torch.manual_seed(0)
    objects = build_object_net(
        ObjectNetConfig(backbone="resnet18", crop_size=64, mask=True)
    )
    human = build_human_net(
        HumanNetConfig(backbone="resnet18", crop_size=64, object_backbone="resnet18",
                       object_crop_size=32, hidden=64),
        anny_body,
    )  # fmt: skip
    return Reconstructor(objects, human, anny_body)


@pytest.fixture(scope="session")
def tiny_checkpoints(tiny_reconstructor, tmp_path_factory):
    """A folder with ``objectnet.pt`` and ``humannet.pt`` of the tiny networks."""
    from humanscene.models import save_network

    folder = tmp_path_factory.mktemp("tiny_checkpoints")
    for net, name in ((tiny_reconstructor.object_net, "objectnet.pt"),
                      (tiny_reconstructor.human_net, "humannet.pt")):  # fmt: skip
        save_network(net, net.config, folder / name)
    return folder
