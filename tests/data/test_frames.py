import shutil

import pytest
import torch

from humanscene.constants import CONTACT_SEGMENTS
from humanscene.data.frames import (
    EpochShuffle,
    HumanBatch,
    HumanFrames,
    ObjectBatch,
    ObjectFrames,
    collate_objects,
    collate_people,
    frame_loader,
    split_frames,
)
from humanscene.errors import InputError


@pytest.fixture(scope="module")
def frames(synth_root, anny_body):
    return HumanFrames(synth_root, "all", anny_body)


def test_a_frame_carries_its_objects_and_person(frames):
    item = frames[0]
    scene = frames.scenes[0]
    count = len(scene.objects)
    assert item["image"].shape == (3, scene.camera.height, scene.camera.width)
    assert item["boxes2d"].shape == (count, 4) and item["categories"].shape == (count,)
    assert item["pose"].shape == (24, 3, 3) and item["shape"].shape == (6,)
    assert item["kind"] in ("stand", "sit", "lie", "touch")
    assert item["occlusion"].shape[1:] == (0, 0)  # HumanNet reads no masks
    assert item["human"].batch_shape == (len(CONTACT_SEGMENTS),)


def test_object_frames_read_occlusion_masks(synth_root, anny_body):
    objects = ObjectFrames(synth_root, "all", anny_body)
    item = objects[0]
    assert item["occlusion"].shape[0] == len(objects.scenes[0].objects)
    assert item["occlusion"].dtype == torch.bool and item["occlusion"].any()


def test_collated_batches_index_objects_by_frame(frames):
    items = [frames[i] for i in range(3)]
    batch = collate_people(items)
    assert isinstance(batch, HumanBatch) and isinstance(batch.objects, ObjectBatch)
    counts = [len(i["boxes2d"]) for i in items]
    assert batch.objects.frames.tolist() == [
        f for f, n in enumerate(counts) for _ in range(n)
    ]
    assert torch.equal(batch.objects.K[counts[0]], items[1]["K"])
    assert batch.person_boxes.shape == (3, 4) and batch.kinds == [
        i["kind"] for i in items
    ]
    objects = collate_objects(items)
    assert torch.equal(objects.boxes2d, batch.objects.boxes2d)


def test_loaders_collate_by_dataset_kind(frames, synth_root, anny_body):
    assert isinstance(next(iter(frame_loader(frames, 2))), HumanBatch)
    objects = ObjectFrames(synth_root, "all", anny_body)
    first = next(iter(frame_loader(objects, 2)))
    assert isinstance(first, ObjectBatch) and first.images.shape[0] == 2
    shuffled = [b.boxes2d[0].tolist() for b in frame_loader(objects, 1, True, 3)]
    again = [b.boxes2d[0].tolist() for b in frame_loader(objects, 1, True, 3)]
    assert shuffled == again  # the order is seeded


def test_several_datasets_train_as_one(frames, synth_root, anny_body, tmp_path):
    one = split_frames(HumanFrames, synth_root, "all", anny_body)
    assert isinstance(one, HumanFrames)
    both = split_frames(HumanFrames, [synth_root, synth_root], "all", anny_body)
    assert len(both) == 2 * len(frames) and len(both.scenes) == len(both)
    assert both.scenes[len(frames)] is not None and str(synth_root) in both.root
    batch = next(iter(frame_loader(both, len(both))))
    assert isinstance(batch, HumanBatch) and batch.person_boxes.shape[0] == len(both)
    assert torch.equal(batch.objects.images[0], batch.objects.images[len(frames)])
    both.require_blazepose()
    bare = tmp_path / "bare"
    shutil.copytree(synth_root, bare)
    next(bare.rglob("blazepose.npz")).unlink()
    mixed = split_frames(HumanFrames, [synth_root, bare], "all", anny_body)
    with pytest.raises(InputError, match=f"{bare}: 1 of .* no blazepose.npz"):
        mixed.require_blazepose()


def test_each_process_takes_every_nth_frame_of_one_shared_order(monkeypatch):
    import humanscene.data.frames as frames_module

    whole = list(EpochShuffle(5, seed=3))
    assert sorted(whole) == list(range(5))
    shares = []
    for rank in (0, 1):
        monkeypatch.setattr(frames_module, "process_ranks", lambda r=rank: (r, 2))
        sampler = EpochShuffle(5, seed=3, shard=True)
        shares.append(list(sampler))
        assert len(sampler) == 3
        assert list(EpochShuffle(5, seed=3)) == whole  # unsharded: all frames
    assert shares[0] == whole[0::2] and shares[1] == [*whole[1::2], whole[0]]
