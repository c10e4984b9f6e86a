import base64
import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from humanscene.data.tfjs_graph import TfjsGraph
from humanscene.errors import InputError


def text(value: str) -> dict:
    return {"s": base64.b64encode(value.encode()).decode()}


def ints(*values) -> dict:
    return {"list": {"i": [str(v) for v in values]}}


def conv_attr(padding: str, stride: int) -> dict:
    return {
        "padding": text(padding),
        "data_format": text("NHWC"),
        "strides": ints(1, stride, stride, 1),
        "dilations": ints(1, 1, 1, 1),
    }


def write_graph(folder, constants: dict, nodes: list, outputs: list) -> str:
    """A TF.js graph model: constants (name -> array; float16 arrays are
    stored quantized, as TF.js's converter writes them) and op nodes."""
    manifest, blobs = [], []
    for name, array in constants.items():
        entry = {"name": name, "shape": list(array.shape)}
        if array.dtype == np.float16:
            entry |= {"dtype": "float32", "quantization": {"dtype": "float16"}}
        else:
            entry["dtype"] = {np.float32: "float32", np.int32: "int32"}[
                array.dtype.type
            ]
        manifest.append(entry)
        blobs.append(array.tobytes())
    (folder / "model.bin").write_bytes(b"".join(blobs))
    spec = {
        "format": "graph-model",
        "signature": {"outputs": {name: {"name": name} for name in outputs}},
        "modelTopology": {
            "node": [{"name": n, "op": "Const"} for n in constants]
            + [{"name": "input_1", "op": "Placeholder"}]
            + nodes
        },
        "weightsManifest": [{"paths": ["model.bin"], "weights": manifest}],
    }
    (folder / "model.json").write_text(json.dumps(spec))
    return folder / "model.json"


def test_runs_the_ops_detectors_use_as_torch_does(tmp_path):
    rng = np.random.default_rng(0)
    w1 = rng.normal(size=(3, 3, 4, 8)).astype(np.float16)
    w2 = rng.normal(size=(3, 3, 1, 8)).astype(np.float16)  # depthwise: grouped
    bias = rng.normal(size=8).astype(np.float32)
    i32 = lambda *v: np.array(v, np.int32)  # noqa: E731
    constants = {
        "w1": w1, "w2": w2, "bias": bias,
        "paddings": np.array([[0, 0], [1, 1], [1, 1], [0, 0]], np.int32),
        "size": i32(4, 4), "axis": np.array(3, np.int32), "sizes": i32(10, 6),
        "perm": i32(0, 3, 1, 2), "shape": i32(-1, 16),
    }  # fmt: skip
    nodes = [
        {"name": "c1", "op": "Conv2D", "input": ["input_1", "w1"],
         "attr": conv_attr("SAME", 2)},
        {"name": "b1", "op": "AddV2", "input": ["c1", "bias"]},
        {"name": "r1", "op": "LeakyRelu", "input": ["b1"],
         "attr": {"alpha": {"f": 0.1}}},
        {"name": "p2", "op": "Pad", "input": ["r1", "paddings"]},
        {"name": "c2", "op": "Conv2D", "input": ["p2", "w2", "^r1"],
         "attr": conv_attr("VALID", 1)},
        {"name": "m", "op": "MaxPool", "input": ["c2"],
         "attr": {"padding": text("SAME"), "data_format": text("NHWC"),
                  "ksize": ints(1, 3, 3, 1), "strides": ints(1, 2, 2, 1)}},
        {"name": "up", "op": "ResizeBilinear", "input": ["m", "size"],
         "attr": {"half_pixel_centers": {"b": True}, "align_corners": {"b": False}}},
        {"name": "cat", "op": "ConcatV2", "input": ["up", "r1", "axis"]},
        {"name": "split", "op": "SplitV", "input": ["cat", "sizes", "axis"]},
        {"name": "sig", "op": "Sigmoid", "input": ["split"]},
        {"name": "t", "op": "Transpose", "input": ["split:1", "perm"]},
        {"name": "flat", "op": "Reshape", "input": ["t", "shape"]},
        {"name": "out", "op": "Identity", "input": ["flat"]},
    ]  # fmt: skip
    graph = TfjsGraph(write_graph(tmp_path, constants, nodes, ["sig", "out"]))
    x = torch.randn(1, 8, 8, 4)
    got = graph({"input_1": x})

    def conv(x, w, **kw):
        weight = torch.from_numpy(w.astype(np.float32)).permute(3, 2, 0, 1)
        return F.conv2d(x, weight, **kw)

    nchw = x.permute(0, 3, 1, 2)
    r1 = F.leaky_relu(
        conv(F.pad(nchw, (0, 1, 0, 1)), w1, stride=2)  # SAME at stride 2: 1 at the end
        + torch.from_numpy(bias)[:, None, None],
        0.1,
    )
    c2 = conv(F.pad(r1, (1, 1, 1, 1)), w2, groups=8)
    m = F.max_pool2d(F.pad(c2, (0, 1, 0, 1), value=-torch.inf), 3, 2)
    up = F.interpolate(m, size=(4, 4), mode="bilinear", align_corners=False)
    cat = torch.cat([up, r1], 1)
    assert torch.allclose(got["sig"], torch.sigmoid(cat[:, :10]).permute(0, 2, 3, 1))
    assert torch.allclose(got["out"], cat[:, 10:].reshape(-1, 16), atol=1e-6)


def test_unknown_ops_and_broken_files_are_refused(tmp_path):
    weights = {"w": np.zeros(3, np.float32)}
    nodes = [{"name": "y", "op": "Erf", "input": ["input_1"]}]
    with pytest.raises(InputError, match=r"ops \['Erf'\] are not supported"):
        TfjsGraph(write_graph(tmp_path, weights, nodes, ["y"]))
    (tmp_path / "model.bin").write_bytes(b"\0" * 5)
    with pytest.raises(InputError, match="not a readable TF.js graph model"):
        TfjsGraph(tmp_path / "model.json")
    (tmp_path / "model.bin").unlink()
    with pytest.raises(InputError, match="missing file"):
        TfjsGraph(tmp_path / "model.json")
