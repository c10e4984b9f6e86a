import json

import numpy as np
import pytest

from humanscene.data.synth import SynthDataset
from humanscene.errors import InputError
from humanscene.sequence import INDEX, is_sequence, reconstruct_sequence


@pytest.fixture(scope="module")
def frames(synth_root):
    """Two synthetic frames of one room: images, true detections, the camera."""
    from humanscene.data.detections import Detections

    data = SynthDataset(synth_root, "all")
    samples = [data[0], data[1]]
    detections = [Detections.from_scene(s.scene) for s in samples]
    return samples, detections


def write_detections(detections, path):
    path.write_text(json.dumps({
        "objects": [{"category": o.category, "box": o.box2d.tolist()}
                    for o in detections.objects],
        "people": [{"box": p.box2d.tolist()} for p in detections.people],
    }))  # fmt: skip


def test_a_folder_goes_frame_by_frame_and_resumes(frames, tiny_reconstructor, tmp_path):
    from PIL import Image

    samples, detections = frames
    photos, boxes = tmp_path / "photos", tmp_path / "boxes"
    photos.mkdir(), boxes.mkdir()
    for k, (sample, found) in enumerate(zip(samples, detections, strict=True)):
        Image.fromarray(sample.image.numpy()).save(photos / f"p{k}.png")
        write_detections(found, boxes / f"p{k}.json")
    (photos / "p2.png").write_text("not an image")
    assert is_sequence(photos) and not is_sequence(photos / "p0.png")
    out = tmp_path / "out"
    camera = samples[0].scene.camera
    counts = reconstruct_sequence(tiny_reconstructor, photos, out, str(boxes), camera)
    assert counts == {"frames": 3, "written": 2, "skipped": 0, "failed": 1}
    index = [json.loads(line) for line in (out / INDEX).read_text().splitlines()]
    assert [e["name"] for e in index] == ["p0", "p1", "p2"]
    assert "not a readable image" in index[2]["error"]
    assert index[0]["people"] == 1 and (out / "frame_00001" / "scene.glb").is_file()
    (photos / "p2.png").unlink()  # the bad one removed: nothing left to do
    again = reconstruct_sequence(tiny_reconstructor, photos, out, str(boxes), camera)
    assert again == {"frames": 2, "written": 0, "skipped": 2, "failed": 0}
    assert len((out / INDEX).read_text().splitlines()) == 2


def test_a_full_disk_stops_the_run_and_indexes_only_whole_frames(
    frames, tiny_reconstructor, tmp_path, monkeypatch
):
    """The files are written beside the next frame's reconstruction: an
    OSError there comes out of the run, and the index lists only the frames
    written before it; the run again writes the rest."""
    from PIL import Image

    import humanscene.sequence as sequence

    samples, detections = frames
    photos, boxes = tmp_path / "photos", tmp_path / "boxes"
    photos.mkdir(), boxes.mkdir()
    for k in range(4):
        Image.fromarray(samples[k % 2].image.numpy()).save(photos / f"p{k}.png")
        write_detections(detections[k % 2], boxes / f"p{k}.json")
    export, calls = sequence.export_scene, []

    def full_at_the_second(scene, image, out, **kwargs):
        calls.append(out.name)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(out / "scene.glb"))
        return export(scene, image, out, **kwargs)

    monkeypatch.setattr(sequence, "export_scene", full_at_the_second)
    out, camera = tmp_path / "out", samples[0].scene.camera
    with pytest.raises(OSError, match="No space left"):
        reconstruct_sequence(tiny_reconstructor, photos, out, str(boxes), camera)
    index = [json.loads(line) for line in (out / INDEX).read_text().splitlines()]
    assert [e["name"] for e in index] == ["p0"]
    assert calls == ["frame_00000", "frame_00001"]  # nothing written after it
    assert not (out / "frame_00001" / "scene.json").exists()
    monkeypatch.setattr(sequence, "export_scene", export)
    again = reconstruct_sequence(tiny_reconstructor, photos, out, str(boxes), camera)
    assert again == {"frames": 4, "written": 3, "skipped": 1, "failed": 0}
    names = [json.loads(x)["name"] for x in (out / INDEX).read_text().splitlines()]
    assert names == ["p0", "p1", "p2", "p3"]


