"""Calibration frames for int8 quantization: a few synthetic rooms, made in
memory from their own seed (no training, test or demo room is made with it),
each frame with its true detections and camera."""

from __future__ import annotations

import numpy as np
import torch

from humanscene.data.detections import Detections
from humanscene.render import Renderer
from humanscene.scene import Camera
from humanscene.synth.generate import SynthConfig, generate_room

CALIBRATION_SEED = 20261215
CALIBRATION_ROOMS = 4
CALIBRATION_FRAMES_PER_ROOM = 6


def calibration_frames(
    body,
    rooms: int = CALIBRATION_ROOMS,
    frames_per_room: int = CALIBRATION_FRAMES_PER_ROOM,
) -> list[tuple[np.ndarray, Detections, Camera]]:
    """(image, detections, camera) of ``rooms`` x ``frames_per_room``
    synthetic frames posed with ``body``: the objects' amodal and the
    people's visible masks with their boxes, as the evaluation gives them."""
    config = SynthConfig(
        rooms=rooms, frames_per_room=frames_per_room, seed=CALIBRATION_SEED,
        keypoints=False,
    )  # fmt: skip
    renderer = Renderer(config.width, config.height)
    out = []
    for index in range(rooms):
        _, frames, _ = generate_room(config, index, body, renderer)
        for frame in frames:
            truth = frame.scene
            detections = Detections.from_scene(
                truth, torch.from_numpy(frame.amodal), torch.from_numpy(frame.visible)
            )
            out.append((frame.color, detections, truth.camera))
    return out
