import json

import pytest
import torch

from humanscene.bench import (
    MATRIX_FEATURES,
    bench_frame,
    cpu_description,
    run_bench,
)
from humanscene.cli import main


def test_the_bench_frame_is_deterministic_and_in_the_image():
    image, detections, camera = bench_frame(160, 120, objects=5)
    again, _, _ = bench_frame(160, 120, objects=5)
    assert image.shape == (120, 160, 3) and (image == again).all()
    assert len(detections.objects) == 5 and len(detections.people) == 1
    for d in detections.objects + detections.people:
        assert (d.box2d[:2] >= 0).all() and d.box2d[2] <= 160 and d.box2d[3] <= 120
    assert camera.world_from_camera[2, 3] == pytest.approx(1.4)


def test_a_tiny_bench_times_both_configurations():
    torch.manual_seed(0)
    result = run_bench(frames=1, warmup=0, width=96, height=64)
    assert set(result) == {"reference", "runtime", "precision", "cpu", "paper",
                           "shipped"}  # fmt: skip
    assert result.pop("runtime") == "torch"  # $HUMANSCENE_RUNTIME in conftest
    assert result.pop("precision") == "bf16"  # auto: int8 needs openvino
    cpu = result.pop("cpu")
    assert (
        cpu["name"] and cpu["cores"] >= 1 and set(cpu["matrix"]) <= set(MATRIX_FEATURES)
    )
    reference = result.pop("reference")["median_s"]
    for row in result.values():
        assert 0 < row["median_s"] <= row["p90_s"] + 1e-9
        assert row["ratio"] == pytest.approx(row["median_s"] / reference)
        assert row["first_frame_s"] > 0 and row["load_s"] > 0
        assert set(row["stages"]) == {"blazepose", "human", "keypoint_fit",
                                      "consistency", "objects", "refine",
                                      "furniture"}  # fmt: skip


def test_the_reference_is_timed_between_the_frames():
    """A pass of the reference before each round of frames: a machine that
    slows down midway slows both."""
    from humanscene.bench import interleaved

    order = []

    class Timed:
        def __init__(self, name, seconds):
            self.name, self.seconds = name, seconds

        def __call__(self, *frame):
            order.append(self.name)
            return type("S", (), {"meta": {"seconds": {"total": self.seconds,
                                                       "x": 0.5}}})  # fmt: skip

    def reference():
        order.append("ref")
        return 0.1 * (1 + len(order) // 3)

    out = interleaved({"a": Timed("a", 0.3), "b": Timed("b", 0.2)}, reference,
                      (None,), frames=3, warmup=1)  # fmt: skip
    assert order == ["ref", "a", "b"] * 4
    assert out["reference"]["median_s"] == pytest.approx(0.3)
    assert out["a"]["ratio"] == pytest.approx(1.0)
    assert out["b"]["median_s"] == 0.2 and out["b"]["stages"] == {"x": 0.5}
    assert out["a"]["first_frame_s"] == 0.3


@pytest.mark.slow
def test_bench_json(capsys):
    assert main(["bench", "--json", "--frames", "1", "--size", "320x240"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) == {"reference", "runtime", "precision", "cpu", "paper",
                           "shipped"}  # fmt: skip
    assert result["paper"]["ratio"] > 0
    assert main(["bench", "--frames", "1", "--size", "320x240"]) == 0
    text = capsys.readouterr().out
    assert "x reference" in text and f"on {result['cpu']['name']}" in text
    assert main(["bench", "--frames", "0"]) == 2


def test_the_paper_configuration_has_the_same_weights_every_launch(anny_body):
    """Seeded, so its compiled trunks are converted once per machine; the
    caller's random stream is left as it was."""
    from humanscene.bench import reconstructor_for

    torch.manual_seed(5)
    expected = torch.rand(1)
    torch.manual_seed(5)
    first = reconstructor_for("paper", "bf16", anny_body, refine=False)
    assert torch.equal(torch.rand(1), expected)
    second = reconstructor_for("paper", "bf16", anny_body, refine=False)
    for a, b in ((first.object_net, second.object_net),
                 (first.human_net, second.human_net)):  # fmt: skip
        state = b.state_dict()
        assert all(torch.equal(v, state[k]) for k, v in a.state_dict().items())


def test_the_cpu_is_read_from_cpuinfo():
    cpuinfo = (
        "processor\t: 0\nmodel name\t: AMD EPYC\n"
        "flags\t\t: fpu avx2 avx512f avx512_bf16 avx512_vnni\n\n"
        "processor\t: 1\nmodel name\t: AMD EPYC\n"
    )
    cpu = cpu_description(cpuinfo)
    assert cpu["name"] == "AMD EPYC"
    assert cpu["matrix"] == ["avx512_bf16", "avx512_vnni"]
    assert cpu_description("")["matrix"] == []
