"""The ``humanscene`` command: each subcommand parses its flags and calls a function."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from humanscene import __version__
from humanscene.errors import InputError


def run_validate(paths: Sequence[str]) -> int:
    """Validate scene files; print one line per file. Returns the number of bad ones."""
    from humanscene.scene import Scene

    bad = 0
    for path in paths:
        try:
            scene = Scene.load(path)
        except InputError as error:
            print(f"invalid: {error}", file=sys.stderr)
            bad += 1
            continue
        print(
            f"ok: {path} ({len(scene.objects)} objects, {len(scene.humans)} humans, "
            f"{scene.camera.width}x{scene.camera.height})"
        )
    return bad


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="humanscene",
        description="Physically plausible 3D human and scene reconstruction "
        "from one RGB image.",
    )
    parser.add_argument("--version", action="version", version=__version__)
    commands = parser.add_subparsers(dest="command", required=True)

    validate = commands.add_parser("validate", help="check scene.json files")
    validate.add_argument("paths", nargs="+", metavar="SCENE_JSON")
    validate.set_defaults(handler=lambda args: 1 if run_validate(args.paths) else 0)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except InputError as error:
        print(f"humanscene: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("humanscene: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
