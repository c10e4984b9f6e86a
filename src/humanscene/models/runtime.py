"""The networks' image trunks on a compiled runtime (docs/results.md "Runtimes").

The trunks (the convolutions over the crops: ResNet-18, EfficientNet-Lite0)
are most of the networks' operations; eager PyTorch runs them at a fraction
of what the CPU can do on crops this small. With ``"openvino"`` each trunk
is converted once to OpenVINO's IR (a dynamic batch, the crops' planes and
size fixed), saved in the cache folder under a key of its weights, its input
and the OpenVINO version, and compiled for the CPU in the Reconstructor's
precision (``INFERENCE_PRECISION_HINT`` bf16 or f32; a CPU without bf16
falls back to f32). The compiled model becomes the trunk's ``forward``: the
module keeps its weights and its ``state_dict``; the rest of each network
(RelationNet, heads, decoding) stays in PyTorch, in float32, but for its
large linear layers (a million weights or more: RelationNet's keys and
queries, ObjectNet's projection, HumanNet's regressor and pooling), which
under ``"bf16"`` and ``"int8"`` read bfloat16 weights (:func:`use_bf16_linears`:
a batch of a few rows is bound by reading the weights from memory, so half the
bytes take half the time; docs/results.md). ``"torch"`` runs the trunks
eagerly. Inference only: a compiled trunk has no gradient. The converter's
usage telemetry is switched off (``OPENVINO_TELEMETRY_OPTOUT=1``) unless the
user set that variable.

``"int8"`` (OpenVINO only) quantizes each trunk after training with NNCF's
``nncf.quantize`` (symmetric int8 weights and activations, fast bias
correction), calibrated on the trunk's own inputs from frames the caller
gives (the Reconstructor: synthetic rooms, :mod:`humanscene.synth.calibration`);
the quantized IR is cached like the others, so the calibration runs once per
set of weights. What the quantizer leaves in floating point runs in f32.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import logging
import warnings
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path

import numpy as np
import torch
from torch import nn

from humanscene.compiled import check_runtime_name, compiled_ir, ir_cache
from humanscene.compiled import converted as converted_module
from humanscene.errors import InputError

PRECISIONS = ("bf16", "32", "int8")
AUTO = "auto"  # int8 or bf16 by the CPU: :func:`auto_precision`
# the CPU flags (/proc/cpuinfo) of int8 dot products and of AMX's bf16 tiles
INT8_DOT_FLAGS = ("avx512_vnni", "avx_vnni")
AMX_FLAG = "amx_bf16"
PRECISION_HINTS = {"bf16": "bf16", "32": "f32", "int8": "f32"}


def cpu_flags(cpuinfo: str | None = None) -> set[str]:
    """The CPU's feature flags from ``/proc/cpuinfo`` (empty where there is
    none: not Linux, or not x86)."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return set()
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "flags":
            return set(value.split())
    return set()


def auto_precision(
    runtime: str, calibrated: bool, flags: set[str] | None = None
) -> str:
    """``"int8"`` where it is the faster and can run: on OpenVINO with NNCF
    installed, calibration frames given (``calibrated``) and an x86 CPU with
    int8 dot products (VNNI) but no AMX, where bf16 runs on vector units
    (docs/results.md "A frame's time now, and the precision by CPU": a
    shipped frame a sixth faster, the paper configuration's a third); else
    ``"bf16"`` (with AMX, int8 gains a few per cent for a half-minute
    calibration on the first launch, "int8")."""
    flags = cpu_flags() if flags is None else flags
    if (
        runtime == "openvino"
        and calibrated
        and AMX_FLAG not in flags
        and any(f in flags for f in INT8_DOT_FLAGS)
        and importlib.util.find_spec("nncf") is not None
    ):
        return "int8"
    return "bf16"


