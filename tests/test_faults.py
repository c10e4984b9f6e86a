"""Bad inputs the command refuses before any model loads: one line, exit 2
(benchmarks/faults.py runs the whole table against real launches)."""

import pytest
from PIL import Image

from humanscene.cli import main


@pytest.fixture(scope="module")
def photo(tmp_path_factory):
    path = tmp_path_factory.mktemp("faults") / "photo.png"
    Image.new("RGB", (64, 48), (120, 100, 80)).save(path)
    return path


def cases(photo, tmp):
    bomb = tmp / "bomb.png"
    Image.new("1", (30000, 30000)).save(bomb)
    out = str(tmp / "o")
    return [
        (["synth", "--out", str(tmp / "s"), "--seed", "-5"],
         "--seed must be 0 or more"),
        (["synth", "--preview", str(tmp / "p"), "--preview-frames", "0"],
         "--preview-frames must be at least 1"),
        (["ablate", "--data", str(tmp), "--out", str(tmp / "a"), "--budget", "nan"],
         "--budget must be a positive number"),
        (["reconstruct", str(bomb), "--out", out], "too large to read safely"),
        (["reconstruct", str(photo), "--detections", str(tmp), "--out", out],
         "Is a directory"),
        (["reconstruct", str(photo), "--out", str(tmp / ("n" * 300))], "name too long"),
        (["reconstruct", str(tmp / "none.png"), "--out", out], "no such image file"),
        (["reconstruct", str(tmp / "none.mp4"), "--out", out], "no such video file"),
        (["view", str(tmp)], "no scene.json in it"),
        (["train", "discriminator", "--data", str(tmp), "--data", str(tmp),
          "--out", str(tmp / "d")], "takes one --data folder"),
        (["validate", str(tmp / "missing.glb")], None),
    ]  # fmt: skip


def test_bad_inputs_are_one_line_each(photo, tmp_path, capsys):
    for argv, message in cases(photo, tmp_path):
        code = main(argv)
        err = capsys.readouterr().err
        if message is None:  # validate: a verdict per file
            assert code == 1 and "invalid: " in err, argv
            continue
        assert code == 2, (argv, err)
        assert message in err and "Traceback" not in err, (argv, err)
        assert len(err.strip().splitlines()) == 1, (argv, err)


def test_argument_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["bench", "--size", "0x0"])
    assert stop.value.code == 2
    assert "each side must be 32..4096 pixels" in capsys.readouterr().err
