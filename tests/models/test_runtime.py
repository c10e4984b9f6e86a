import pytest
import torch

from humanscene import compiled
from humanscene.compiled import default_runtime
from humanscene.errors import InputError
from humanscene.models import runtime
from humanscene.models.backbones import ResNetTrunk
from humanscene.models.runtime import (
    LARGE_LINEAR,
    Bf16Linear,
    auto_precision,
    check_runtime,
    compile_trunk,
    cpu_flags,
    trunk_precision,
    use_bf16_linears,
    use_runtime,
    weights_key,
)

pytest.importorskip("openvino")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HUMANSCENE_CACHE", str(tmp_path))
    return tmp_path / "openvino"


@pytest.fixture(scope="module")
def trunk():
    torch.manual_seed(0)
    return ResNetTrunk("resnet18").eval()


def test_openvino_float32_matches_eager_at_any_batch(cache, trunk):
    compiled = compile_trunk(trunk, (3, 64, 64), "32")
    for batch in (3, 1):
        crops = torch.randn(batch, 3, 64, 64)
        with torch.no_grad():
            expected = trunk(crops)
        out = compiled(crops.contiguous(memory_format=torch.channels_last))
        assert out.shape == expected.shape and out.dtype == torch.float32
        assert torch.allclose(out, expected, atol=1e-4, rtol=1e-4)
    empty = compiled(torch.zeros(0, 3, 64, 64))  # a frame without objects
    assert empty.shape == (0, *expected.shape[1:])
    bf16 = compile_trunk(trunk, (3, 64, 64), "bf16")(crops)
    assert (bf16 - expected).abs().max() < 0.05 * expected.abs().max()


def test_the_converted_trunk_is_cached_and_a_damaged_entry_converted_again(
    cache, trunk, monkeypatch
):
    compile_trunk(trunk, (3, 64, 64), "32")
    (entry,) = [p for p in cache.iterdir() if not p.name.startswith(".")]
    assert (entry / "model.xml").is_file() and (entry / "model.bin").is_file()
    converted = []
    convert = compiled.saved_ir
    monkeypatch.setattr(
        compiled, "saved_ir", lambda *a: converted.append(1) or convert(*a)
    )
    compile_trunk(trunk, (3, 64, 64), "32")
    assert converted == []  # read from the cache
    (entry / "model.xml").write_text("not a model")
    crops = torch.randn(2, 3, 64, 64)
    out = compile_trunk(trunk, (3, 64, 64), "32")(crops)
    with torch.no_grad():
        assert converted == [1] and torch.allclose(out, trunk(crops), atol=1e-4)
    assert (entry / "model.xml").read_text() != "not a model"


def test_the_compiled_model_is_kept_and_a_damaged_one_compiled_again(cache, trunk):
    """OpenVINO's model cache holds the compiled trunk; a damaged blob gives
    way to a fresh compile, with the same features."""
    crops = torch.randn(2, 3, 64, 64)
    first = compile_trunk(trunk, (3, 64, 64), "32")(crops)
    blobs = list((cache.parent / "openvino-compiled").glob("*.blob"))
    assert len(blobs) == 1 and blobs[0].stat().st_size > 1000
    blobs[0].write_bytes(b"not a compiled model")
    again = compile_trunk(trunk, (3, 64, 64), "32")(crops)
    assert torch.equal(first, again)


def test_the_key_follows_the_weights_and_the_input(trunk):
    key = weights_key(trunk, (3, 64, 64), "1")
    assert key == weights_key(trunk, (3, 64, 64), "1")
    assert key != weights_key(trunk, (3, 96, 96), "1")
    assert key != weights_key(trunk, (3, 64, 64), "2")
    other = ResNetTrunk("resnet18")
    assert key != weights_key(other, (3, 64, 64), "1")


def test_use_runtime_switches_forward_and_keeps_the_weights(cache, trunk):
    state = {k: v.clone() for k, v in trunk.state_dict().items()}
    use_runtime([(trunk, (3, 64, 64))], "openvino", "32")
    assert "forward" in trunk.__dict__
    crops = torch.randn(2, 3, 64, 64)
    out = trunk(crops)
    use_runtime([(trunk, (3, 64, 64))], "torch", "32")
    assert "forward" not in trunk.__dict__
    with torch.no_grad():
        assert torch.allclose(out, trunk(crops), atol=1e-4)
    assert all(torch.equal(v, trunk.state_dict()[k]) for k, v in state.items())


