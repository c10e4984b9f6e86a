import torch
from torchvision.ops import roi_align

from humanscene.data.crops import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    box_masks,
    crop_images,
    crop_masks,
    jitter_boxes,
    occlusion_masks,
    resample,
)


def test_crops_resample_the_box():
    image = torch.zeros(1, 3, 40, 60)
    image[0, 0, 9:21, 29:51] = 1.0  # a red block, a pixel beyond the box
    crops = crop_images(
        image, torch.tensor([[30.0, 10, 50, 20]]), torch.tensor([0]), 16
    )
    mean, std = torch.tensor(IMAGENET_MEAN), torch.tensor(IMAGENET_STD)
    pixels = crops[0] * std[:, None, None] + mean[:, None, None]
    assert crops.shape == (1, 3, 16, 16)
    assert torch.allclose(pixels[0], torch.ones(16, 16), atol=1e-5)
    assert torch.allclose(pixels[1], torch.zeros(16, 16), atol=1e-5)


def test_masks_jitter_and_occlusion(rng):
    box = torch.tensor([[2.0, 3.0, 6.0, 8.0]])
    filled = box_masks(box, 10, 10)
    assert filled.sum() == 4 * 5 and filled[0, 3, 2] and not filled[0, 8, 2]
    inner = torch.tensor([[3.0, 4.0, 5.0, 7.0]])  # a pixel inside: no edge blending
    assert torch.allclose(crop_masks(filled, inner, 8), torch.ones(1, 1, 8, 8))
    person = torch.zeros(10, 10, dtype=torch.bool)
    person[:, :4] = True
    assert occlusion_masks(filled, person).sum() == 2 * 5
    many = torch.tensor([[10.0, 10, 50, 40]]).repeat(100, 1)
    moved = jitter_boxes(many, 64, 48, scale=0.2, shift=0.1, generator=rng)
    assert not torch.allclose(moved, many)
    assert (
        (moved >= 0).all() and (moved[:, 2] <= 64).all() and (moved[:, 3] <= 48).all()
    )
    width = moved[:, 2] - moved[:, 0]
    assert width.min() > 30 and width.max() <= 40 * 1.2 + 1e-4


def test_resample_takes_roi_aligns_samples(rng):
    """The CPU path equals torchvision's roi_align: boxes inside, across and
    outside the image edges, shrunk and enlarged, adaptive and fixed
    sampling, two images."""
    images = torch.rand(2, 3, 48, 64, generator=rng)
    corner = torch.rand(12, 2, generator=rng) * torch.tensor([80.0, 60]) - 10
    size = torch.rand(12, 2, generator=rng) * torch.tensor([70.0, 50]) + 0.5
    boxes = torch.cat([corner, corner + size], 1)
    frames = torch.arange(12) % 2
    rois = torch.cat([frames[:, None].float(), boxes], 1)
    for output, sampling in ((8, 0), (16, 2), (40, 1), (5, 0)):
        expected = roi_align(
            images, rois, output, sampling_ratio=sampling, aligned=True
        )
        got = resample(images, boxes, frames, output, sampling)
        assert got.shape == expected.shape
        assert torch.allclose(got, expected, atol=1e-5), (output, sampling)
    masks = torch.rand(12, 48, 64, generator=rng) > 0.5
    expected = roi_align(
        masks[:, None].float(),
        torch.cat([torch.arange(12)[:, None].float(), boxes], 1),
        8,
        aligned=True,
    )
    assert torch.allclose(crop_masks(masks, boxes, 8), expected, atol=1e-5)


def test_no_boxes_give_no_crops():
    images = torch.rand(1, 3, 20, 30)
    crops = resample(images, torch.zeros(0, 4), torch.zeros(0, dtype=torch.long), 8)
    assert crops.shape == (0, 3, 8, 8)
    assert crop_images(
        images, torch.zeros(0, 4), torch.zeros(0, dtype=torch.long), 8
    ).shape == (0, 3, 8, 8)


def test_large_patches_are_resampled_a_few_at_a_time(monkeypatch, rng):
    from humanscene.data import crops

    images = torch.rand(1, 3, 40, 50, generator=rng)
    boxes = torch.tensor([[0.0, 0, 50, 40], [5, 5, 45, 35], [1, 2, 30, 38]])
    frames = torch.zeros(3, dtype=torch.long)
    whole = resample(images, boxes, frames, 12)
    monkeypatch.setattr(crops, "PATCH_LIMIT", 3 * 40 * 50)  # one crop's band
    calls = []
    chunk = crops._resample_chunk

    def counted(*args):
        calls.append(len(args[1]))
        return chunk(*args)

    monkeypatch.setattr(crops, "_resample_chunk", counted)
    assert torch.allclose(resample(images, boxes, frames, 12), whole, atol=1e-6)
    assert calls == [3, 1, 2, 1, 1]  # halved until each crop stands alone
    rois = torch.cat([frames[:, None].float(), boxes], 1)
    assert torch.allclose(whole, roi_align(images, rois, 12, aligned=True), atol=1e-5)
