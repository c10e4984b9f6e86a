import json

import pytest

from humanscene.ablate import ablation_markdown, summarize_ablation
from humanscene.cli import main


def human_metrics(mpjpe: float) -> dict:
    return {"mpjpe": mpjpe, "v2v": mpjpe + 10, "pa_mpjpe": 60.0, "pa_v2v": 70.0,
            "non_collision": 0.9, "contact": 0.7, "contact_tolerant": 0.8,
            "epochs_run": 3}  # fmt: skip


def test_summary_pairs_seeds_and_says_what_the_discriminator_did():
    results = {
        "minutes": 5.0, "seeds": 3, "preset": "light", "overrides": [],
        "human": {
            "baseline": [human_metrics(m) for m in (300.0, 310.0, 320.0)],
            "+ gan": [human_metrics(m) for m in (280.0, 291.0, 299.0)],
        },
    }  # fmt: skip
    summary = summarize_ablation(results)
    row = summary["human"]["baseline"]["mpjpe"]
    assert row["mean"] == pytest.approx(310.0) and row["std"] == pytest.approx(10.0)
    effect = summary["human_effects"]["+ gan vs baseline"]["mpjpe"]
    assert effect["values"] == [-20.0, -19.0, -21.0]
    text = ablation_markdown(summary)
    assert "310.00 ± 10.00" in text
    assert "mpjpe -20.00 ± 1.00 (better)" in text  # lower MPJPE is better
    assert "pa_mpjpe +0.00 ± 0.00 (within the seed spread)" in text
    assert summary["columns"]["human"][0] == "mpjpe" and "object" not in summary
    assert "5.0 min per run" in text
    by_epochs = ablation_markdown(summarize_ablation(results | {"epochs": 1}))
    assert "1 epoch per run" in by_epochs


@pytest.mark.parametrize(
    "seeds", [pytest.param(1, id="tiny"), pytest.param(2, marks=pytest.mark.slow)]
)
def test_ablate_command_trains_evaluates_and_resumes(
    synth_root, tmp_path, capsys, seeds
):
    tiny = ["model.backbone=resnet18", "model.crop_size=64", "model.hidden=64",
            "model.object_backbone=resnet18", "model.object_crop_size=32",
            "precision=32", "batch_size=3"]  # fmt: skip
    args = ["ablate", "--data", str(synth_root), "--out", str(tmp_path / "abl"),
            "--only", "human", "--seeds", str(seeds), "--budget", "0.01",
            "--variants", "baseline,physics_gan",
            *(f"--set={s}" for s in tiny)]  # fmt: skip
    assert main(args) == 0
    first = json.loads((tmp_path / "abl" / "ablation.json").read_text())
    assert set(first["human"]) == {"baseline", "+ physics + gan"}
    assert len(first["human"]["+ physics + gan"]["mpjpe"]["values"]) == seeds
    assert (tmp_path / f"abl/human/physics_gan/seed_{seeds - 1}/humannet.pt").exists()
    saved = json.loads(
        (tmp_path / "abl/human/physics_gan/seed_0/config.json").read_text()
    )
    assert saved["lambda_penetration"] == 100 and saved["gan"]
    assert "Table 6" in capsys.readouterr().out
    assert main(args) == 0  # every run is done: read back, not trained again
    assert json.loads((tmp_path / "abl" / "ablation.json").read_text()) == first
    assert "training" not in capsys.readouterr().err


def test_set_gives_the_physics_variants_their_weights():
    from humanscene.ablate import variant_settings
    from humanscene.config import HumanTrainConfig, apply_overrides

    def config(name: str):
        settings = variant_settings("human", name, ("lambda_touch=1", "epochs=2"))
        return apply_overrides(HumanTrainConfig(), settings)

    physics, baseline = config("+ physics"), config("baseline")
    assert (physics.lambda_touch, physics.lambda_penetration) == (1, 100)
    assert (baseline.lambda_touch, baseline.lambda_penetration) == (0, 0)
    assert physics.epochs == baseline.epochs == 2 and not physics.gan


def test_ablate_errors(tmp_path, capsys):
    assert (
        main(["ablate", "--data", str(tmp_path / "none"), "--out", str(tmp_path)]) != 0
    )
    assert "no such dataset folder" in capsys.readouterr().err
    args = ["ablate", "--data", str(tmp_path), "--out", str(tmp_path / "a")]
    assert main([*args, "--variants", "baseline,physic"]) != 0
    assert "--variants: unknown ['physic']" in capsys.readouterr().err
