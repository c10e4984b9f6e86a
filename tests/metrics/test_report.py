import pytest

from humanscene.metrics.columns import COLUMNS, PHYSICAL_COLUMNS, POSE_COLUMNS
from humanscene.metrics.report import (
    auc_markdown,
    bench_markdown,
    cell,
    demo_markdown,
    human_metrics_markdown,
    markdown_table,
    object_metrics_markdown,
    report_markdown,
)


def test_a_table_and_its_cells():
    assert (
        markdown_table(["a", "b"], [["1", "2"]]) == "| a | b |\n|---|---|\n| 1 | 2 |\n"
    )
    assert cell(None, "iou3d") == "-"
    assert cell(0.123456, "iou3d") == "0.1235" and cell(12.345, "yaw_error") == "12.3"
    assert all(c.higher_is_better is not None for k, c in COLUMNS.items()
               if k in (*POSE_COLUMNS, *PHYSICAL_COLUMNS))  # fmt: skip


def summary(**extra) -> dict:
    """An Evaluator summary with one category and one kind."""
    physical = {c: 0.5 for c in PHYSICAL_COLUMNS}
    row = {"iou3d": 0.4, "iou_bev": 0.5, "iou_2d": 0.7, "size_error": 0.1,
           "yaw_error": 12.0, "center_error": 0.2, "count": 2}  # fmt: skip
    person = {**{c: 100.0 for c in POSE_COLUMNS}, **physical, "count": 1}
    return {**row, **person, "objects": 2, "people": 1, "frames": 1,
            "per_category": {"chair": row}, "per_interaction": {"sit": person},
            "against_truth": physical, "ground_truth": physical,
            "object_penetration_rate": 0.0, "true_object_penetration_rate": None,
            "seconds_per_frame": 0.1, **extra}  # fmt: skip


def test_module_tables_list_overall_then_groups():
    objects = object_metrics_markdown(summary())
    assert objects.splitlines()[0].startswith("| category | objects | IoU3D |")
    assert "| all | 2 | 0.4000 |" in objects and "| chair | 2 |" in objects
    people = human_metrics_markdown(summary())
    assert "| all | 1 | 100.00 |" in people and "| sit | 1 |" in people


def test_the_report_has_the_papers_tables():
    text = report_markdown({"ours": summary(), "other": summary(iou3d=0.3)}, "data")
    for title in ("Table 1", "Table 3", "Table 4", "Table 6", "ours: per category",
                  "other: physical scores, three ways"):  # fmt: skip
        assert title in text
    assert "| ours | 0.4000 |" in text and "| other | 0.3000 |" in text
    assert "0.000 predicted, - true" in text
    # the paper's Table 1 rows on PROX, labelled as published, IoU2D left blank
    mover = next(line for line in text.splitlines() if line.startswith("| MOVER"))
    assert "on PROX (published)" in mover
    cells = [c.strip() for c in mover.split("|")[2:7]]
    assert cells == ["0.3665", "0.6179", "-", "0.9992", "0.1601"]


def test_demo_bench_and_auc_tables():
    rows = [{"interaction": "sit", "iou3d": 0.2, "mpjpe": 100.0},
            {"interaction": "stand", "iou3d": 0.4}]  # fmt: skip
    text = demo_markdown(rows, ["frame_00", "frame_01"], ("iou3d", "mpjpe"))
    assert (
        "| mean |  | 0.3000 | 100.00 |" in text
        and "| frame_01 | stand | 0.4000 | - |" in text
    )
    bench = {
        "reference": {"median_s": 0.125}, "runtime": "openvino",
        "cpu": {"name": "AMD EPYC", "cores": 2, "matrix": ["avx512_bf16"]},
        "light": {"median_s": 0.1, "p90_s": 0.12, "ratio": 0.8, "load_s": 2.5,
                  "first_frame_s": 0.5, "stages": {"human": 0.05, "refine": 0.02}},
    }  # fmt: skip
    text = bench_markdown(bench, 20, "640x480", "bf16", 2)
    assert (
        "| light | 0.100 | 0.120 | 0.80 | 2.50 | 0.500 | 0.050 | 0.000 | 0.020 |"
        in text
    )
    assert "trunks on openvino" in text and "on AMD EPYC (avx512_bf16)" in text
    assert "ResNet-34, 8 crops of 256 px): 0.125 s" in text
    auc = auc_markdown({"auc": {"yaw": {"30": 0.91}, "swap": {"1": 0.5}}})
    assert "| yaw | 30 deg | 0.910 |" in auc and "| swap | 1 | 0.500 |" in auc


@pytest.mark.parametrize("key", ["iou3d", "mpjpe", "contact"])
def test_every_reported_column_has_a_title(key):
    assert COLUMNS[key].title and COLUMNS[key].digits >= 0
