import shutil
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from humanscene.view import serve

PUPPETEER = Path(sys.prefix) / "share" / "humanscene" / "browser" / "node_modules"
SCREENSHOT = Path(__file__).parent / "js" / "screenshot.js"


def test_the_viewer_serves_the_scene_and_the_truth(synth_root, tmp_path):
    """The page is served on 127.0.0.1 (the port it got), with a node per
    object and person, the camera, and the true scene where truth.json is."""
    frame = next(synth_root.glob("room_*/frame_*"))
    shutil.copy(frame / "scene.json", tmp_path / "scene.json")
    shutil.copy(frame / "scene.json", tmp_path / "truth.json")
    viewer = serve(tmp_path, port=8611)
    try:
        assert viewer.url.startswith("http://127.0.0.1:")
        page = urllib.request.urlopen(viewer.url, timeout=10).read().decode()
        assert "<html" in page.lower()
        assert viewer.server.get_host() == "127.0.0.1"
        assert "/camera" in viewer.nodes
        assert any(n.startswith("/prediction/person_0") for n in viewer.nodes)
        assert any(n.startswith("/truth/") for n in viewer.nodes)
        taken = serve(tmp_path, port=viewer.server.get_port())  # the port is busy
        assert taken.server.get_port() != viewer.server.get_port()
        taken.stop()
    finally:
        viewer.stop()


@pytest.mark.slow
@pytest.mark.skipif(
    shutil.which("chromium") is None or not (PUPPETEER / "puppeteer-core").exists(),
    reason="needs Debian's chromium and puppeteer-core (make test-all installs it)",
)
def test_a_real_browser_draws_the_scene(synth_root, tmp_path):
    """Headless chromium (software WebGL) draws the furniture and the person:
    the 3D view holds many colours beyond viser's plain background."""
    frame = next(synth_root.glob("room_*/frame_*"))
    shutil.copy(frame / "scene.json", tmp_path / "scene.json")
    viewer = serve(tmp_path, port=8631)
    try:
        shot = tmp_path / "shot.png"
        subprocess.run(
            ["node", str(SCREENSHOT), shutil.which("chromium"), viewer.url, str(shot)],
            check=True, timeout=180,
            env={"NODE_PATH": str(PUPPETEER), "PATH": "/usr/bin:/bin"},
        )  # fmt: skip
    finally:
        viewer.stop()
    pixels = np.asarray(Image.open(shot).convert("RGB"))
    view = pixels[100:600, 300:900].reshape(-1, 3)  # the middle of the 3D view
    colours = len(np.unique(view // 8, axis=0))
    # without objects and people (grid, camera, photo) about 80; with, about 1,300
    assert colours > 300, colours
