"""The public API named in the README stays importable."""


def test_public_api_imports():
    from humanscene import Box3D, Camera, Human, Scene, SceneObject  # noqa: F401
    from humanscene.body import load_body_model  # noqa: F401
    from humanscene.geometry import iou_2d, iou_3d, iou_bev, segment_box  # noqa: F401
    from humanscene.metrics import (  # noqa: F401
        contact,
        mpjpe,
        non_collision,
        pa_mpjpe,
        pa_v2v,
        v2v,
    )


def test_importing_the_package_loads_no_renderer_or_body_model():
    import subprocess
    import sys

    heavy = ("moderngl", "anny", "smplx", "igl")
    code = f"import humanscene, sys; print([m for m in {heavy} if m in sys.modules])"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"
