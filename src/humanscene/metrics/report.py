"""Every Markdown table humanscene writes (``metrics.md``, ``report.md``,
``ablation.md``, ``auc.md``, the demo's and the benchmark's), laid out by one
function from the column registry (:mod:`humanscene.metrics.columns`)."""

from __future__ import annotations

from collections.abc import Sequence

from humanscene.metrics.columns import (
    BOX_COLUMNS,
    COLUMNS,
    PHYSICAL_COLUMNS,
    POSE_COLUMNS,
    POSTURE_COLUMNS,
)

CORRUPTION_UNITS = {"penetration": "m", "floating": "m", "overlap": "m",
                    "yaw": "deg", "scale": "x"}  # fmt: skip


def markdown_table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table of already formatted cells."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def cell(value, key: str) -> str:
    """A value formatted as its column says; ``-`` for a missing one."""
    if value is None:
        return "-"
    return f"{value:.{COLUMNS[key].digits}f}"


def titles(keys: Sequence[str]) -> list[str]:
    return [COLUMNS[k].title for k in keys]


def grouped_table(
    metrics: dict, columns: Sequence[str], group: str, label: str, count: str
) -> str:
    """The overall row of an evaluation, then one row per entry of
    ``metrics[group]`` (e.g. per category); ``count`` names the overall count."""
    rows = [("all", {**metrics, "count": metrics[count]}), *metrics[group].items()]
    return markdown_table(
        [label, count, *titles(columns)],
        [[name, str(row["count"]), *(cell(row.get(c), c) for c in columns)]
         for name, row in rows],
    )  # fmt: skip


def object_metrics_markdown(metrics: dict) -> str:
    """One ObjectNet's evaluation: overall, then per category."""
    return grouped_table(metrics, BOX_COLUMNS, "per_category", "category", "objects")


def human_metrics_markdown(metrics: dict) -> str:
    """One HumanNet's evaluation: overall, then per interaction kind."""
    columns = (*POSE_COLUMNS, *POSTURE_COLUMNS, *PHYSICAL_COLUMNS)
    table = grouped_table(metrics, columns, "per_interaction", "kind", "people")
    head = metrics.get("contact_head")
    if head is None:
        return table
    segments = ", ".join(f"{k} {v:.2f}" for k, v in head["per_segment"].items())
    return table + (
        f"\nContact head: F1 {head['f1']:.3f}, precision {head['precision']:.3f}, "
        f"recall {head['recall']:.3f}, accuracy {head['accuracy']:.3f}; F1 per "
        f"segment: {segments}.\n"
    )


# The paper's Table 1 on PROX qualitative, shown beside ours for reference
# (other data, other scenes); its IoU2D is our BEV IoU.
PUBLISHED_TABLE_1 = {
    "MOVER (image sequence)": (0.3665, 0.6179, 0.9992, 0.1601),
    "HolisticMesh (image sequence)": (0.2607, 0.4361, 0.8878, 0.7725),
    "Total3D (single image)": (0.1917, 0.3038, None, None),
    "the paper (single image)": (0.3470, 0.5515, 0.9011, 0.7897),
}
PUBLISHED_COLUMNS = ("iou3d", "iou_bev", "non_collision", "contact")


