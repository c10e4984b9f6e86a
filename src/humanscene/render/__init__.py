"""Headless rendering (moderngl, EGL). Import it only where images are drawn."""

from humanscene.render.renderer import (
    PATTERNS,
    Light,
    Renderer,
    RenderMesh,
    RenderOutput,
    View,
    gl_context,
    release_gl_context,
    shared_renderer,
)
from humanscene.render.views import (
    comparison_row,
    object_mesh,
    overlay,
    scene_meshes,
    top_side_views,
)

__all__ = [
    "PATTERNS",
    "Light",
    "RenderMesh",
    "RenderOutput",
    "Renderer",
    "View",
    "comparison_row",
    "gl_context",
    "object_mesh",
    "overlay",
    "release_gl_context",
    "scene_meshes",
    "shared_renderer",
    "top_side_views",
]
