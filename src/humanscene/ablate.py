"""``humanscene ablate``: the paper's ablations (Tables 4 and 6) over seeds,
and the physical terms' (an extension).

Object variants: baseline, + gan, + mask, + gan + mask, + physics, + physics
+ gan; human variants: baseline, + gan, + physics, + physics + gan
(``PHYSICS``: the weights of :mod:`humanscene.losses.physical`'s terms,
which ``--set`` may change for the physics variants alone).
Each variant is trained once per seed under the same wall-clock budget
(``minutes``; the epoch count is a ceiling, the clock stops first) or, with
``epochs``, for the same number of epochs without a clock, with the same
data and settings otherwise, then evaluated on the test rooms (true 2D boxes
and masks). The tables give mean and standard deviation over the seeds, and
the effect of each addition (``EFFECTS``) as the mean paired difference (same
seed, with minus without) with its spread.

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

PHYSICS = {
    "object": ["lambda_overlap=10", "lambda_floor=10"],
    "human": ["lambda_penetration=100", "lambda_touch=10"],
}
NO_PHYSICS = {
    "object": ["lambda_overlap=0", "lambda_floor=0"],
    "human": ["lambda_penetration=0", "lambda_touch=0"],
}
OBJECT_VARIANTS = {
    "baseline": ["gan=false", "model.mask=false", *NO_PHYSICS["object"]],
    "+ gan": ["gan=true", "model.mask=false", *NO_PHYSICS["object"]],
    "+ mask": ["gan=false", "model.mask=true", *NO_PHYSICS["object"]],
    "+ gan + mask": ["gan=true", "model.mask=true", *NO_PHYSICS["object"]],
    "+ physics": ["gan=false", "model.mask=false", *PHYSICS["object"]],
    "+ physics + gan": ["gan=true", "model.mask=false", *PHYSICS["object"]],
}
HUMAN_VARIANTS = {
    "baseline": ["gan=false", *NO_PHYSICS["human"]],
    "+ gan": ["gan=true", *NO_PHYSICS["human"]],
    "+ physics": ["gan=false", *PHYSICS["human"]],
    "+ physics + gan": ["gan=true", *PHYSICS["human"]],
}
OBJECT_COLUMNS = ("iou3d", "iou_bev", "iou_2d", "center_error", "yaw_error")
HUMAN_COLUMNS = ("mpjpe", "v2v", "pa_mpjpe", "pa_v2v", "non_collision", "contact",
                 "contact_tolerant")  # fmt: skip
EFFECTS = {  # (without, with): the addition's paired effect
    "object": [("baseline", "+ gan"), ("+ mask", "+ gan + mask"),
               ("baseline", "+ physics"), ("+ physics", "+ physics + gan")],
    "human": [("baseline", "+ gan"), ("baseline", "+ physics"),
              ("+ physics", "+ physics + gan")],
}  # fmt: skip


def variant_settings(module: str, name: str, overrides=()) -> list[str]:
    """A variant's settings, after ``overrides`` (``--set``): a physics
    weight named there replaces the physics variants' own."""
    variants = {"object": OBJECT_VARIANTS, "human": HUMAN_VARIANTS}[module]
    named = {item.partition("=")[0] for item in overrides}
    kept = [
        item for item in variants[name]
        if item not in PHYSICS[module] or item.partition("=")[0] not in named
    ]  # fmt: skip
    return [*overrides, *kept]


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
    epochs: int = 0,
    variants: tuple[str, ...] = (),
) -> dict:
    """Train and evaluate every variant (or those whose folder names
    ``variants`` gives, e.g. ``baseline``, ``physics_gan``) for every seed;
    write the tables. ``epochs`` > 0: that many epochs per run, no clock."""
    if minutes <= 0 or seeds < 1 or epochs < 0:
        raise InputError(
            f"--budget must be > 0, --seeds >= 1 and --epochs >= 0; got {minutes}, "
            f"{seeds}, {epochs}"
        )
    known = {_folder(n) for v in (OBJECT_VARIANTS, HUMAN_VARIANTS) for n in v}
    if set(variants) - known:
        raise InputError(
            f"--variants: unknown {sorted(set(variants) - known)}; known: "
            f"{', '.join(sorted(known))}"
        )
    if not Path(data).is_dir():
        raise InputError(f"{data}: no such dataset folder")
    out = Path(out)
    plans = {
        "object": (ObjectTrainConfig(), OBJECT_VARIANTS, run_train_object),
        "human": (HumanTrainConfig(), HUMAN_VARIANTS, run_train_human),
    }
    results: dict = {"minutes": 0 if epochs else minutes, "epochs": epochs,
                     "seeds": seeds, "preset": preset,
                     "overrides": list(overrides)}  # fmt: skip
    budget = [f"epochs={epochs}", "minutes=0"] if epochs else [
        "epochs=1000", f"minutes={minutes}"]  # fmt: skip
    told = f"{epochs} epoch{'' if epochs == 1 else 's'}" if epochs else f"{minutes} min"
    for module in modules:
        base, chosen, train = plans[module]
        base = apply_preset(base, preset)
        if variants:
            chosen = {n: s for n, s in chosen.items() if _folder(n) in variants}
        table = results.setdefault(module, {})
        for name in chosen:
            settings = variant_settings(module, name, overrides)
            for seed in range(seeds):
                folder = out / module / _folder(name) / f"seed_{seed}"
                done = folder / "metrics.json"
                if done.exists():
                    metrics = json.loads(done.read_text())
                else:
                    config = apply_overrides(base, [*settings, *budget, f"seed={seed}"])
                    start = time.perf_counter()
                    log(f"{module} {name!r} seed {seed}: training {told}")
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
    """Mean and spread per variant and column; each addition's paired effect."""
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
        for without, added in EFFECTS[module]:
            if without in runs and added in runs:
                pairs = list(zip(runs[without], runs[added], strict=False))
                effects[f"{added} vs {without}"] = {
                    c: _mean_std([b[c] - a[c] for a, b in pairs]) for c in columns
                }
        out[f"{module}_effects"] = effects
    return out