def report_markdown(runs: dict[str, dict], source: str = "") -> str:
    """The paper's tables (1, 3, 4, 6) for one or more evaluated runs (name ->
    metrics), then per category, per interaction and physical scores of each."""
    parts = [f"# Evaluation{f' on {source}' if source else ''}\n"]
    boxes_alone = {m.get("masks") for m in runs.values()} == {"box"}
    protocol = (
        "true 2D boxes without masks (the objects' filled boxes minus "
        "BlazePose's person masks, as a detector gives them), true camera"
        if boxes_alone
        else "true 2D boxes and masks, true camera (the paper's Table 1)"
    )
    parts.append(
        f"Protocol: {protocol}. "
        "IoU2D (BEV) is the bird's-eye-view IoU (the paper's IoU2D); image IoU "
        "compares the image boxes of the predicted and true 3D boxes. Physical "
        "scores: the predicted body against the predicted objects and floor.\n"
    )
    tables = {
        "Table 1: scene reconstruction":
            ("iou3d", "iou_bev", "iou_2d", "non_collision", "contact"),
        "Table 3: human reconstruction": (*POSE_COLUMNS, *POSTURE_COLUMNS),
        "Table 4: object reconstruction":
            ("iou3d", "iou_bev", "center_error", "yaw_error", "seconds_per_frame"),
    }  # fmt: skip
    for title, columns in tables.items():
        parts.append(f"## {title}\n")
        rows = [[n, *(cell(m.get(c), c) for c in columns)] for n, m in runs.items()]
        if title.startswith("Table 1"):
            for name, values in PUBLISHED_TABLE_1.items():
                known = dict(zip(PUBLISHED_COLUMNS, values, strict=True))
                rows.append([f"{name}, on PROX (published)",
                             *(cell(known.get(c), c) for c in columns)])  # fmt: skip
        parts.append(markdown_table(["Method", *titles(columns)], rows))
    columns = ("mpjpe", "v2v", "non_collision", "contact", "contact_tolerant")
    truth = ("non_collision", "contact")
    parts.append("## Table 6: human reconstruction, physical scores\n")
    parts.append(markdown_table(
        ["Method", *titles(columns), *(f"{t} (true scene)" for t in titles(truth))],
        [[n, *(cell(m[c], c) for c in columns),
          *(cell(m["against_truth"][c], c) for c in truth)]
         for n, m in runs.items()],
    ))  # fmt: skip
    for name, m in runs.items():
        parts.append(_details(name, m))
    return "\n".join(parts)


def _details(name: str, m: dict) -> str:
    parts = [f"## {name}: per category\n"]
    parts.append(
        grouped_table(m, ("iou3d", "iou_bev", "iou_2d", "center_error"),
                      "per_category", "category", "objects")
    )  # fmt: skip
    parts.append(f"## {name}: per interaction\n")
    parts.append(
        grouped_table(m, ("mpjpe", "pa_mpjpe", "non_collision", "contact",
                          "penetration_max", "floating_height"),
                      "per_interaction", "kind", "people")
    )  # fmt: skip
    parts.append(f"## {name}: physical scores, three ways\n")
    sources = [("predicted body, predicted scene", m),
               ("predicted body, true scene", m["against_truth"]),
               ("true body, true scene (the data)", m["ground_truth"])]  # fmt: skip
    parts.append(markdown_table(
        ["", *titles(PHYSICAL_COLUMNS)],
        [[s, *(cell(v[c], c) for c in PHYSICAL_COLUMNS)] for s, v in sources],
    ))  # fmt: skip
    rates = (m["object_penetration_rate"], m["true_object_penetration_rate"])
    shown = ["-" if r is None else f"{r:.3f}" for r in rates]
    parts.append(
        f"Object pairs whose boxes overlap: {shown[0]} predicted, {shown[1]} true; "
        f"{m['frames']} frames, {m['objects']} objects.\n"
    )
    return "\n".join(parts)


def demo_markdown(rows: list[dict], names: list[str], columns: Sequence[str]) -> str:
    """The demo's per-frame metrics and their mean."""
    means = {
        c: sum(kept) / len(kept) if (kept := [r[c] for r in rows if c in r]) else None
        for c in columns
    }
    table = [[n, r["interaction"], *(cell(r.get(c), c) for c in columns)]
             for n, r in zip(names, rows, strict=True)]  # fmt: skip
    table.append(["mean", "", *(cell(means[c], c) for c in columns)])
    return markdown_table(["frame", "interaction", *titles(columns)], table)


