import shutil
import urllib.request

from humanscene.view import serve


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