def test_runtime_names_and_the_default(monkeypatch):
    with pytest.raises(InputError, match="runtime must be one of"):
        check_runtime("tensorrt")
    monkeypatch.setenv("HUMANSCENE_RUNTIME", "openvino")
    assert default_runtime() == "openvino"
    monkeypatch.setenv("HUMANSCENE_RUNTIME", "onnx")
    with pytest.raises(InputError, match="runtime must be one of"):
        default_runtime()
    monkeypatch.delenv("HUMANSCENE_RUNTIME")
    assert default_runtime() == "openvino"  # installed here
    monkeypatch.setattr(compiled.importlib.util, "find_spec", lambda name: None)
    assert default_runtime() == "torch"
    with pytest.raises(InputError, match="pip install openvino"):
        check_runtime("openvino")


def test_bf16_runs_the_trunks_in_bf16_but_efficientnet(cache, trunk):
    from humanscene.models.backbones import EfficientNetTrunk

    lite = EfficientNetTrunk()
    assert trunk_precision(lite, "bf16") == "32"
    assert trunk_precision(trunk, "bf16") == "bf16"
    assert trunk_precision(trunk, "32") == "32"
    assert trunk_precision(lite, "int8") == "int8"
    from humanscene.config import ObjectNetConfig
    from humanscene.models import build_object_net

    objects = build_object_net(ObjectNetConfig(backbone="efficientnet_lite0"))
    assert trunk_precision(objects.trunk, "bf16") == "bf16"  # its boxes keep
    use_runtime([(trunk, (3, 64, 64)), (lite, (3, 64, 64))], "torch", "bf16")
    assert "forward" in trunk.__dict__ and "forward" not in lite.__dict__
    crops = torch.randn(2, 3, 64, 64)
    with torch.no_grad():
        out = trunk(crops)
        use_runtime([(trunk, (3, 64, 64))], "torch", "32")
        exact = trunk(crops)
    assert out.dtype == torch.float32 and not torch.equal(out, exact)
    assert (out - exact).abs().max() < 0.05 * exact.abs().max()


def test_int8_is_calibrated_once_and_close_to_float32(cache, trunk):
    pytest.importorskip("nncf")
    torch.manual_seed(1)
    calls = []

    def samples(module):
        calls.append(module)
        return [torch.rand(4, 3, 64, 64).numpy() for _ in range(4)]

    crops = torch.rand(3, 3, 64, 64)
    with torch.no_grad():
        exact = trunk(crops)
    out = compile_trunk(trunk, (3, 64, 64), "int8", samples)(crops)
    assert calls == [trunk] and out.shape == exact.shape
    error = (out - exact).abs().max() / exact.abs().max()
    assert 0 < error < 0.1  # quantized, not the float model
    (entry,) = cache.glob("*-int8")
    assert (entry / "model.xml").is_file()
    again = compile_trunk(trunk, (3, 64, 64), "int8", samples)(crops)
    assert calls == [trunk] and torch.equal(again, out)  # read from the cache
    with pytest.raises(InputError, match="needs calibration"):
        compile_trunk(ResNetTrunk("resnet18").eval(), (3, 64, 64), "int8")


def test_int8_runs_on_openvino_only(monkeypatch):
    with pytest.raises(InputError, match="openvino only"):
        check_runtime("torch", "int8")
    with pytest.raises(InputError, match="precision must be one of"):
        check_runtime("openvino", "fp8")
    monkeypatch.setattr(
        runtime.importlib.util, "find_spec",
        lambda name: None if name == "nncf" else object(),
    )  # fmt: skip
    with pytest.raises(InputError, match="pip install nncf"):
        check_runtime("openvino", "int8")


