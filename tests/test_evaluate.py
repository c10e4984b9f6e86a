import json

import pytest
from PIL import Image

from humanscene.cli import main

TOP_LEVEL = ("iou3d", "iou_bev", "iou_2d", "non_collision", "contact", "mpjpe", "v2v",
             "pa_mpjpe", "pa_v2v", "seconds_per_frame", "per_category",
             "per_interaction")  # fmt: skip


def test_eval_writes_metrics_report_plots_and_sheet(
    synth_root, tiny_checkpoints, tmp_path, capsys
):
    out = tmp_path / "eval"
    code = main([
        "eval", "--data", str(synth_root), "--split", "all", "--limit", "3",
        "--object-ckpt", str(tiny_checkpoints / "objectnet.pt"),
        "--human-ckpt", str(tiny_checkpoints / "humannet.pt"), "--out", str(out),
        "--compare",
    ])  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert "Table 1" in printed and "Table 6" in printed
    assert "per category" not in printed  # the tables alone
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(TOP_LEVEL) <= set(metrics)
    assert metrics["frames"] == 3 and metrics["people"] == 3
    assert 0 <= metrics["iou3d"] <= 1 and metrics["seconds_per_frame"] > 0
    assert (
        sum(r["count"] for r in metrics["per_category"].values()) == metrics["objects"]
    )
    report = (out / "report.md").read_text()
    for heading in ("Table 1", "Table 3", "Table 4", "Table 6", "per category"):
        assert heading in report
    alone = metrics["networks_alone"]
    assert alone["refine"] is False and alone["frames"] == 3
    assert "| humanscene, refined |" in report
    assert "| humanscene, networks alone |" in report
    for name in ("per_category.png", "errors.png", "time_vs_iou.png"):
        assert Image.open(out / name).size[0] > 100
    sheet = Image.open(out / "qualitative.png")
    assert sheet.size[1] == 3 * 160  # one row per frame (3 frames, all shown)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--data", "/nonexistent/data"], "no such dataset folder"),
        (["--ckpt", "x.pt"], "not --ckpt"),
        (["--limit", "0"], "--limit must be at least 1"),
        (["--compare", "--no-refine"], "--compare sets the refined beside"),
    ],
)
def test_eval_errors_are_named(synth_root, extra, message, tmp_path, capsys):
    args = ["eval", "--data", str(synth_root), "--split", "all",
            "--out", str(tmp_path / "out"), *extra]  # fmt: skip
    assert main(args) != 0
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_box_masks_are_for_scene_and_object_evaluations(synth_root, tmp_path, capsys):
    args = ["eval", "human", "--data", str(synth_root), "--masks", "box",
            "--out", str(tmp_path / "out")]  # fmt: skip
    assert main(args) != 0
    assert "--masks applies to eval scene and eval object" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_scene_evaluation_from_boxes_alone(synth_root, tiny_checkpoints, tmp_path):
    """--masks box: the Reconstructor sees the true 2D boxes and no masks."""
    out = tmp_path / "eval"
    code = main([
        "eval", "--data", str(synth_root), "--split", "all", "--limit", "1",
        "--object-ckpt", str(tiny_checkpoints / "objectnet.pt"),
        "--human-ckpt", str(tiny_checkpoints / "humannet.pt"), "--masks", "box",
        "--no-refine", "--out", str(out),
    ])  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["masks"] == "box" and 0 <= metrics["iou3d"] <= 1
    assert "true 2D boxes without masks" in (out / "report.md").read_text()
