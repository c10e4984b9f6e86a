"""Geometry: rotations, frames and projection, boxes, overlap, signed distances."""

from humanscene.geometry.boxes import Box3D, segment_box
from humanscene.geometry.iou import iou_2d, iou_3d, iou_bev
from humanscene.geometry.procrustes import Similarity, similarity_procrustes
from humanscene.geometry.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_rot6d,
    rot6d_to_matrix,
    rotation_error,
    rotation_x,
    rotation_y,
    rotation_z,
    yaw_of,
)
from humanscene.geometry.sdf import (
    box_distance_below,
    box_signed_distance,
    mesh_distance_below,
    mesh_signed_distance,
    raised_box_signed_distance,
)
from humanscene.geometry.transforms import (
    camera_to_world,
    invert_rigid,
    project,
    project_world,
    projected_box,
    projection_matrix,
    ray_directions,
    transform_points,
    unproject,
    world_to_camera,
)

__all__ = [
    "Box3D",
    "Similarity",
    "axis_angle_to_matrix",
    "box_distance_below",
    "box_signed_distance",
    "camera_to_world",
    "invert_rigid",
    "iou_2d",
    "iou_3d",
    "iou_bev",
    "matrix_to_axis_angle",
    "matrix_to_rot6d",
    "mesh_distance_below",
    "mesh_signed_distance",
    "project",
    "project_world",
    "projected_box",
    "projection_matrix",
    "raised_box_signed_distance",
    "ray_directions",
    "rot6d_to_matrix",
    "rotation_error",
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "segment_box",
    "similarity_procrustes",
    "transform_points",
    "unproject",
    "world_to_camera",
    "yaw_of",
]
