"""glTF files checked by the Khronos glTF validator (npm ``gltf-validator``,
Apache-2.0), which ``make`` installs into ``.venv/share/humanscene/gltf``
(``$HUMANSCENE_GLTF_VALIDATOR`` points elsewhere); it runs under node."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

from humanscene.errors import InputError

VALIDATOR_PACKAGE = "gltf-validator@2.0.0-dev.3.10"


def validator_folder() -> Path:
    """The folder whose ``node_modules`` holds the validator."""
    folder = os.environ.get("HUMANSCENE_GLTF_VALIDATOR")
    return Path(folder) if folder else Path(sys.prefix) / "share/humanscene/gltf"


def validate_gltf(path: str | os.PathLike) -> dict:
    """The validator's report of a ``.glb`` or ``.gltf`` file: ``issues``
    holds ``numErrors``, ``numWarnings``, ``numInfos``, ``numHints`` and the
    ``messages``. Raises InputError for a missing file, or when node or the
    validator is missing."""
    if not Path(path).is_file():
        raise InputError(f"{path}: no such glTF file")
    node = shutil.which("node")
    modules = validator_folder() / "node_modules"
    if node is None or not (modules / "gltf-validator").is_dir():
        raise InputError(
            f"checking glTF needs node and {VALIDATOR_PACKAGE} in {modules}; run "
            "`make install` (npm), or set HUMANSCENE_GLTF_VALIDATOR"
        )
    script = resources.files("humanscene").joinpath("js/validate_gltf.js")
    with resources.as_file(script) as js:
        run = subprocess.run(
            [node, str(js), str(path)], capture_output=True, text=True,
            env={**os.environ, "NODE_PATH": str(modules)}, timeout=300,
        )  # fmt: skip
    if run.returncode:
        reason = run.stderr.strip().splitlines()[-1] if run.stderr.strip() else ""
        raise InputError(f"{path}: not a readable glTF file ({reason})")
    return json.loads(run.stdout)


def gltf_summary(report: dict) -> str:
    """One line: the counts, and the first error when there is one."""
    issues = report["issues"]
    line = (
        f"{issues['numErrors']} errors, {issues['numWarnings']} warnings, "
        f"{issues['numInfos']} infos, {issues['numHints']} hints"
    )
    errors = [m for m in issues["messages"] if m["severity"] == 0]
    if errors:
        line += f"; first: {errors[0]['code']} at {errors[0].get('pointer', '?')}"
    return line
