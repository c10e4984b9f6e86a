"""Networks compiled by OpenVINO for the CPU, their IR kept in the cache.

What the networks' image trunks (:mod:`humanscene.models.runtime`) and the
photo detector (:mod:`humanscene.data.nanodet`) share: which runtime runs
them (``$HUMANSCENE_RUNTIME``, else OpenVINO where it is installed), one
OpenVINO Core for the process, a module converted by tracing, its IR saved
under the cache folder atomically and read back on later launches (a
damaged entry is made again), and the compiled model kept in OpenVINO's own
model cache (``$HUMANSCENE_CACHE/openvino-compiled``). The converter's usage
telemetry is switched off (``OPENVINO_TELEMETRY_OPTOUT=1``) unless the user
set that variable.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import torch

from humanscene.cache import cache_dir
from humanscene.errors import InputError

RUNTIMES = ("torch", "openvino")
RUNTIME_ENV = "HUMANSCENE_RUNTIME"
TELEMETRY_ENV = "OPENVINO_TELEMETRY_OPTOUT"


def check_runtime_name(runtime: str) -> str:
    """``runtime`` if it is known and installed, else an InputError naming
    the fix."""
    if runtime not in RUNTIMES:
        raise InputError(f"runtime must be one of {RUNTIMES}; got {runtime!r}")
    if runtime == "openvino" and importlib.util.find_spec("openvino") is None:
        raise InputError(
            "runtime 'openvino' needs the openvino package: pip install "
            "openvino (or use --runtime torch)"
        )
    return runtime


def default_runtime() -> str:
    """``$HUMANSCENE_RUNTIME`` if set, else ``"openvino"`` where it is
    installed, else ``"torch"``."""
    if os.environ.get(RUNTIME_ENV):
        return check_runtime_name(os.environ[RUNTIME_ENV])
    return "openvino" if importlib.util.find_spec("openvino") else "torch"


_CORE = []


def openvino_core():
    """One OpenVINO Core for the process, never released. Its CPU plugin, on
    CPUs with AMX, gives the thread that loads it an alternate signal stack;
    released from another thread (a garbage collection), it unmapped that
    stack but left it the main thread's, and the next signal (Ctrl-C,
    SIGTERM) crashed the process."""
    if not _CORE:
        import openvino as ov

        _CORE.append(ov.Core())
    return _CORE[0]


def converted(module: torch.nn.Module, example, shapes: list | None = None):
    """``module`` as an OpenVINO model, traced on ``example`` (a tensor or a
    tuple of them); ``shapes`` (OpenVINO partial shapes, one per input)
    where they differ from the example's (a dynamic batch)."""
    os.environ.setdefault(TELEMETRY_ENV, "1")  # the converter reports nothing
    import openvino as ov

    with torch.no_grad(), warnings.catch_warnings():
        # it traces with torch.jit.trace, which torch calls deprecated, and
        # the tracer warns of every constant a graph reads as a number
        warnings.filterwarnings("ignore", r"`torch\.jit\.trace", FutureWarning)
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        return ov.convert_model(module, example_input=example, input=shapes)


def saved_ir(model, folder: Path):
    """``model`` saved as OpenVINO's IR in ``folder/model.xml`` (written to a
    temporary folder first, so a crash leaves no half IR); the path, or the
    in-memory model where the cache cannot be written."""
    import openvino as ov

    staging = None
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=folder.parent, prefix=".partial-"))
        ov.save_model(model, staging / "model.xml", compress_to_fp16=False)
        os.replace(staging, folder)
        staging = None
    except (OSError, RuntimeError):  # read-only, full, or another process won
        pass
    finally:  # also on Ctrl-C
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
    path = folder / "model.xml"
    return path if path.is_file() else model


def compiled_for_cpu(model, config: dict):
    """OpenVINO's compiled ``model`` (an IR's path, or a model), its compiled
    form kept in the cache's ``openvino-compiled`` (OpenVINO's own model
    cache: a launch reads it back in a quarter of the time; a damaged or
    unwritable one is compiled afresh)."""
    core = openvino_core()
    try:
        cached = {**config, "CACHE_DIR": str(cache_dir() / "openvino-compiled")}
        return core.compile_model(model, "CPU", cached)
    except RuntimeError:
        return core.compile_model(model, "CPU", config)


def compiled_ir(folder: Path, make: Callable[[], object], config: dict):
    """The model whose IR is cached in ``folder``, compiled with ``config``;
    where the folder has none (or a damaged one), ``make()`` gives the model,
    which is saved there first."""
    path = folder / "model.xml"
    if path.is_file():
        try:
            return compiled_for_cpu(str(path), config)
        except RuntimeError:  # a damaged entry: make it again
            shutil.rmtree(folder, ignore_errors=True)
    model = saved_ir(make(), folder)
    return compiled_for_cpu(str(model) if isinstance(model, Path) else model, config)


def ir_cache() -> Path:
    """The folder of the cached IRs (one folder each)."""
    return cache_dir() / "openvino"
