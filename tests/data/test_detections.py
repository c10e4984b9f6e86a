import json

import numpy as np
import pytest
import torch
from PIL import Image

from humanscene.data.detections import Detections
from humanscene.errors import InputError
from humanscene.scene import mask_to_rle


def write(tmp_path, data) -> str:
    path = tmp_path / "detections.json"
    path.write_text(json.dumps(data))
    return path


def test_reads_boxes_png_and_rle_masks(tmp_path):
    mask = np.zeros((40, 60), bool)
    mask[5:20, 10:30] = True
    Image.fromarray(mask.astype(np.uint8) * 255).save(tmp_path / "chair.png")
    path = write(
        tmp_path,
        {
            "objects": [
                {"category": "chair", "box": [10, 5, 30, 20], "mask": "chair.png"},
                {"category": "table", "box": [-5, 0, 70, 30]},
            ],
            "people": [{"box": [20, 2, 40, 39], "mask": mask_to_rle(mask)}],
        },
    )
    detections = Detections.load(path, 60, 40)
    chair, table = detections.objects
    assert torch.equal(chair.mask, torch.from_numpy(mask))
    assert table.mask is None
    assert table.box2d.tolist() == [0, 0, 60, 30]  # clipped to the image
    assert detections.people[0].category == "person"
    assert torch.equal(detections.people[0].mask, torch.from_numpy(mask))


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"objects": [{"category": "lamp", "box": [0, 0, 5, 5]}]}, "category must be"),
        ({"objects": [{"category": "bed", "box": [0, 0, 5]}]}, "4 finite numbers"),
        ({"objects": [{"category": "bed", "box": [5, 0, 5, 5]}]}, "is empty"),
        ({"people": [{"box": [100, 100, 120, 130]}]}, "outside the 60x40 image"),
        ({"people": [{"box": [0, 0, 5, 5], "mask": "none.png"}]}, "does not exist"),
        ({"people": [{"box": [0, 0, 5, 5], "mask": {"size": [2]}}]}, "not valid RLE"),
        ({"people": [{"box": [0, 0, 5, 5], "mask": mask_to_rle(np.ones((4, 4)))}]},
         "mask is 4x4, the image 60x40"),
        ({"chairs": []}, "unknown keys"),
        ({"people": [{"box": [59.999, 0, 80, 30]}]}, "less than 2.0 px a side"),
        ([{"bbox": [0, 0, 5, 5]}], r"\[0\]: expected \{'bbox'"),
        ([{"bbox": [0, 0, 5], "class": "bed"}], "4 finite numbers"),
        ([{"bbox": [0, 0, 5, 5], "class": 3}], "class must be a string"),
        ("chairs", "Total3D's list"),
    ],
)  # fmt: skip
def test_bad_files_name_the_entry(tmp_path, data, message):
    with pytest.raises(InputError, match=message):
        Detections.load(write(tmp_path, data), 60, 40)


def test_reads_total3d_detections(tmp_path):
    path = write(
        tmp_path,
        [
            {"bbox": [1, 2, 30, 20], "class": "night_stand"},
            {"bbox": [0, 0, 59, 39], "class": "bookshelf"},
            {"bbox": [10, 5, 50, 38], "class": "person"},
            {"bbox": [3, 3, 9, 9], "class": "pillow"},
            {"bbox": [3, 3, 29, 19], "class": "sofa"},
            {"bbox": [5, 5, 15, 15], "class": "lamp"},
        ],
    )
    detections = Detections.load(path, 60, 40)
    assert [o.category for o in detections.objects] == ["cabinet", "shelf", "sofa"]
    assert detections.objects[0].box2d.tolist() == [1, 2, 30, 20]
    assert [p.box2d.tolist() for p in detections.people] == [[10, 5, 50, 38]]
    assert detections.skipped == ["pillow", "lamp"]


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(InputError, match="no such detections file"):
        Detections.load(tmp_path / "none.json", 60, 40)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        Detections.load(tmp_path / "bad.json", 60, 40)


def test_category_ids_follow_the_category_list():
    from humanscene.constants import OBJECT_CATEGORIES
    from humanscene.data.detections import category_ids

    assert category_ids(["sofa", "chair", "shelf"]).tolist() == [
        OBJECT_CATEGORIES.index(c) for c in ("sofa", "chair", "shelf")
    ]
    with pytest.raises(ValueError, match="lamp"):
        category_ids(["chair", "lamp"])


def test_true_detections_of_a_scene_take_its_masks(synth_root):
    from humanscene.data.synth import SynthDataset

    sample = SynthDataset(synth_root, "all")[0]
    scene, count = sample.scene, len(sample.scene.objects)
    detections = Detections.from_scene(scene, sample.amodal, sample.visible)
    assert [d.category for d in detections.objects] == [
        o.category for o in scene.objects
    ]
    assert torch.equal(detections.objects[1].mask, sample.amodal[1])
    assert torch.equal(detections.people[0].mask, sample.visible[count])
    assert torch.equal(detections.people[0].box2d, scene.humans[0].box2d)
    boxes_only = Detections.from_scene(scene)
    assert all(d.mask is None for d in boxes_only.objects + boxes_only.people)
