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
