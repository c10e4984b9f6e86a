import numpy as np
import pytest
from PIL import Image

from humanscene.data.images import read_depth_mm, read_rgb
from humanscene.errors import InputError


def test_images_come_back_as_rgb_and_depth_in_metres(tmp_path):
    Image.fromarray(np.full((40, 60), 128, np.uint8)).save(tmp_path / "grey.png")
    rgb = read_rgb(tmp_path / "grey.png")
    assert rgb.shape == (40, 60, 3) and rgb.dtype == np.uint8 and (rgb == 128).all()
    # 16-bit greyscale is scaled to 8 bits, not clipped to white
    ramp = np.tile(np.linspace(0, 65535, 60).astype(np.uint16), (40, 1))
    Image.fromarray(ramp).save(tmp_path / "grey16.png")
    rgb = read_rgb(tmp_path / "grey16.png")
    assert rgb[0, 0, 0] == 0 and rgb[0, -1, 0] == 255 and 120 < rgb[0, 30, 1] < 135
    Image.fromarray(np.full((4, 6), 1500, np.uint16)).save(tmp_path / "depth.png")
    assert np.allclose(read_depth_mm(tmp_path / "depth.png"), 1.5)


def test_bad_image_files_are_named(tmp_path):
    (tmp_path / "junk.png").write_bytes(b"junk")
    with pytest.raises(InputError, match="junk.png: not a readable image"):
        read_rgb(tmp_path / "junk.png")
    with pytest.raises(InputError, match="no such image file"):
        read_rgb(tmp_path / "none.png")
    Image.fromarray(np.zeros((1, 1, 3), np.uint8)).save(tmp_path / "dot.png")
    with pytest.raises(
        InputError, match="dot.png: the image is 1x1; it needs at least"
    ):
        read_rgb(tmp_path / "dot.png")
    with pytest.raises(InputError, match="not a readable image"):
        read_rgb(tmp_path)  # a folder
    Image.fromarray(np.zeros((4, 6, 3), np.uint8)).save(tmp_path / "colour.png")
    with pytest.raises(InputError, match="single-channel 16-bit depth"):
        read_depth_mm(tmp_path / "colour.png")