def test_auto_precision_is_int8_on_vnni_cpus_without_amx(monkeypatch):
    zen4 = {"avx2", "avx512f", "avx512_bf16", "avx512_vnni"}
    sapphire_rapids = zen4 | {"amx_bf16", "amx_int8", "amx_tile"}
    assert auto_precision("openvino", True, zen4) == "int8"
    assert auto_precision("openvino", True, sapphire_rapids) == "bf16"
    assert auto_precision("openvino", True, {"avx2"}) == "bf16"  # no VNNI
    assert auto_precision("openvino", True, set()) == "bf16"  # not x86 Linux
    assert auto_precision("torch", True, zen4) == "bf16"  # int8 is openvino's
    assert auto_precision("openvino", False, zen4) == "bf16"  # nothing to calibrate
    monkeypatch.setattr(
        runtime.importlib.util, "find_spec",
        lambda name: None if name == "nncf" else object(),
    )  # fmt: skip
    assert auto_precision("openvino", True, zen4) == "bf16"


def test_the_cpu_flags_are_read_from_cpuinfo():
    cpuinfo = "processor\t: 0\nmodel name\t: X\nflags\t\t: fpu avx2 avx_vnni\n\n"
    assert cpu_flags(cpuinfo) == {"fpu", "avx2", "avx_vnni"}
    assert cpu_flags("") == set() and cpu_flags("model name : X") == set()


def test_a_read_only_cache_converts_in_memory(cache, trunk, monkeypatch):
    def refuse(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(compiled.tempfile, "mkdtemp", refuse)
    crops = torch.randn(2, 3, 64, 64)
    out = compile_trunk(trunk, (3, 64, 64), "32")(crops)
    with torch.no_grad():
        assert torch.allclose(out, trunk(crops), atol=1e-4)
    assert not cache.exists() or not any(cache.glob("*/model.xml"))


SIGNAL_AFTER_RELEASE = """
import gc, os, signal, threading
from humanscene.models.backbones import ResNetTrunk
from humanscene.models.runtime import compile_trunk
held = [compile_trunk(ResNetTrunk("resnet18").eval(), (3, 32, 32), "32")]
def release():
    held.clear()
    gc.collect()
thread = threading.Thread(target=release)
thread.start()
thread.join()
got = []
signal.signal(signal.SIGTERM, lambda number, frame: got.append(number))
os.kill(os.getpid(), signal.SIGTERM)
print("handled", got)
"""


def test_a_signal_after_a_compiled_trunk_is_released_elsewhere(cache):
    """OpenVINO's CPU plugin, released from another thread, used to leave the
    main thread an unmapped signal stack: the next signal crashed."""
    import subprocess
    import sys

    run = subprocess.run(
        [sys.executable, "-c", SIGNAL_AFTER_RELEASE],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    assert "handled [15]" in run.stdout


def test_large_linear_layers_read_bf16_weights_under_bf16_and_int8():
    big = torch.nn.Linear(1000, LARGE_LINEAR // 1000)
    small = torch.nn.Linear(1000, 10)
    network = torch.nn.Sequential(big, torch.nn.ReLU(), small)
    x = torch.randn(4, 1000)
    expected = network(x)
    state = {k: v.clone() for k, v in network.state_dict().items()}
    for precision in ("bf16", "int8"):
        assert use_bf16_linears(network, precision) == 1
        assert isinstance(big.forward, Bf16Linear) and "forward" not in vars(small)
        out = network(x)
        assert out.dtype == torch.float32 and not torch.equal(out, expected)
        assert torch.allclose(out, expected, rtol=0.05, atol=0.02)
    assert use_bf16_linears(network, "32") == 0
    assert torch.equal(network(x), expected)
    assert all(torch.equal(v, network.state_dict()[k]) for k, v in state.items())


def test_the_trunks_linear_layers_stay_as_they_are():
    network = torch.nn.ModuleDict({
        "trunk": torch.nn.Sequential(torch.nn.Linear(1000, LARGE_LINEAR // 1000)),
        "head": torch.nn.Linear(1000, LARGE_LINEAR // 1000),
    })  # fmt: skip
    assert use_bf16_linears(network, "bf16", [network["trunk"]]) == 1
    assert isinstance(network["head"].forward, Bf16Linear)
    assert "forward" not in vars(network["trunk"][0])
