import numpy as np
import pytest
import torch

from humanscene.data.detect import find_in_photo
from humanscene.data.nanodet import (
    COCO_CLASSES,
    OUTPUTS,
    REG_BINS,
    NanoDet,
    decode,
    detections_from,
)
from humanscene.errors import InputError
from humanscene.geometry.iou import iou_2d

HER = [10, 24, 512, 600]  # her visible body in matplotlib's portrait, by eye


@pytest.fixture(scope="module")
def nanodet():
    return NanoDet(runtime="torch")


def test_decodes_the_box_distribution_of_a_cell():
    """A cell of stride 16 at column 3, row 2 (centre 56, 40) whose distances
    peak at 1, 2, 3 and 4 strides gives the box 56 - 16, 40 - 32, 56 + 48,
    40 + 64; its class score is read as it is."""
    outputs = {}
    for (scores, boxes), cells in zip(OUTPUTS, (52, 26, 13), strict=True):
        outputs[scores] = torch.zeros(cells * cells, len(COCO_CLASSES))
        outputs[boxes] = torch.zeros(cells * cells, 4 * REG_BINS)
    cell = 2 * 26 + 3
    logits = torch.full((4, REG_BINS), -50.0)
    logits[torch.arange(4), torch.tensor([1, 2, 3, 4])] = 50.0
    outputs["Identity_4:0"][cell] = logits.reshape(-1)
    outputs["Identity_1:0"][cell, 56] = 0.9
    boxes, scores = decode(outputs)
    index = 52 * 52 + cell
    assert torch.allclose(boxes[index], torch.tensor([40.0, 8, 104, 104]))
    assert scores[index, 56] == pytest.approx(0.9) and scores.shape == (3549, 80)


def test_finds_the_person_in_a_real_photo(nanodet, grace_hopper):
    image = grace_hopper
    found = nanodet(image)
    people = [f for f in found if f.coco_class == "person"]
    assert len(people) == 1 and people[0].score > 0.6
    assert iou_2d(people[0].box, torch.tensor(HER)) > 0.8
    detections = detections_from(found, 512, 600)
    assert len(detections.people) == 1 and not detections.objects  # a tie is none
    assert detections.people[0].score == people[0].score
    assert nanodet(np.zeros((200, 300, 3), np.uint8)) == []


def test_every_person_gets_blazepose_box_of_the_whole_body(grace_hopper):
    pytest.importorskip("mediapipe")
    image = grace_hopper
    detections, summary = find_in_photo(image)
    (person,) = detections.people
    assert person.keypoints.shape == (33, 3) and person.score > 0.6
    x0, y0, x1, y1 = person.box2d.tolist()
    assert x0 < 50 and y0 < 60 and y1 > 600  # her body goes on below the frame
    assert summary == "found by NanoDet (score > 0.35): 1 person, 0 furniture"
    nobody, summary = find_in_photo(np.zeros((120, 160, 3), np.uint8), False)
    assert not nobody.people and "NanoDet found nobody" in summary


def test_a_missing_model_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setenv("HUMANSCENE_NANODET", str(tmp_path))
    with pytest.raises(InputError, match="`make install` copies it"):
        NanoDet()


def test_the_compiled_graph_finds_what_the_eager_one_does(
    nanodet, grace_hopper, tmp_path, monkeypatch
):
    """On OpenVINO (float32) the same detections, boxes to a thousandth of a
    pixel; the IR is cached, and a graph compiled for 416 x 416 refuses
    another size."""
    pytest.importorskip("openvino")
    monkeypatch.setenv("HUMANSCENE_CACHE", str(tmp_path))
    compiled = NanoDet(runtime="openvino")
    assert compiled.runtime == "openvino"
    (entry,) = (tmp_path / "openvino").glob("NanoDet-*")
    assert (entry / "model.xml").is_file()
    for image in (grace_hopper, grace_hopper[::2, ::3].copy()):
        eager, fast = nanodet(image), compiled(image)
        assert [f.coco_class for f in fast] == [f.coco_class for f in eager]
        assert len(fast) >= 1
        for a, b in zip(fast, eager, strict=True):
            assert torch.allclose(a.box, b.box, atol=1e-3)
            assert a.score == pytest.approx(b.score, abs=1e-5)
    with pytest.raises(ValueError, match="compiled for"):
        compiled.graph({"input_1": torch.zeros(1, 3, 320, 320)})
