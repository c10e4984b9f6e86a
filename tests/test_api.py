"""The public API named in the README stays importable, and the package root
loads nothing heavy until a name is asked for."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).parents[1] / "README.md"


def test_every_import_in_the_readme_works():
    lines = re.findall(r"^from humanscene[\w.]* import .+$", README.read_text(), re.M)
    lines += re.findall(r"`(from humanscene[\w.]* import [^`]+)`", README.read_text())
    assert len(lines) > 15
    for line in lines:
        exec(line, {})  # the README's own import lines


def test_the_root_names_its_exports_lazily():
    import humanscene

    assert humanscene.Reconstructor.__name__ == "Reconstructor"
    assert set(humanscene.__all__) <= set(dir(humanscene))
    try:
        humanscene.NoSuchName  # noqa: B018
    except AttributeError as error:
        assert "NoSuchName" in str(error)
    else:
        raise AssertionError("an unknown name must raise AttributeError")


def test_importing_the_package_loads_no_renderer_or_body_model():
    heavy = ("torch", "moderngl", "anny", "smplx", "igl")
    code = f"import humanscene, sys; print([m for m in {heavy} if m in sys.modules])"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"