def check_runtime(runtime: str, precision: str = "bf16") -> str:
    """``runtime`` if it is known and installed and runs ``precision``, else
    an InputError naming the fix."""
    check_runtime_name(runtime)
    if precision not in PRECISIONS:
        raise InputError(f"precision must be one of {PRECISIONS}; got {precision!r}")
    if precision == "int8":
        if runtime != "openvino":
            raise InputError("precision 'int8' runs on --runtime openvino only")
        if importlib.util.find_spec("nncf") is None:
            raise InputError(
                "precision 'int8' needs the nncf package: pip install nncf "
                "(or use --precision bf16)"
            )
    return runtime


def weights_key(module: nn.Module, input_shape: tuple[int, ...], version: str) -> str:
    """A hex digest of the module's tensors (names, shapes, values), the input
    shape after the batch and the converter's version."""
    digest = hashlib.sha256(f"{input_shape}|{version}".encode())
    for name, tensor in module.state_dict().items():
        digest.update(f"{name}{tuple(tensor.shape)}{tensor.dtype}".encode())
        value = tensor.detach().cpu().contiguous().reshape(-1)
        digest.update(value.view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()[:24]


class CompiledForward:
    """A compiled trunk as a callable of (B, C, S, S) crops -> features,
    float32, on the CPU."""

    def __init__(self, compiled) -> None:
        self.compiled = compiled
        self.request = compiled.create_infer_request()
        shape = compiled.output(0).get_partial_shape()
        self.features = tuple(d.get_length() for d in list(shape)[1:])

    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        if len(images) == 0:  # no crops (a frame without objects)
            return torch.zeros(0, *self.features)
        array = np.ascontiguousarray(images.detach().float().cpu().numpy())
        self.request.infer([array], share_inputs=True)
        return torch.from_numpy(self.request.get_output_tensor(0).data.copy())


def converted(module: nn.Module, input_shape: tuple[int, ...]):
    """The trunk as an OpenVINO model of a dynamic batch."""
    import openvino as ov

    shape = ov.PartialShape([-1, *input_shape])
    return converted_module(module, torch.zeros(1, *input_shape), [shape])


def quantized(model, samples: list[np.ndarray]):
    """``model`` quantized to int8 by NNCF, calibrated on ``samples`` (its
    input batches)."""
    import nncf

    with quiet_nncf():
        return nncf.quantize(
            model, nncf.Dataset(samples), subset_size=len(samples),
            fast_bias_correction=True,
        )  # fmt: skip


@contextlib.contextmanager
def quiet_nncf():
    """NNCF's info lines and progress bars (printed to stdout) kept from the
    user while it quantizes, and the overflow warning numpy raises in NNCF's
    mean of the collected ranges (``MeanAggregator``; the int8 accuracy is
    measured in docs/results.md); NNCF's own warnings still shown."""
    logger = logging.getLogger("nncf")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.filterwarnings("ignore", "overflow encountered", RuntimeWarning)
            yield
    finally:
        logger.setLevel(level)


def ir_folder(module: nn.Module, input_shape: tuple[int, ...], precision: str) -> Path:
    """Where a trunk's IR is cached: a key of its weights, its input, the
    converter's version (and the quantizer's, for ``"int8"``)."""
    import openvino as ov

    version, suffix = ov.__version__, ""
    if precision == "int8":  # the quantizer's version, without its import (1 s)
        version, suffix = f"{version}|nncf {metadata.version('nncf')}", "-int8"
    key = weights_key(module, input_shape, version)
    return ir_cache() / f"{type(module).__name__}-{key}{suffix}"


Samples = Callable[[nn.Module], list[np.ndarray]]


def compile_trunk(
    module: nn.Module,
    input_shape: tuple[int, ...],
    precision: str,
    samples: Samples | None = None,
) -> CompiledForward:
    """``module`` (eval mode) compiled by OpenVINO for inputs (B, *input_shape)
    in ``precision`` (``"bf16"``, ``"32"`` or ``"int8"``); its IR is cached
    (an unreadable cache entry is made again). For ``"int8"``, ``samples``
    gives the trunk's calibration batches; it is called only when the cache
    lacks the quantized IR."""
    module = module.eval()
    folder = ir_folder(module, input_shape, precision)
    config = {
        "INFERENCE_PRECISION_HINT": PRECISION_HINTS[precision],
        "INFERENCE_NUM_THREADS": torch.get_num_threads(),
        "PERFORMANCE_HINT": "LATENCY",
    }

    def make():
        model = converted(module, input_shape)
        if precision != "int8":
            return model
        batches = [] if samples is None else samples(module)
        if not batches:
            raise InputError(
                f"{type(module).__name__}: precision 'int8' needs calibration "
                "frames to quantize it, and none is cached: give the "
                "Reconstructor calibration=humanscene.synth.calibration."
                "calibration_frames (the commands do)"
            )
        return quantized(model, batches)

    return CompiledForward(compiled_ir(folder, make, config))


def trunk_precision(module: nn.Module, precision: str) -> str:
    """The precision a trunk runs in: ``precision``, but float32 in place of
    bf16 for a trunk that asks for it (``runs_float32``: EfficientNet-Lite0,
    whose depthwise convolutions lose accuracy and gain little in bf16)."""
    if precision == "bf16" and getattr(module, "runs_float32", False):
        return "32"
    return precision


class AutocastForward:
    """A trunk's own forward under bfloat16 autocast, its output float32."""

    def __init__(self, module: nn.Module) -> None:
        self.module = module

    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        with torch.autocast(images.device.type, torch.bfloat16):
            return type(self.module).forward(self.module, images).float()


def use_runtime(
    trunks: list[tuple[nn.Module, tuple[int, ...]]],
    runtime: str,
    precision: str,
    samples: Samples | None = None,
) -> None:
    """Make each trunk (module, its input's shape after the batch) run on
    ``runtime`` in ``precision`` (:func:`trunk_precision`): its ``forward``
    becomes the compiled model (``"openvino"``; ``samples`` calibrates
    ``"int8"``, see :func:`compile_trunk`), or its own under bf16 autocast
    (``"torch"``, ``"bf16"``), or its own (``"torch"``, ``"32"``)."""
    check_runtime(runtime, precision)
    for module, input_shape in trunks:
        module.__dict__.pop("forward", None)
        chosen = trunk_precision(module, precision)
        if runtime == "openvino":
            module.forward = compile_trunk(module, input_shape, chosen, samples)
        elif chosen == "bf16":
            module.forward = AutocastForward(module)


LARGE_LINEAR = 1_000_000  # weights of a linear layer that reads bf16 ones


class Bf16Linear:
    """A linear layer's forward on bfloat16 copies of its weight and bias:
    the input rounded to bfloat16, the output float32 (the module keeps its
    float32 tensors and ``state_dict``)."""

    def __init__(self, module: nn.Linear) -> None:
        self.weight = module.weight.detach().bfloat16()
        self.bias = None if module.bias is None else module.bias.detach().bfloat16()

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        out = torch.nn.functional.linear(x.bfloat16(), self.weight, self.bias)
        return out.float()


def use_bf16_linears(
    network: nn.Module, precision: str, trunks: Sequence[nn.Module] = ()
) -> int:
    """Under ``"bf16"`` and ``"int8"``, make each linear layer of ``network``
    with ``LARGE_LINEAR`` weights or more run :class:`Bf16Linear`; under
    ``"32"`` each runs its own. The layers inside ``trunks`` are left alone
    (:func:`use_runtime` runs those, and converts them as they are). Returns
    how many read bfloat16."""
    inside = {id(m) for trunk in trunks for m in trunk.modules()}
    count = 0
    for module in network.modules():
        if isinstance(module, nn.Linear) and id(module) not in inside:
            module.__dict__.pop("forward", None)
            if precision != "32" and module.weight.numel() >= LARGE_LINEAR:
                module.forward = Bf16Linear(module)
                count += 1
    return count