def test_people_found_ahead_give_the_scenes_of_single_photos(
    grace_hopper, tiny_reconstructor, tmp_path
):
    """Without a detections file each frame's people are found on a thread
    ahead of the Reconstructor, with BlazePose graphs of its own: the same
    scene as the photo alone; a frame where nobody is found fails in its
    place in the index."""
    pytest.importorskip("mediapipe")
    from PIL import Image

    from humanscene.sequence import reconstruct_frame

    photos = tmp_path / "photos"
    photos.mkdir()
    Image.fromarray(grace_hopper).save(photos / "a.png")
    Image.fromarray(np.zeros((120, 160, 3), np.uint8)).save(photos / "b.png")
    Image.fromarray(grace_hopper).save(photos / "c.png")
    out = tmp_path / "out"
    counts = reconstruct_sequence(tiny_reconstructor, photos, out)
    assert counts == {"frames": 3, "written": 2, "skipped": 0, "failed": 1}
    index = [json.loads(line) for line in (out / INDEX).read_text().splitlines()]
    assert [e["name"] for e in index] == ["a", "b", "c"]
    assert "no person or furniture found" in index[1]["error"]
    alone = reconstruct_frame(tiny_reconstructor, grace_hopper, "a", None, None, None)
    for folder in ("frame_00000", "frame_00002"):
        written = json.loads((out / folder / "scene.json").read_text())
        (human,) = written["humans"]
        assert human["box2d"] == alone.humans[0].box2d.tolist()
        assert human["keypoints2d"] == alone.humans[0].keypoints2d.tolist()
        assert written["meta"]["detections"] == alone.meta["detections"]


def test_a_video_gives_a_scene_per_frame(frames, tiny_reconstructor, tmp_path):
    import cv2

    samples, detections = frames
    image = samples[0].image.numpy()
    video = tmp_path / "clip.avi"
    height, width = image.shape[:2]
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10,
                             (width, height))  # fmt: skip
    for _ in range(3):
        writer.write(np.ascontiguousarray(image[..., ::-1]))
    writer.release()
    write_detections(detections[0], tmp_path / "det.json")
    out = tmp_path / "out"
    counts = reconstruct_sequence(
        tiny_reconstructor, video, out, str(tmp_path / "det.json"),
        samples[0].scene.camera,
    )  # fmt: skip
    assert counts["written"] == 3 and counts["failed"] == 0
    names = [json.loads(x)["name"] for x in (out / INDEX).read_text().splitlines()]
    assert names == ["frame_00000", "frame_00001", "frame_00002"]
    lines = (out / INDEX).read_text().splitlines()
    (out / INDEX).write_text("\n".join(lines[:2]) + "\n" + lines[2][:10])  # cut
    again = reconstruct_sequence(
        tiny_reconstructor, video, out, str(tmp_path / "det.json"),
        samples[0].scene.camera,
    )  # fmt: skip
    assert again["written"] == 1 and again["skipped"] == 2
    (tmp_path / "bad.avi").write_text("no video")
    with pytest.raises(InputError, match="bad.avi: not a readable video"):
        reconstruct_sequence(tiny_reconstructor, tmp_path / "bad.avi", out)


def test_the_command_reconstructs_a_folder_and_names_its_failures(
    frames, tiny_checkpoints, tmp_path, capsys
):
    from PIL import Image

    from humanscene.cli import main

    samples, detections = frames
    photos, boxes = tmp_path / "photos", tmp_path / "boxes"
    photos.mkdir(), boxes.mkdir()
    Image.fromarray(samples[0].image.numpy()).save(photos / "a.png")
    write_detections(detections[0], boxes / "a.json")
    Image.new("RGB", (8, 8)).save(photos / "b.png")  # too small to reconstruct
    camera = samples[0].scene.to_dict()["camera"]
    (tmp_path / "camera.json").write_text(json.dumps(camera))
    args = ["reconstruct", str(photos), "--detections", str(boxes), "--camera",
            str(tmp_path / "camera.json"), "--out", str(tmp_path / "out"),
            "--object-ckpt", str(tiny_checkpoints / "objectnet.pt"),
            "--human-ckpt", str(tiny_checkpoints / "humannet.pt")]  # fmt: skip
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert "2 frames; wrote 1" in out and "1 failed" in out
    assert "frame 1 (b)" in err and "1 frames failed" in err
