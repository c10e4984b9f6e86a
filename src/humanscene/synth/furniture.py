"""Furniture placed in a room: a :class:`~humanscene.furniture.Furniture` piece
standing on the floor at a position and a yaw."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from humanscene.furniture import Furniture
from humanscene.geometry.boxes import Box3D
from humanscene.geometry.rotations import rotation_z


@dataclass
class Placed:
    """A piece of furniture placed in the world: box centre (x, y) on the floor, yaw."""

    furniture: Furniture
    x: float
    y: float
    yaw: float

    @property
    def transform(self) -> np.ndarray:
        """(4, 4) object frame to world."""
        out = np.eye(4)
        out[:3, :3] = rotation_z(torch.tensor(self.yaw, dtype=torch.float64)).numpy()
        out[:3, 3] = [self.x, self.y, self.furniture.size[2] / 2]
        return out

    def box(self) -> Box3D:
        """The world box (unbatched, float32)."""
        t = torch.from_numpy(self.transform).float()
        return Box3D(t[:3, 3], torch.from_numpy(self.furniture.size).float(), t[:3, :3])

    def part_boxes(self) -> Box3D:
        """The parts as world boxes, batch shape (P,), float64."""
        t = torch.from_numpy(self.transform)
        centers = torch.from_numpy(np.stack([p.center for p in self.furniture.parts]))
        sizes = torch.from_numpy(np.stack([p.size for p in self.furniture.parts]))
        rotation = t[:3, :3].expand(len(centers), 3, 3)
        return Box3D(centers @ t[:3, :3].T + t[:3, 3], sizes, rotation)

    def mesh(self) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """World-frame mesh: vertices, faces, part index per face."""
        vertices, faces, owner = self.furniture.mesh()
        t = self.transform
        return vertices @ t[:3, :3].T + t[:3, 3], faces, owner

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Object-frame points (..., 3) to the world."""
        t = self.transform
        return np.asarray(points, float) @ t[:3, :3].T + t[:3, 3]

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) to the object frame."""
        t = self.transform
        return (np.asarray(points, float) - t[:3, 3]) @ t[:3, :3]

    def turn_to_world(self, vectors: np.ndarray) -> np.ndarray:
        """Object-frame directions or displacements (..., 3) to the world."""
        return np.asarray(vectors, float) @ self.transform[:3, :3].T

    def footprint(self, margin: float = 0.0) -> np.ndarray:
        """(4, 2) world corners of the floor footprint, grown by ``margin``."""
        half = self.furniture.size[:2] / 2 + margin
        corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return corners @ np.array([[c, s], [-s, c]]) + [self.x, self.y]
