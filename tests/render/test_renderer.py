import numpy as np
import pytest
import torch
import trimesh

from humanscene import Camera
from humanscene.geometry import project
from humanscene.render import Light, Renderer, RenderMesh, View

K = torch.tensor([[200.0, 0, 96], [0, 200, 64], [0, 0, 1]])
CAMERA = Camera(K, 192, 128)


@pytest.fixture(scope="module")
def renderer():
    return Renderer(192, 128)


def box_mesh(
    center, extents, instance, pattern="plain", color=(0.8, 0.3, 0.2)
) -> RenderMesh:
    mesh = trimesh.creation.box(extents=extents).apply_translation(center)
    return RenderMesh(
        mesh.vertices, mesh.faces, np.array(color), instance, pattern, 5.0
    )


def test_mask_matches_projection_and_depth_is_metric(renderer):
    mesh = box_mesh([0.1, -0.05, 2.0], [0.4, 0.3, 0.2], 0)
    out = renderer.render([mesh], View.from_camera(CAMERA))
    uv = project(torch.tensor(mesh.vertices, dtype=torch.float32), K)
    ys, xs = np.nonzero(out.instance == 0)
    box = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
    expected = torch.cat([uv.min(0).values, uv.max(0).values]).numpy()
    assert np.abs(box - expected).max() <= 1.0
    # the front face is at z = 1.9: the depth at the box's centre pixel
    centre = out.depth[int((ys.min() + ys.max()) / 2), int((xs.min() + xs.max()) / 2)]
    assert centre == pytest.approx(1.9, abs=1e-4)
    assert out.depth[0, 0] == 0.0 and out.instance[0, 0] == -1
    assert out.color.shape == (128, 192, 3) and out.color.dtype == np.uint8


def test_occlusion_ids_and_amodal_masks(renderer):
    front = box_mesh([0.0, 0.0, 2.0], [0.3, 0.3, 0.3], 0)
    back = box_mesh([0.15, 0.0, 3.0], [0.6, 0.6, 0.6], 1)
    out = renderer.render([back, front], View.from_camera(CAMERA), amodal=[0, 1])
    visible_back = out.instance == 1
    assert out.amodal.shape == (2, 128, 192)
    assert (out.amodal[0] == (out.instance == 0)).all()  # nothing covers the front box
    assert (visible_back <= out.amodal[1]).all()
    assert (
        out.amodal[1].sum() > visible_back.sum() + 100
    )  # the front box hides part of it
    alone = renderer.silhouettes([back, front], View.from_camera(CAMERA), [1, 0])
    assert (alone == out.amodal[::-1]).all()


@pytest.mark.parametrize("pattern", ["wood", "stripes", "checks"])
def test_patterns_give_texture(renderer, pattern):
    # a panel slanted 50 degrees, so the stripes' world z varies across it
    tilt = trimesh.transformations.rotation_matrix(np.radians(50), [1, 0, 0])

    def panel(pattern="plain"):
        mesh = box_mesh([0, 0, 0], [1.0, 1.0, 0.002], 0, pattern)
        mesh.vertices = mesh.vertices @ tilt[:3, :3].T + [0, 0, 1.5]
        return [mesh]

    plain = renderer.render(panel(), View.from_camera(CAMERA))
    textured = renderer.render(panel(pattern), View.from_camera(CAMERA))
    inside = plain.instance == 0

    def detail(image):  # mean step between neighbouring pixels on the panel
        image = image.astype(float)
        both = inside[1:, 1:] & inside[:-1, 1:] & inside[1:, :-1]
        down = np.abs(image[1:, 1:] - image[:-1, 1:])[both]
        across = np.abs(image[1:, 1:] - image[1:, :-1])[both]
        return down.mean() + across.mean()

    assert detail(textured.color) > 3 * detail(plain.color) + 0.5


def test_light_colour_tints_and_brightens(renderer):
    grey = [box_mesh([0, 0, 1.5], [1.0, 1.0, 0.1], 0, color=(0.5, 0.5, 0.5))]
    view = View.from_camera(CAMERA)
    white = renderer.render(grey, view, Light(ambient=0.5))
    warm = renderer.render(
        grey, view, Light(ambient=0.5, color=np.array([1.3, 1.1, 0.9]))
    )
    inside = white.instance == 0
    w = white.color[inside].astype(float).mean(0)
    t = warm.color[inside].astype(float).mean(0)
    assert abs(w[0] - w[2]) < 2
    assert t[0] == pytest.approx(1.3 * w[0], rel=0.03)
    assert t[2] == pytest.approx(0.9 * w[2], rel=0.03)


def test_orthographic_top_view(renderer):
    mesh = box_mesh([0.5, 0.0, 0.5], [0.2, 0.2, 1.0], 0)
    view = View.orthographic_view(
        np.zeros(3), [0, 0, -1], [1, 0, 0], (3.0, 2.0), 192, 128
    )
    out = renderer.render([mesh], view)
    ys, xs = np.nonzero(out.instance == 0)
    # 0.5 m right of the centre at 64 px per metre; square footprint of 0.2 m
    assert xs.mean() == pytest.approx(96 + 0.5 * 64, abs=1.0)
    assert ys.mean() == pytest.approx(64, abs=1.0)
    assert xs.max() - xs.min() + 1 == pytest.approx(0.2 * 64, abs=1.5)


def test_view_size_must_match(renderer):
    with pytest.raises(ValueError, match="renderer 192x128"):
        renderer.render([], View.from_camera(Camera(K, 100, 100)))


def test_a_thread_keeps_renderers_of_its_last_sizes_and_draws_in_its_own_context():
    """``shared_renderer`` gives the same renderer for a size, releases the
    oldest beyond ``RENDERERS_KEPT`` sizes, and a second thread draws the
    same picture in a context of its own."""
    import threading

    from humanscene.render import release_gl_context, shared_renderer
    from humanscene.render.renderer import RENDERERS_KEPT, gl_context

    first = shared_renderer(192, 128)
    assert shared_renderer(192, 128) is first
    for k in range(RENDERERS_KEPT):
        shared_renderer(32 + k, 32)
    assert shared_renderer(192, 128) is not first  # released, made again
    mesh = box_mesh([0.1, -0.05, 2.0], [0.4, 0.3, 0.2], 0)
    here = shared_renderer(192, 128).render([mesh], View.from_camera(CAMERA))
    there = {}

    def draw():
        there["context"] = gl_context()
        out = shared_renderer(192, 128).render([mesh], View.from_camera(CAMERA))
        there["color"] = out.color
        release_gl_context()

    thread = threading.Thread(target=draw)
    thread.start()
    thread.join()
    assert there["context"] is not gl_context()
    assert np.array_equal(there["color"], here.color)


def test_no_egl_is_one_clear_error(monkeypatch):
    """Without a headless OpenGL context the command line gets an InputError
    naming the packages (it prints no traceback for those)."""
    import threading

    import moderngl

    from humanscene.errors import InputError
    from humanscene.render import renderer

    def no_egl(*args, **kwargs):
        raise Exception("eglGetDisplay failed")

    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    raised = []

    def draw():  # a thread of its own: no context made there yet
        try:
            renderer.gl_context()
        except InputError as error:
            raised.append(str(error))

    thread = threading.Thread(target=draw)
    thread.start()
    thread.join()
    assert raised and "libegl1" in raised[0] and "eglGetDisplay failed" in raised[0]
