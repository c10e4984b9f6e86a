"""Photometric training augmentation: renders made to vary as photos do.

Per image, at random: exposure (x0.6-1.5), contrast (x0.7-1.3), saturation
(x0.5-1.4), white balance (each channel x0.9-1.1), sensor noise (sigma up to
0.03), a little blur (a third of images, sigma 0.3-1.2 px) and JPEG
compression (half of them, quality 30-90). Geometry is untouched, so boxes,
keypoints and masks stay valid.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchvision.io import decode_jpeg, encode_jpeg
from torchvision.transforms.v2.functional import gaussian_blur


def _uniform(low: float, high: float, count: int, generator) -> Tensor:
    return low + (high - low) * torch.rand(count, generator=generator)


def photometric(images: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """Images (B, 3, H, W) in [0, 1], each changed at random (see the module)."""
    batch, device = len(images), images.device
    x = images.float().cpu()

    def per_image(low, high):
        return _uniform(low, high, batch, generator)[:, None, None, None]

    x = x * per_image(0.6, 1.5)
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = (x - mean) * per_image(0.7, 1.3) + mean
    grey = x.mean(dim=1, keepdim=True)
    x = (x - grey) * per_image(0.5, 1.4) + grey
    x = x * _uniform(0.9, 1.1, batch * 3, generator).view(batch, 3, 1, 1)
    x = x + per_image(0.0, 0.03) * torch.randn(x.shape, generator=generator)
    x = x.clamp(0, 1)
    blur = torch.rand(batch, generator=generator) < 1 / 3
    sigmas = _uniform(0.3, 1.2, batch, generator)
    jpeg = torch.rand(batch, generator=generator) < 0.5
    qualities = torch.randint(30, 91, (batch,), generator=generator)
    out = []
    for k in range(batch):
        image = x[k]
        if blur[k]:
            sigma = float(sigmas[k])
            image = gaussian_blur(image, [5, 5], [sigma, sigma])
        if jpeg[k]:
            pixels = (image * 255).round().to(torch.uint8)
            encoded = encode_jpeg(pixels, quality=int(qualities[k]))
            image = decode_jpeg(encoded).float() / 255
        out.append(image)
    return torch.stack(out).to(device=device, dtype=images.dtype)
