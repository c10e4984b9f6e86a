"""Headless rasterisation with moderngl on a standalone EGL context.

One pass gives colour (flat-shaded with a directional light and per-mesh
procedural patterns, so a CNN has texture to see), metric depth along the view
axis and per-pixel instance ids; amodal masks come from drawing each instance
alone.

View frame: x right, y down, z forward (OpenCV); pixel (row r, column c) covers
``[c, c+1) x [r, r+1)`` in image coordinates, so a projected point ``(u, v)``
lands in pixel ``(floor(v), floor(u))``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import moderngl
import numpy as np

from humanscene.errors import InputError

# Surface patterns the fragment shader draws (RenderMesh.pattern).
PATTERNS = {"plain": 0, "wood": 1, "fabric": 2, "tiles": 3, "plaster": 4,
            "stripes": 5, "checks": 6}  # fmt: skip

_VERTEX_SHADER = """
#version 330
uniform mat4 view_from_world;
uniform mat4 projection;
in vec3 in_position;
in vec3 in_color;
out vec3 v_view;
out vec3 v_world;
out vec3 v_color;
void main() {
    vec4 p = view_from_world * vec4(in_position, 1.0);
    v_view = p.xyz;
    v_world = in_position;
    v_color = in_color;
    gl_Position = projection * p;
}
"""

# Silhouettes: positions alone, indexed; each instance into one channel of
# the colour attachment (four at a time, kept by MAX blending)
_SILHOUETTE_VERTEX_SHADER = """
#version 330
uniform mat4 view_from_world;
uniform mat4 projection;
in vec3 in_position;
void main() {
    vec4 p = view_from_world * vec4(in_position, 1.0);
    gl_Position = projection * p;
}
"""

_SILHOUETTE_FRAGMENT_SHADER = """
#version 330
uniform vec4 channel;
layout(location = 0) out vec4 out_color;
void main() {
    out_color = channel;
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform int instance;
uniform int pattern;
uniform float pattern_scale;
uniform vec3 light_view;
uniform vec3 light_color;
uniform float ambient;
uniform bool orthographic;
in vec3 v_view;
in vec3 v_world;
in vec3 v_color;
layout(location = 0) out vec4 out_color;
layout(location = 1) out int out_instance;
layout(location = 2) out float out_depth;

float hash(vec3 p) {
    p = fract(p * 0.3183099 + 0.1);
    p *= 17.0;
    return fract(p.x * p.y * p.z * (p.x + p.y + p.z));
}

float noise(vec3 x) {
    vec3 i = floor(x);
    vec3 f = fract(x);
    f = f * f * (3.0 - 2.0 * f);
    return mix(
        mix(mix(hash(i), hash(i + vec3(1, 0, 0)), f.x),
            mix(hash(i + vec3(0, 1, 0)), hash(i + vec3(1, 1, 0)), f.x), f.y),
        mix(mix(hash(i + vec3(0, 0, 1)), hash(i + vec3(1, 0, 1)), f.x),
            mix(hash(i + vec3(0, 1, 1)), hash(i + vec3(1, 1, 1)), f.x), f.y),
        f.z);
}

float surface(vec3 p) {
    vec3 q = p * pattern_scale;
    if (pattern == 1) {  // wood: grain along x, a tint per plank
        float wave = noise(q * vec3(1.0, 4.0, 4.0));
        float grain = 0.9 + 0.1 * sin(6.2832 * (q.x * 3.0 + 0.7 * wave));
        return grain * (0.92 + 0.08 * hash(vec3(0.0, floor(q.y), floor(q.z))));
    }
    if (pattern == 2) {  // fabric: fine grain
        return 0.85 + 0.15 * noise(q * 8.0);
    }
    if (pattern == 3) {  // tiles: grout lines and a per-tile tint
        vec2 g = fract(q.xy);
        float grout = step(0.04, g.x) * step(0.04, g.y);
        return (0.6 + 0.4 * grout) * (0.9 + 0.1 * hash(floor(q)));
    }
    if (pattern == 4) {  // plaster: soft blotches
        return 0.9 + 0.1 * noise(q * 1.5);
    }
    if (pattern == 5) {  // stripes: bands around the body (along z) on a weave
        float band = step(0.5, fract(q.z + 0.05 * noise(q * 3.0)));
        return (0.6 + 0.4 * band) * (0.9 + 0.1 * noise(q * 8.0));
    }
    if (pattern == 6) {  // checks: two crossing sets of bands
        float a = step(0.5, fract(q.z));
        float b = step(0.5, fract(q.x + q.y));
        return (0.55 + 0.2 * a + 0.25 * b) * (0.9 + 0.1 * noise(q * 8.0));
    }
    return 1.0;
}

void main() {
    vec3 n = normalize(cross(dFdx(v_view), dFdy(v_view)));
    vec3 to_viewer = orthographic ? vec3(0.0, 0.0, -1.0) : normalize(-v_view);
    if (dot(n, to_viewer) < 0.0) n = -n;
    float diffuse = max(dot(n, -light_view), 0.0);
    float head = max(dot(n, to_viewer), 0.0);
    float shade = ambient + (1.0 - ambient) * (0.75 * diffuse + 0.25 * head);
    out_color = vec4(min(v_color * surface(v_world) * shade * light_color, 1.0), 1.0);
    out_instance = instance + 1;
    out_depth = v_view.z;
}
"""

_CONTEXTS = threading.local()


def gl_context():
    """The calling thread's headless moderngl context (EGL), made on its
    first use there (a context is current in one thread: a thread that
    exports beside the reconstruction draws in its own)."""
    context = getattr(_CONTEXTS, "context", None)
    if context is None:
        try:
            context = moderngl.create_standalone_context(backend="egl")
        except Exception as error:  # the command line prints it, no traceback
            raise InputError(
                "cannot create a headless OpenGL context (EGL); rendering needs "
                "Mesa's EGL (apt-get install libegl1 libegl-mesa0) or a GPU "
                f"driver: {error}"
            ) from error
        _CONTEXTS.context = context
    return context


RENDERERS_KEPT = 4  # sizes a thread keeps a renderer of


def shared_renderer(width: int, height: int) -> Renderer:
    """The calling thread's renderer of this size, made on first need; the
    thread keeps those of its last ``RENDERERS_KEPT`` sizes (an older one
    is released): every export of a video's frames draws with the same."""
    kept = getattr(_CONTEXTS, "renderers", None)
    if kept is None:
        kept = _CONTEXTS.renderers = {}
    renderer = kept.pop((width, height), None) or Renderer(width, height)
    kept[(width, height)] = renderer  # the most recent last
    while len(kept) > RENDERERS_KEPT:
        kept.pop(next(iter(kept))).release()
    return renderer


def release_gl_context() -> None:
    """Release the calling thread's context, if it made one (a thread that
    ends releases its own)."""
    context = getattr(_CONTEXTS, "context", None)
    if context is not None:
        _CONTEXTS.context, _CONTEXTS.renderers = None, {}
        context.release()


@dataclass
class RenderMesh:
    """A triangle mesh to draw.

    Attributes:
        vertices: (V, 3) world coordinates.
        faces: (F, 3) vertex indices.
        color: RGB in [0, 1]: (3,) for the whole mesh, (F, 3) per face or
            (V, 3) per vertex.
        instance: instance id (>= 0) for the id buffer and amodal masks; -1
            for background geometry (room, floor).
        pattern: a key of ``PATTERNS``.
        pattern_scale: pattern frequency, repeats per metre.
    """

    vertices: np.ndarray
    faces: np.ndarray
    color: np.ndarray = field(default_factory=lambda: np.full(3, 0.7))
    instance: int = -1
    pattern: str = "plain"
    pattern_scale: float = 1.0

    def corner_colors(self) -> np.ndarray:
        """(F, 3, 3) colour at each face corner."""
        color = np.asarray(self.color, dtype=np.float32)
        faces = np.asarray(self.faces)
        if color.shape == (3,):
            return np.broadcast_to(color, (len(faces), 3, 3))
        if color.shape == (len(faces), 3):
            return np.repeat(color[:, None], 3, axis=1)
        if color.shape == (len(self.vertices), 3):
            return color[faces]
        raise ValueError(f"color must be (3,), (F, 3) or (V, 3); got {color.shape}")


@dataclass
class View:
    """Where the image is seen from.

    Attributes:
        view_from_world: (4, 4) world to view frame (x right, y down, z forward).
        projection: (4, 4) view frame to OpenGL clip space, with NDC y = -1 at
            image row 0.
        width, height: image size in pixels.
        orthographic: whether ``projection`` is orthographic.
    """

    view_from_world: np.ndarray
    projection: np.ndarray
    width: int
    height: int
    orthographic: bool = False

    @classmethod
    def from_camera(cls, camera, near: float = 0.05, far: float = 100.0) -> View:
        """The perspective view of a :class:`humanscene.Camera` (intrinsics K)."""
        k = camera.K.double().numpy()
        w, h = camera.width, camera.height
        projection = np.array(
            [
                [2 * k[0, 0] / w, 2 * k[0, 1] / w, 2 * k[0, 2] / w - 1, 0],
                [0, 2 * k[1, 1] / h, 2 * k[1, 2] / h - 1, 0],
                [0, 0, (far + near) / (far - near), -2 * far * near / (far - near)],
                [0, 0, 1, 0],
            ]
        )
        view = np.linalg.inv(camera.world_from_camera.double().numpy())
        return cls(view, projection, w, h)

    @classmethod
    def orthographic_view(
        cls,
        center: np.ndarray,
        forward: np.ndarray,
        right: np.ndarray,
        extent: tuple[float, float],
        width: int,
        height: int,
        depth: float = 50.0,
    ) -> View:
        """An orthographic view looking along ``forward`` at ``center``.

        Args:
            center: (3,) world point at the image centre.
            forward, right: view directions (world); down = forward x right.
            extent: (width, height) of the viewed rectangle in metres.
            depth: the view spans ``depth`` metres before and after ``center``.
        """
        forward = np.asarray(forward, float) / np.linalg.norm(forward)
        right = np.asarray(right, float) / np.linalg.norm(right)
        down = np.cross(forward, right)
        rotation = np.stack([right, down, forward])
        view = np.eye(4)
        view[:3, :3] = rotation
        view[:3, 3] = -rotation @ (np.asarray(center, float) - depth * forward)
        near, far = 0.0, 2 * depth
        projection = np.diag([2 / extent[0], 2 / extent[1], 2 / (far - near), 1.0])
        projection[2, 3] = -(far + near) / (far - near)
        return cls(view, projection, width, height, orthographic=True)


@dataclass
class Light:
    """A directional light (world direction it shines along), ambient share and
    colour (RGB gain; above 1 brightens)."""

    direction: np.ndarray = field(default_factory=lambda: np.array([0.3, 0.5, -1.0]))
    ambient: float = 0.35
    color: np.ndarray = field(default_factory=lambda: np.ones(3))


@dataclass
class RenderOutput:
    """What one render returns.

    Attributes:
        color: (H, W, 3) uint8.
        depth: (H, W) float32 view-axis depth in metres, 0 where nothing is drawn.
        instance: (H, W) int32 instance id of the visible surface, -1 for none.
        amodal: (K, H, W) bool, each asked-for instance drawn alone, in the
            order asked for; None when not asked for.
    """

    color: np.ndarray
    depth: np.ndarray
    instance: np.ndarray
    amodal: np.ndarray | None = None


class Renderer:
    """Draws meshes at a fixed image size. Reuse one per size; it is not thread-safe.

    Args:
        width, height: image size in pixels.
    """

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.ctx = gl_context()
        self.program = self.ctx.program(
            vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER
        )
        self.silhouette_program = self.ctx.program(
            vertex_shader=_SILHOUETTE_VERTEX_SHADER,
            fragment_shader=_SILHOUETTE_FRAGMENT_SHADER,
        )
        size = (width, height)
        self._buffers = [
            self.ctx.renderbuffer(size, 4),
            self.ctx.renderbuffer(size, 1, dtype="i4"),
            self.ctx.renderbuffer(size, 1, dtype="f4"),
            self.ctx.depth_renderbuffer(size),
        ]
        self.fbo = self.ctx.framebuffer(
            color_attachments=self._buffers[:3], depth_attachment=self._buffers[3]
        )
        self._depth_test = moderngl.DEPTH_TEST

    def release(self) -> None:
        """Free its framebuffer and programs in the context (moderngl frees
        nothing by itself: a renderer made per frame held 6 MB each until
        the context went)."""
        for item in (self.fbo, *self._buffers, self.program, self.silhouette_program):
            item.release()

    def render(
        self,
        meshes: Sequence[RenderMesh],
        view: View,
        light: Light | None = None,
        amodal: Sequence[int] | Callable[[np.ndarray], Sequence[int]] | None = None,
    ) -> RenderOutput:
        """Draw ``meshes`` seen from ``view``.

        Args:
            meshes: what to draw.
            view: a View of this renderer's size.
            light: the light; a default one if None.
            amodal: instance ids to also draw alone (``RenderOutput.amodal``),
                or a function of the instance map (H, W) that picks them.
        """
        self._check_view(view)
        uploaded = [self._upload(mesh) for mesh in meshes]
        try:
            self._set_view(view, light or Light())
            self._bind()
            self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            for mesh, vao in zip(meshes, uploaded, strict=True):
                self._draw(mesh, vao)
            color = self._read(0, 3, "f1", np.uint8)
            instance = self._read(1, 1, "i4", np.int32) - 1
            depth = self._read(2, 1, "f4", np.float32)
        finally:
            for vao in uploaded:
                vao.release()
        masks = None
        if amodal is not None:
            ids = list(amodal(instance) if callable(amodal) else amodal)
            masks = self.silhouettes(meshes, view, ids)
        return RenderOutput(color, depth, instance, masks)

    def silhouettes(
        self, meshes: Sequence[RenderMesh], view: View, ids: Sequence[int]
    ) -> np.ndarray:
        """(K, H, W) bool: the pixels of each instance in ``ids`` drawn alone
        (``render``'s amodal masks). Positions only, indexed, without depth
        testing: each instance into a channel of its own, four a pass, one
        read for the four (its coverage is what it covers drawn alone)."""
        self._check_view(view)
        _write_matrices(self.silhouette_program, view)
        ids = list(ids)
        masks = np.zeros((len(ids), self.height, self.width), dtype=bool)
        self.fbo.use()
        self.ctx.disable(self._depth_test)
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE
        self.ctx.blend_equation = moderngl.MAX
        try:
            for first in range(0, len(ids), 4):
                group = ids[first : first + 4]
                self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
                for channel, k in enumerate(group):
                    one_hot = tuple(float(c == channel) for c in range(4))
                    self.silhouette_program["channel"].value = one_hot
                    for mesh in meshes:
                        if mesh.instance == k and len(mesh.faces):
                            self._draw_positions(mesh)
                colors = self._read(0, 4, "f1", np.uint8)
                masks[first : first + len(group)] = np.moveaxis(
                    colors[..., : len(group)] > 0, -1, 0
                )
        finally:
            self.ctx.disable(moderngl.BLEND)
            self.ctx.blend_equation = moderngl.FUNC_ADD
        return masks

    def _draw_positions(self, mesh: RenderMesh) -> None:
        vertices = self.ctx.buffer(np.asarray(mesh.vertices, np.float32).tobytes())
        faces = self.ctx.buffer(np.asarray(mesh.faces, np.int32).tobytes())
        vao = self.ctx.vertex_array(
            self.silhouette_program, [(vertices, "3f", "in_position")],
            index_buffer=faces, index_element_size=4,
        )  # fmt: skip
        try:
            vao.render()
        finally:
            vao.release()
            vertices.release()
            faces.release()

    def _check_view(self, view: View) -> None:
        if (view.width, view.height) != (self.width, self.height):
            raise ValueError(
                f"view is {view.width}x{view.height}, "
                f"renderer {self.width}x{self.height}"
            )

    def _bind(self) -> None:
        """The framebuffer bound, with depth testing."""
        self.fbo.use()
        self.ctx.enable(self._depth_test)

    def _upload(self, mesh: RenderMesh):
        faces = np.asarray(mesh.faces, dtype=np.int64)
        corners = np.asarray(mesh.vertices, dtype=np.float32)[faces].reshape(-1, 3)
        colors = mesh.corner_colors().reshape(-1, 3).astype(np.float32)
        data = np.hstack([corners, colors]).astype(np.float32)
        buffer = self.ctx.buffer(data.tobytes())
        vao = self.ctx.vertex_array(
            self.program, [(buffer, "3f 3f", "in_position", "in_color")]
        )
        return _Uploaded(vao, buffer)

    def _set_view(self, view: View, light: Light) -> None:
        _write_matrices(self.program, view)
        direction = np.asarray(view.view_from_world)[:3, :3] @ np.asarray(
            light.direction, float
        )
        self.program["light_view"].value = tuple(direction / np.linalg.norm(direction))
        self.program["ambient"].value = float(light.ambient)
        self.program["light_color"].value = tuple(
            float(c) for c in np.asarray(light.color, float)
        )
        self.program["orthographic"].value = bool(view.orthographic)

    def _draw(self, mesh: RenderMesh, vao) -> None:
        if mesh.pattern not in PATTERNS:
            raise ValueError(
                f"unknown pattern {mesh.pattern!r}; one of {list(PATTERNS)}"
            )
        self.program["instance"].value = int(mesh.instance)
        self.program["pattern"].value = PATTERNS[mesh.pattern]
        self.program["pattern_scale"].value = float(mesh.pattern_scale)
        vao.vao.render()

    def _read(self, attachment: int, components: int, dtype: str, np_dtype):
        raw = self.fbo.read(attachment=attachment, components=components, dtype=dtype)
        image = np.frombuffer(raw, dtype=np_dtype).reshape(
            self.height, self.width, components
        )
        return (image[..., 0] if components == 1 else image).copy()


def _write_matrices(program, view: View) -> None:
    """A program's ``view_from_world`` and ``projection`` uniforms from ``view``."""
    for name in ("view_from_world", "projection"):
        matrix = np.asarray(getattr(view, name), dtype=np.float32)
        program[name].write(matrix.T.copy().tobytes())


@dataclass
class _Uploaded:
    vao: object
    buffer: object

    def release(self) -> None:
        self.vao.release()
        self.buffer.release()
