import json

import pytest

from humanscene.cli import main


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_demo_reconstructs_an_unseen_room(tmp_path, capsys):
    """The shipped weights on one frame: exports written, the GLB loads, and the
    metrics are those of a trained model, not of noise."""
    import trimesh

    assert main(["demo", "--out", str(tmp_path), "--frames", "1"]) == 0
    printed = capsys.readouterr().out
    assert "| mean |" in printed
    folder = tmp_path / "frame_00"
    names = {p.name for p in folder.iterdir()}
    assert {
        "scene.json",
        "scene.glb",
        "overlay.png",
        "views.png",
        "truth.json",
    } <= names
    glb = trimesh.load(folder / "scene.glb")
    truth = json.loads((folder / "truth.json").read_text())
    assert len(glb.geometry) == len(truth["objects"]) + 2
    (row,) = json.loads((tmp_path / "metrics.json").read_text())["frames"].values()
    assert row["pa_mpjpe"] < 200 and row["mpjpe"] < 1000
    assert 0 <= row["iou3d"] <= 1 and 0 <= row["non_collision"] <= 1
    assert main(["demo", "--out", str(tmp_path / "none"), "--frames", "0"]) == 2
    assert not (tmp_path / "none").exists()
