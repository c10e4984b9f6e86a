"""``humanscene ablate``: the paper's ablations (Tables 4 and 6) over seeds.

Object variants: baseline, + gan, + mask, + gan + mask; human variants:
without and with gan. Each variant is trained once per seed under the same
wall-clock budget (``minutes``; the epoch count is a ceiling, the clock stops
first), with the same data and settings otherwise, then evaluated on the test
rooms (true 2D boxes and masks). The tables give mean and standard deviation
over the seeds, and the effect of the graph discriminator as the mean
paired difference (same seed, with minus without) with its spread.

Run folders: ``OUT/object/<variant>/seed_<n>`` and ``OUT/human/...``; a run
whose ``metrics.json`` exists is not trained again, so an interrupted
ablation continues where it stopped. ``OUT/ablation.json`` and
``OUT/ablation.md`` hold the tables.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

from humanscene.config import (
    HumanTrainConfig,
    ObjectTrainConfig,
    apply_overrides,
    apply_preset,
)
from humanscene.errors import InputError
from humanscene.files import write_atomic
from humanscene.metrics.report import ablation_markdown
from humanscene.train.human import run_train_human
from humanscene.train.object import run_train_object

OBJECT_VARIANTS = {
    "baseline": ["gan=false", "model.mask=false"],
    "+ gan": ["gan=true", "model.mask=false"],
    "+ mask": ["gan=false", "model.mask=true"],
    "+ gan + mask": ["gan=true", "model.mask=true"],
}
HUMAN_VARIANTS = {"without gan": ["gan=false"], "with gan": ["gan=true"]}
OBJECT_COLUMNS = ("iou3d", "iou_bev", "iou_2d", "center_error", "yaw_error")
HUMAN_COLUMNS = ("mpjpe", "v2v", "pa_mpjpe", "pa_v2v", "non_collision", "contact")
GAN_PAIRS = {
    "object": [("baseline", "+ gan"), ("+ mask", "+ gan + mask")],
    "human": [("without gan", "with gan")],
}


def _folder(name: str) -> str:
    return name.replace("+ ", "").replace(" ", "_") or "baseline"


def run_ablation(
    data: str | Path,
    out: str | Path,
    minutes: float = 5.0,
    seeds: int = 3,
    preset: str = "light",
    overrides: tuple[str, ...] = (),
    modules: tuple[str, ...] = ("object", "human"),
    progress: bool = True,
    log=print,
) -> dict:
    """Train and evaluate every variant for every seed; write the tables."""
    if minutes <= 0 or seeds < 1:
        raise InputError(
            f"--budget must be > 0 and --seeds >= 1; got {minutes}, {seeds}"
        )
    if not Path(data).is_dir():
        raise InputError(f"{data}: no such dataset folder")
    out = Path(out)
    plans = {
        "object": (ObjectTrainConfig(), OBJECT_VARIANTS, run_train_object),
        "human": (HumanTrainConfig(), HUMAN_VARIANTS, run_train_human),
    }
    results: dict = {"minutes": minutes, "seeds": seeds, "preset": preset,
                     "overrides": list(overrides)}  # fmt: skip
    for module in modules:
        base, variants, train = plans[module]
        base = apply_preset(base, preset)
        table = results.setdefault(module, {})
        for name, settings in variants.items():
            for seed in range(seeds):
                folder = out / module / _folder(name) / f"seed_{seed}"
                done = folder / "metrics.json"
                if done.exists():
                    metrics = json.loads(done.read_text())
                else:
                    config = apply_overrides(base, [
                        "epochs=1000", *overrides, *settings,
                        f"minutes={minutes}", f"seed={seed}",
                    ])  # fmt: skip
                    start = time.perf_counter()
                    log(f"{module} {name!r} seed {seed}: training {minutes} min")
                    metrics = train(
                        data, folder, config, progress=progress, overwrite=True
                    )  # an unfinished run starts again
                    metrics["wall_minutes"] = (time.perf_counter() - start) / 60
                    write_atomic(done, json.dumps(metrics, indent=1))
                table.setdefault(name, []).append(metrics)
    summary = summarize_ablation(results)
    write_atomic(out / "ablation.json", json.dumps(summary, indent=1))
    write_atomic(out / "ablation.md", ablation_markdown(summary))
    return summary


def _mean_std(values: list[float]) -> dict:
    return {
        "mean": statistics.fmean(values),
        "std": statistics.stdev(values) if len(values) > 1 else 0.0,
        "values": values,
    }


def summarize_ablation(results: dict) -> dict:
    """Mean and spread per variant and column; the discriminator's paired effect."""
    out = {k: v for k, v in results.items() if k not in ("object", "human")}
    out["columns"] = {}
    for module, columns in (("object", OBJECT_COLUMNS), ("human", HUMAN_COLUMNS)):
        if module not in results:
            continue
        out["columns"][module] = list(columns)
        runs = results[module]
        out[module] = {
            name: {c: _mean_std([m[c] for m in metrics]) for c in columns}
            | {"epochs": _mean_std([m.get("epochs_run", 0) for m in metrics])}
            for name, metrics in runs.items()
        }
        effects = {}
        for without, with_gan in GAN_PAIRS[module]:
            if without in runs and with_gan in runs:
                pairs = zip(runs[without], runs[with_gan], strict=False)
                differences = list(pairs)
                effects[f"{with_gan} vs {without}"] = {
                    c: _mean_std([b[c] - a[c] for a, b in differences]) for c in columns
                }
        out[f"{module}_gan_effect"] = effects
    return out
