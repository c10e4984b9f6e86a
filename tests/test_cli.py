import argparse

import pytest
import torch

from humanscene import __version__
from humanscene.cli import build_parser, main
from humanscene.config import ObjectNetConfig
from humanscene.errors import InputError
from humanscene.models.checkpoints import load_object_net, save_network
from humanscene.models.object_net import build_object_net

COMMANDS = {"validate", "synth", "train", "eval", "reconstruct", "demo", "ablate",
            "bench", "pack", "view"}  # fmt: skip


def test_every_command_is_there_with_help(capsys):
    commands = next(
        a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)
    )
    assert set(commands.choices) == COMMANDS
    for name in COMMANDS:
        with pytest.raises(SystemExit) as exit:
            main([name, "--help"])
        assert exit.value.code == 0
        assert "usage: humanscene " + name in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["--version"])
    assert __version__ in capsys.readouterr().out


def test_user_errors_print_one_line_and_exit_2(monkeypatch, capsys):
    def fails(paths):
        raise InputError("scene.json: objects[0].box is missing")

    def interrupted(paths):
        raise KeyboardInterrupt

    for handler, code, text in ((fails, 2, "objects[0].box is missing"),
                                (interrupted, 130, "interrupted")):  # fmt: skip
        monkeypatch.setattr("humanscene.cli.run_validate", handler)
        assert main(["validate", "x.json"]) == code
        err = capsys.readouterr().err
        assert text in err and "Traceback" not in err and len(err.splitlines()) == 1


def test_validate_reports_each_file(synth_root, tmp_path, capsys):
    good = next(synth_root.glob("room_*/frame_*/scene.json"))
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["validate", str(good)]) == 0
    assert main(["validate", str(good), str(bad)]) == 1
    out, err = capsys.readouterr()
    assert out.count("ok: ") == 2 and "invalid: " in err


def test_sizes_are_width_by_height(capsys):
    args = build_parser().parse_args(["bench", "--size", "320x240"])
    assert args.size == (320, 240)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["bench", "--size", "320"])
    assert "expected WIDTHxHEIGHT" in capsys.readouterr().err


def test_pack_command(tmp_path, capsys):
    config = ObjectNetConfig(backbone="resnet18", crop_size=64)
    save_network(build_object_net(config), config, tmp_path / "objectnet.pt")
    out = tmp_path / "packed.safetensors"
    assert main(["pack", str(tmp_path / "objectnet.pt"), "--out", str(out)]) == 0
    assert load_object_net(out).config == config
    capsys.readouterr()
    torch.save({"other": 1}, tmp_path / "other.pt")
    cases = [
        ([str(tmp_path / "none.pt"), "--out", str(out)], "no such checkpoint"),
        ([str(tmp_path / "other.pt"), "--out", str(out)], "not an objectnet.pt"),
        ([str(tmp_path / "objectnet.pt"), "--out", str(tmp_path / "x.pt")], "NAME"),
    ]
    for args, message in cases:
        assert main(["pack", *args]) == 2
        assert message in capsys.readouterr().err


def test_refine_shape_asks_for_the_shape_change_and_needs_the_refinement(capsys):
    from humanscene.cli import _settle_refinement, build_parser
    from humanscene.physics.refine import RefineConfig

    command = ["reconstruct", "photo.jpg", "--out", "out"]
    args = build_parser().parse_args([*command, "--refine-shape"])
    _settle_refinement(args)
    assert args.refine == RefineConfig(reshape=True)
    args = build_parser().parse_args(command)
    _settle_refinement(args)
    assert args.refine is True
    assert main([*command, "--no-refine", "--refine-shape"]) == 2
    assert "drop --no-refine" in capsys.readouterr().err
