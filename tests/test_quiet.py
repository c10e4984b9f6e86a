import logging
import subprocess
import sys
import warnings

from humanscene.quiet import quiet_frameworks


def test_framework_chatter_is_kept_from_users():
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        quiet_frameworks()
        warnings.warn(
            "`torch.jit.script` is deprecated. Please switch",
            FutureWarning,
            stacklevel=1,
        )
        warnings.warn("ours stays", UserWarning, stacklevel=1)
    assert [str(w.message) for w in seen] == ["ours stays"]
    tips = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    assert not tips.isEnabledFor(logging.INFO) and tips.isEnabledFor(logging.WARNING)


def test_lightning_imported_after_quieting_stays_quiet():
    code = (
        "from humanscene.quiet import quiet_frameworks; quiet_frameworks(); "
        "import lightning.pytorch as L; "
        "L.Trainer(precision='bf16-mixed', logger=False, enable_checkpointing=False)"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    chatter = run.stdout + run.stderr
    assert "Tip" not in chatter and "GPU available" not in chatter, chatter


def test_native_stderr_is_silenced_inside_and_back_after_from_threads():
    code = (
        "import os, threading\n"
        "from humanscene.quiet import native_stderr_silenced\n"
        "def write():\n"
        "    with native_stderr_silenced():\n"
        "        os.write(2, b'native chatter')\n"
        "threads = [threading.Thread(target=write) for _ in range(4)]\n"
        "[t.start() for t in threads]; [t.join() for t in threads]\n"
        "with native_stderr_silenced():\n"
        "    with native_stderr_silenced():\n"
        "        os.write(2, b'nested chatter')\n"
        "os.write(2, b'ours after')\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert run.stderr == "ours after", run.stderr
