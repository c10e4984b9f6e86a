import io

import numpy as np
import trimesh
from PIL import Image

from humanscene import Scene
from humanscene.data.images import read_rgb
from humanscene.export import export_scene, png_bytes


def test_a_scene_exports_its_four_files(synth_root, anny_body, tmp_path):
    folder = next(synth_root.glob("room_*/frame_*"))
    scene = Scene.load(folder / "scene.json")
    image = read_rgb(folder / "rgb.png")
    written = export_scene(scene, image, tmp_path / "out", anny_body)
    assert {p.name for p in written} == {"scene.json", "scene.glb", "views.png",
                                         "overlay.png"}  # fmt: skip
    again = Scene.load(tmp_path / "out" / "scene.json")
    assert len(again.objects) == len(scene.objects)
    glb = trimesh.load(tmp_path / "out" / "scene.glb")
    assert len(glb.geometry) == len(scene.objects) + 2  # the objects, the body, a floor
    assert Image.open(tmp_path / "out" / "overlay.png").size == image.shape[1::-1]
    without = export_scene(scene, None, tmp_path / "plain", anny_body)
    assert "overlay.png" not in {p.name for p in without}


def test_png_bytes_round_trip():
    image = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    assert (np.asarray(Image.open(io.BytesIO(png_bytes(image)))) == image).all()


def test_the_glb_passes_the_khronos_validator_with_named_nodes(
    synth_root, anny_body, tmp_path, capsys
):
    """0 errors and 0 warnings from gltf-validator; one named node and a
    named material per person, object and floor (and the layout's walls)."""
    import json
    import struct

    from humanscene.cli import main
    from humanscene.geometry.boxes import Box3D
    from humanscene.gltf import validate_gltf

    folder = next(synth_root.glob("room_*/frame_*"))
    scene = Scene.load(folder / "scene.json")
    scene.layout = Box3D.from_yaw(
        np.array([1.0, 2.0, 1.3]), np.array([4.0, 5.0, 2.6]), np.array(0.3)
    )
    export_scene(scene, None, tmp_path, anny_body)
    report = validate_gltf(tmp_path / "scene.glb")
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0
    data = (tmp_path / "scene.glb").read_bytes()
    gltf = json.loads(data[20 : 20 + struct.unpack("<I", data[12:16])[0]])
    nodes = [n["name"] for n in gltf["nodes"]]
    expected = [f"{o.category}_{i}" for i, o in enumerate(scene.objects)]
    assert nodes[: len(expected) + 1] == [*expected, "person_0"]
    assert {"floor", "wall_0", "wall_3"} <= set(nodes)
    materials = {m["name"] for m in gltf["materials"]}
    assert {"person", "floor", "wall", scene.objects[0].category} <= materials
    assert main(["validate", str(tmp_path / "scene.glb")]) == 0
    assert "ok: " in capsys.readouterr().out
    (tmp_path / "broken.glb").write_bytes(data[:100])
    assert main(["validate", str(tmp_path / "broken.glb")]) == 1
    assert "invalid: " in capsys.readouterr().err
