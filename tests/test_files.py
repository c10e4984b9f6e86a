import os

import pytest
import torch

from humanscene.errors import InputError
from humanscene.files import read_torch_file, write_atomic


def test_written_files_appear_whole(tmp_path, monkeypatch):
    path = write_atomic(tmp_path / "a" / "b.txt", "hello")
    assert path.read_text() == "hello" and list(path.parent.iterdir()) == [path]

    def full(*args):
        raise OSError(28, "disk full")

    monkeypatch.setattr("humanscene.files.os.replace", full)
    with pytest.raises(OSError, match="disk full") as error:
        write_atomic(tmp_path / "c.txt", b"data")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # no c.txt, no temp
    assert error.value.filename == str(tmp_path / "c.txt")  # the CLI names it


def test_torch_files_load_without_code_and_name_bad_ones(tmp_path):
    torch.save({"x": torch.ones(2)}, tmp_path / "ok.pt")
    assert torch.equal(read_torch_file(tmp_path / "ok.pt")["x"], torch.ones(2))
    with pytest.raises(InputError, match="missing.pt: no such checkpoint"):
        read_torch_file(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(InputError, match="junk.pt: not a readable weights file"):
        read_torch_file(tmp_path / "junk.pt", "weights file")


class Payload:
    def __reduce__(self):
        return (print, ("this must never run",))


class SystemPayload:  # torch calls its module "blocked", not "unsupported"
    def __reduce__(self):
        return (os.system, ("echo this must never run",))


@pytest.mark.parametrize("payload", [Payload, SystemPayload])
def test_a_pickle_with_code_is_refused_without_torchs_advice(tmp_path, capsys, payload):
    torch.save({"x": payload()}, tmp_path / "evil.pt")
    with pytest.raises(InputError, match="evil.pt: not a checkpoint of plain") as error:
        read_torch_file(tmp_path / "evil.pt")
    assert "weights_only" not in str(error.value)
    assert "never run" not in capsys.readouterr().out


def test_several_files_appear_all_or_none(tmp_path, monkeypatch):
    from humanscene.files import write_all_atomic

    written = write_all_atomic(tmp_path / "out", {"a.json": "{}", "b.png": b"png"})
    assert [p.name for p in written] == ["a.json", "b.png"]
    assert (tmp_path / "out" / "b.png").read_bytes() == b"png"
    real_fdopen = os.fdopen
    calls = []

    def disk_full_on_second(fd, mode):
        calls.append(fd)
        if len(calls) == 2:
            os.close(fd)
            raise OSError(28, "No space left on device")
        return real_fdopen(fd, mode)

    monkeypatch.setattr(os, "fdopen", disk_full_on_second)
    with pytest.raises(OSError, match="No space left"):
        write_all_atomic(tmp_path / "new", {"a.json": "{}", "b.png": b"png"})
    assert list((tmp_path / "new").iterdir()) == []  # neither, and no temporary


def test_an_output_folder_is_checked_before_the_work(tmp_path):
    from humanscene.files import check_writable

    assert check_writable(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert not (tmp_path / "a").exists()  # nothing made
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file, not a folder"):
        check_writable(tmp_path / "file" / "out")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    if not os.access(locked, os.W_OK):  # root may write anywhere
        with pytest.raises(InputError, match="cannot write into"):
            check_writable(locked / "out")