def _mean_spread(stat: dict, key: str) -> str:
    digits = COLUMNS[key].digits
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def _verdict(stat: dict, key: str) -> str:
    mean, spread = stat["mean"], stat["std"]
    if abs(mean) <= spread:
        return "within the seed spread"
    better = (mean > 0) == COLUMNS[key].higher_is_better
    return "better" if better else "worse"


def ablation_markdown(summary: dict) -> str:
    """Tables 4 and 6 of an ablation (``humanscene.ablate.summarize_ablation``)
    with mean ± standard deviation over seeds, and each addition's paired
    effect."""
    epochs = summary.get("epochs", 0)
    plural = "" if epochs == 1 else "s"
    budget = f"{epochs} epoch{plural}" if epochs else f"{summary['minutes']} min"
    parts = [
        f"# Ablation: {summary['seeds']} seeds, {budget} per run, "
        f"preset {summary['preset']}\n",
        "Mean ± standard deviation over seeds; test rooms, true 2D boxes and masks.\n",
    ]
    names = {"object": "Table 4: object reconstruction",
             "human": "Table 6: human reconstruction"}  # fmt: skip
    for module, keys in summary["columns"].items():
        parts.append(f"## {names[module]}\n")
        parts.append(markdown_table(
            ["variant", *titles(keys), COLUMNS["epochs_run"].title],
            [[name, *(_mean_spread(row[k], k) for k in keys),
              _mean_spread(row["epochs"], "epochs_run")]
             for name, row in summary[module].items()],
        ))  # fmt: skip
        for pair, effect in summary[f"{module}_effects"].items():
            digits = {k: COLUMNS[k].digits for k in keys}
            said = ", ".join(
                f"{k} {effect[k]['mean']:+.{digits[k]}f} ± "
                f"{effect[k]['std']:.{digits[k]}f} ({_verdict(effect[k], k)})"
                for k in keys
            )
            parts.append(f"{pair} (paired by seed): {said}.\n")
    return "\n".join(parts)


def bench_markdown(
    result: dict, frames: int, size: str, precision: str, threads: int
) -> str:
    """Seconds per frame of each configuration, end to end and per stage,
    and as a ratio to the reference timed in the same run."""
    reference = result["reference"]["median_s"]
    head = f"{frames} frames of one person and 8 objects at {size}, {precision}, "
    head += f"trunks on {result.get('runtime', 'torch')}, "
    head += f"{threads} threads (seconds per frame)"
    if "cpu" in result:
        cpu = result["cpu"]
        matrix = ", ".join(cpu["matrix"]) or "no bf16 or int8 matrix instructions"
        head += f" on {cpu['name']} ({matrix})"
    head += "; reference (torchvision's "
    head += f"ResNet-34, 8 crops of 256 px): {reference:.3f} s\n\n"
    rows = {
        k: row for k, row in result.items()
        if isinstance(row, dict) and "ratio" in row
    }  # fmt: skip
    return head + markdown_table(
        ["configuration", "median", "p90", "x reference", "load", "first frame",
         "human", "objects", "refine"],
        [[name, f"{row['median_s']:.3f}", f"{row['p90_s']:.3f}",
          f"{row['ratio']:.2f}", f"{row.get('load_s', 0):.2f}",
          f"{row['first_frame_s']:.3f}",
          f"{row['stages'].get('human', 0):.3f}",
          f"{row['stages'].get('objects', 0):.3f}",
          f"{row['stages'].get('refine', 0):.3f}"]
         for name, row in rows.items()],
    )  # fmt: skip


def auc_markdown(metrics: dict) -> str:
    """The discriminator's ROC AUC, one row per corruption kind and magnitude."""
    return markdown_table(
        ["corruption", "magnitude", "ROC AUC"],
        [[kind, f"{magnitude} {CORRUPTION_UNITS.get(kind, '')}".strip(), f"{auc:.3f}"]
         for kind, row in metrics["auc"].items()
         for magnitude, auc in row.items()],
    )  # fmt: skip
