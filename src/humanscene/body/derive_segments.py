"""Derive anny's 7 contact segments from its rest mesh (docs/spec.md §3).

The rest mesh at the average phenotype stands upright facing -y with the root
at the origin:

- ``L_Leg``/``R_Leg`` (foot soles): foot-labelled vertices whose normal points
  down, within 2 cm of the foot's lowest point;
- ``L_Hand``/``R_Hand``: the hand-labelled vertices;
- ``gluteus``: back-facing vertices driven mostly by the pelvis, spine05 or
  upperleg01 bones, between the upper thigh and the lower back;
- ``back``: back-facing vertices driven by spine04..01, between the arms;
- ``thighs``: back-facing vertices driven by upperleg01/02, above the knees and
  below the gluteus.

Each side of each segment keeps its largest connected piece of the mesh.
Regenerate the shipped file with ``python -m humanscene.body.derive_segments``.
"""

from __future__ import annotations

import json
from pathlib import Path

import anny
import numpy as np
import torch
import trimesh
from anny.face_segmentation import get_face_segmentation_mask
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from humanscene.body.anny_data import anny_model
from humanscene.body.segments import SEGMENTS_FILE
from humanscene.constants import CONTACT_SEGMENTS
from humanscene.files import write_atomic


def _largest_component(selected: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The largest edge-connected piece of a vertex selection (bool mask)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = edges[selected[edges].all(axis=1)]
    n = len(selected)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), (n, n))
    _, component = connected_components(graph, directed=False)
    sizes = np.bincount(component[selected], minlength=component.max() + 1)
    return selected & (component == sizes.argmax())


def derive_anny_segments(anny_model) -> dict[str, np.ndarray]:
    """Derive the contact segments from an ``anny.Anny`` model (see module doc).

    Returns:
        Segment name -> sorted vertex indices.
    """
    with torch.no_grad():
        vertices = anny_model(None, None)["vertices"][0].double().cpu().numpy()
    faces = anny_model.faces.cpu().numpy()
    normals = trimesh.Trimesh(vertices, faces, process=False).vertex_normals
    labels = np.array(anny_model.bone_labels)
    weights = anny_model.vertex_bone_weights.cpu().numpy()
    bones = anny_model.vertex_bone_indices.cpu().numpy()
    dominant = labels[bones[np.arange(len(vertices)), weights.argmax(axis=1)]]
    x, z = vertices[:, 0], vertices[:, 2]
    facing_back = normals[:, 1] > 0.4  # anny faces -y

    def labelled(label: str) -> np.ndarray:
        face_mask = get_face_segmentation_mask(anny_model, [label]).cpu().numpy()
        mask = np.zeros(len(vertices), dtype=bool)
        mask[np.unique(faces[face_mask])] = True
        return mask

    def driven_by(*names: str) -> np.ndarray:
        return np.isin(dominant, names)

    def head_z(bone: str) -> float:
        with torch.no_grad():
            heads = anny_model(None, None)["bone_poses"][0, :, 2, 3]
        return float(heads[list(labels).index(bone)])

    knee_z = head_z("lowerleg01.L")
    gluteus = (
        facing_back
        & driven_by("pelvis.L", "pelvis.R", "spine05", "upperleg01.L", "upperleg01.R")
        & (z > -0.2)
        & (z < head_z("spine04"))
    )
    thighs = (
        facing_back
        & driven_by("upperleg01.L", "upperleg01.R", "upperleg02.L", "upperleg02.R")
        & (z > knee_z + 0.05)
        & ~gluteus
    )
    back = (
        facing_back
        & driven_by("spine04", "spine03", "spine02", "spine01")
        & (np.abs(x) < 0.15)
    )
    out: dict[str, np.ndarray] = {}
    for side in ("L", "R"):
        foot = labelled(f"foot.{side}")
        sole = foot & (normals[:, 2] < -0.7) & (z < z[foot].min() + 0.02)
        out[f"{side}_Leg"] = _largest_component(sole, faces)
        out[f"{side}_Hand"] = _largest_component(labelled(f"hand.{side}"), faces)
    thigh_sides = [
        _largest_component(thighs & (np.sign(x) == s), faces) for s in (1.0, -1.0)
    ]
    out["gluteus"] = _largest_component(gluteus, faces)
    out["back"] = _largest_component(back, faces)
    out["thighs"] = thigh_sides[0] | thigh_sides[1]
    return {name: np.flatnonzero(out[name]) for name in CONTACT_SEGMENTS}


def write_anny_segments(path: Path | None = None) -> Path:
    """Derive anny's segments and write the package-data JSON."""
    model = anny_model()
    segments = derive_anny_segments(model)
    path = path or Path(__file__).parent / SEGMENTS_FILE.format(model="anny")
    payload = {
        "model": "anny",
        "anny_version": anny.__version__,
        "num_vertices": len(model.template_vertices),
        "derivation": "humanscene.body.segments.derive_anny_segments",
        "segments": {name: idx.tolist() for name, idx in segments.items()},
    }
    write_atomic(path, json.dumps(payload))
    return path


if __name__ == "__main__":
    print(write_anny_segments())
