import pytest
import torch

from humanscene.errors import InputError
from humanscene.files import read_torch_file, write_atomic


def test_written_files_appear_whole(tmp_path, monkeypatch):
    path = write_atomic(tmp_path / "a" / "b.txt", "hello")
    assert path.read_text() == "hello" and list(path.parent.iterdir()) == [path]

    def full(*args):
        raise OSError("disk full")

    monkeypatch.setattr("humanscene.files.os.replace", full)
    with pytest.raises(OSError, match="disk full"):
        write_atomic(tmp_path / "c.txt", b"data")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # no c.txt, no temp


def test_torch_files_load_without_code_and_name_bad_ones(tmp_path):
    torch.save({"x": torch.ones(2)}, tmp_path / "ok.pt")
    assert torch.equal(read_torch_file(tmp_path / "ok.pt")["x"], torch.ones(2))
    with pytest.raises(InputError, match="missing.pt: no such checkpoint"):
        read_torch_file(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(InputError, match="junk.pt: not a readable weights file"):
        read_torch_file(tmp_path / "junk.pt", "weights file")
