"""Bad inputs and faults against the ``humanscene`` command, one launch each:
prints a Markdown table of what each gives (exit status and the last line it
printed to stderr). Needs a few minutes; the full-disk and read-only cases
mount small tmpfs folders and run only as root.

    python benchmarks/faults.py [--work DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

EXE = str(Path(sys.executable).with_name("humanscene"))


def run(
    *args: str,
    interrupt: int | None = None,
    after: float = 0.0,
    env: dict | None = None,
) -> tuple[int, str]:
    """Exit status and the last line of ``humanscene ARGS`` (stderr's; stdout's
    on success); with
    ``interrupt``, that signal is sent ``after`` seconds in; ``env`` adds to
    the environment."""
    process = subprocess.Popen(
        [EXE, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_default_sigint, env={**os.environ, **(env or {})},
    )  # fmt: skip
    if interrupt is not None:
        time.sleep(after)
        process.send_signal(interrupt)
    out, err = process.communicate(timeout=900)
    lines = [
        line for line in err.splitlines()
        if line.strip() and "GetPrototype" not in line and not line.startswith(
            ("W0000", "I0000", "INFO:", "WARNING: All log"))
    ]  # fmt: skip
    printed = [line for line in out.splitlines() if line.strip()]
    if process.returncode == 0 or not lines:
        return process.returncode, (printed or [""])[-1]
    if printed:  # e.g. validate's verdicts on the good files after a bad one
        return process.returncode, f"{lines[-1]} (then: {printed[-1]})"
    return process.returncode, lines[-1]


def _default_sigint() -> None:
    """Ctrl-C's default in the child, also when this script runs in the
    background (where the shell ignores SIGINT and children inherit that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def mount_tmpfs(path: Path, options: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
        capture_output=True,
    )
    return done.returncode == 0


def frame_inputs(ds: Path, out: Path) -> Path:
    """A test frame's image, true detections and camera, as a user gives them."""
    split = json.loads((ds / "splits.json").read_text())
    frame = sorted((ds / split["test"][0]).glob("frame_*"))[0]
    scene = json.loads((frame / "scene.json").read_text())
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy(frame / "rgb.png", out / "image.png")
    detections = {
        "objects": [
            {"category": o["category"], "box": o["box2d"]} for o in scene["objects"]
        ],
        "people": [{"box": h["box2d"]} for h in scene["humans"]],
    }
    (out / "detections.json").write_text(json.dumps(detections))
    (out / "camera.json").write_text(json.dumps(scene["camera"]))
    return out


def edited(path: Path, name: str, edit) -> str:
    """A copy of the JSON file ``path`` changed by ``edit``, beside it."""
    data = json.loads(path.read_text())
    edit(data)
    target = path.with_name(name)
    target.write_text(json.dumps(data))
    return str(target)


def cases(work: Path):  # noqa: PLR0915 - one table of cases
    """(what, argv or callable) pairs; set-up happens as they are listed."""
    ds = work / "ds"
    if not (ds / "splits.json").exists():
        run("synth", "--out", str(ds), "--rooms", "3", "--frames-per-room", "2")
    given = frame_inputs(ds, work / "in")
    image, dets, cam = (str(given / n) for n in ("image.png", "detections.json",
                                                  "camera.json"))  # fmt: skip
    out = str(work / "out")
    rec = ["reconstruct", image, "--detections", dets, "--camera", cam, "--out"]

    yield "reconstruct: the good input", [*rec, out + "0"]
    yield "image missing", [*rec[:1], str(work / "nope.png"), *rec[2:], out]
    (work / "text.png").write_text("not an image")
    yield "image not an image", [*rec[:1], str(work / "text.png"), *rec[2:], out]
    (work / "cut.png").write_bytes(Path(image).read_bytes()[:2000])
    yield "image truncated", [*rec[:1], str(work / "cut.png"), *rec[2:], out]
    deep = np.asarray(Image.open(image).convert("L"), dtype=np.uint16) * 257
    Image.fromarray(deep).save(work / "grey16.png")
    yield "16-bit greyscale PNG", [*rec[:1], str(work / "grey16.png"), *rec[2:],
                                   out + "16"]  # fmt: skip
    Image.new("RGB", (1, 1)).save(work / "dot.png")
    yield "1x1 image", ["reconstruct", str(work / "dot.png"), "--out", out]
    Image.new("1", (30000, 30000)).save(work / "bomb.png")
    yield "30000x30000 PNG", ["reconstruct", str(work / "bomb.png"), "--out", out]
    yield "detections missing", [*rec[:3], str(work / "nope.json"), *rec[4:], out]
    yield "detections a folder", [*rec[:3], str(work), *rec[4:], out]
    (work / "broken.json").write_text('{"objects": [')
    yield "detections not JSON", [*rec[:3], str(work / "broken.json"), *rec[4:], out]
    path = Path(dets)
    bad = edited(path, "outside.json", lambda d: d["objects"][0].update(
        box=[5000, 5000, 6000, 6000]))  # fmt: skip
    yield "detections: box outside the image", [*rec[:3], bad, *rec[4:], out]
    bad = edited(path, "sliver.json", lambda d: d["objects"][0].update(
        box=[10, 10, 10.001, 60]))  # fmt: skip
    yield "detections: box 0.001 px wide", [*rec[:3], bad, *rec[4:], out]
    bad = edited(path, "lamp.json", lambda d: d["objects"][0].update(category="lamp"))
    yield "detections: unknown category", [*rec[:3], bad, *rec[4:], out]
    bad = edited(path, "flipped.json", lambda d: d["objects"][0].update(
        box=d["objects"][0]["box"][2:] + d["objects"][0]["box"][:2]))  # fmt: skip
    yield "detections: x1 < x0", [*rec[:3], bad, *rec[4:], out]
    total3d = [{"bbox": o["box"], "class": o["category"]}
               for o in json.loads(path.read_text())["objects"]]  # fmt: skip
    total3d.append({"bbox": [0, 0, 40, 40], "class": "lamp"})
    (work / "total3d.json").write_text(json.dumps(total3d))
    yield "Total3D detections.json", [*rec[:3], str(work / "total3d.json"), *rec[4:],
                                      out + "t3d"]  # fmt: skip
    cpath = Path(cam)
    bad = edited(cpath, "posefree.json", lambda d: d.pop("world_from_camera"))
    yield "camera without world_from_camera", [*rec[:5], bad, "--out", out + "pf"]
    bad = edited(cpath, "negf.json", lambda d: d["K"][0].__setitem__(0, -500.0))
    yield "camera: negative focal length", [*rec[:5], bad, "--out", out]
    bad = edited(cpath, "row.json", lambda d: d["K"].__setitem__(2, [1, 2, 3]))
    yield "camera: K last row 1 2 3", [*rec[:5], bad, "--out", out]
    bad = edited(cpath, "size.json", lambda d: d.update(width=320))
    yield "camera size not the image's", [*rec[:5], bad, "--out", out]
    (work / "cam_K.txt").write_text("500 0 320\n0 500\n")
    yield (
        "cam_K.txt with 5 numbers",
        [*rec[:4], "--intrinsics", str(work / "cam_K.txt"), "--out", out],
    )
    yield "--camera and --intrinsics both", [*rec, out, "--intrinsics", cam]
    (work / "afile").write_text("x")
    yield "--out an existing file", [*rec, str(work / "afile")]
    yield "--out a name too long", [*rec, str(work / ("n" * 300))]
    if mount_tmpfs(work / "ro", "ro,size=1m"):
        yield "--out on a read-only file system", [*rec, str(work / "ro" / "o")]
    if mount_tmpfs(work / "full", "size=64k"):
        yield "--out on a full disk", [*rec, str(work / "full" / "o")]
    (work / "junk.pt").write_bytes(b"junk")
    yield "--object-ckpt not a checkpoint", [*rec, out, "--object-ckpt",
                                             str(work / "junk.pt")]  # fmt: skip
    yield "--object-ckpt missing", [*rec, out, "--object-ckpt", str(work / "no.pt")]
    payload = work / "payload.pt"
    subprocess.run([sys.executable, "-c", (
        "import torch, os\n"
        "class P:\n    def __reduce__(self): return (os.system, ('touch PWNED',))\n"
        f"torch.save({{'x': P()}}, {str(payload)!r})")], check=True)  # fmt: skip
    yield "--human-ckpt a pickle that runs code", [*rec, out, "--human-ckpt",
                                                   str(payload)]  # fmt: skip
    subprocess.run(
        [
            sys.executable,
            "-c",
            (
                "from humanscene.models.checkpoints import load_object_net, "
                "save_network\nn = load_object_net()\n"
                "[p.data.fill_(float('nan')) for p in n.parameters()]\n"
                f"save_network(n, n.config, {str(work / 'nan.pt')!r})"
            ),
        ],
        check=True,
    )
    yield "--object-ckpt all NaN", [*rec, out, "--object-ckpt", str(work / "nan.pt")]
    yield "--human-ckpt an ObjectNet", [*rec, out, "--human-ckpt",
                                        str(work / "nan.pt")]  # fmt: skip
    yield "Ctrl-C during reconstruct", ([*rec, out + "int"], signal.SIGINT, 2.5)
    yield "SIGTERM during reconstruct", ([*rec, out + "term"], signal.SIGTERM, 2.5)
    no_egl = {"__EGL_VENDOR_LIBRARY_DIRS": str(work / "none")}  # glvnd finds no EGL
    yield "no headless OpenGL (EGL)", ([*rec, out + "egl"], None, 0.0, no_egl)

    scene = str(Path(out + "0") / "scene.json")
    if not Path(scene).is_file():  # --only left out the good reconstruction
        run(*rec, out + "0")
    yield "validate: a good scene", ["validate", scene]
    spath = Path(scene)
    bad = edited(spath, "spaceship.json", lambda d: d["objects"][0].update(
        category="spaceship"))  # fmt: skip
    yield "validate: category spaceship", ["validate", bad]
    bad = edited(spath, "smurf.json", lambda d: d["humans"][0].update(
        body_model="smurf"))  # fmt: skip
    yield "validate: body model smurf", ["validate", bad]
    bad = edited(spath, "pose3.json", lambda d: d["humans"][0].update(
        pose=d["humans"][0]["pose"][:3]))  # fmt: skip
    yield "validate: a 3-joint pose", ["validate", bad]
    bad = edited(spath, "shape2.json", lambda d: d["humans"][0].update(shape=[0, 1]))
    yield "validate: a 2-number shape", ["validate", bad]
    bad = edited(spath, "wide.json", lambda d: d["camera"].update(width=1e30))
    yield "validate: width 1e30", ["validate", bad]
    (work / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    yield (
        "validate: JSON nested 100,000 deep, then a good file",
        ["validate", str(work / "deep.json"), scene],
    )
    (work / "digits.json").write_text('{"version": ' + "9" * 5000 + "}")
    yield "validate: a 5,000-digit number", ["validate", str(work / "digits.json")]

    yield "synth --seed -5", ["synth", "--out", str(work / "s5"), "--seed", "-5"]
    yield "synth --preview-frames 0", ["synth", "--preview", str(work / "pv"),
                                       "--preview-frames", "0"]  # fmt: skip
    cut = work / "ds_cut"
    shutil.copytree(ds, cut, dirs_exist_ok=True)
    test_room = json.loads((cut / "splits.json").read_text())["test"][0]
    (cut / test_room / "room.json").unlink(missing_ok=True)
    yield (
        "eval on an interrupted dataset",
        ["eval", "--data", str(cut), "--split", "test", "--out", str(work / "e1")],
    )
    gone = work / "ds_gone"
    shutil.copytree(ds, gone, dirs_exist_ok=True)
    room = json.loads((gone / "splits.json").read_text())["test"][0]
    shutil.rmtree(sorted((gone / room).glob("frame_*"))[0])
    yield "eval with a frame folder deleted", ["eval", "--data", str(gone),
                                               "--split", "test", "--out",
                                               str(work / "e2")]  # fmt: skip
    words = work / "ds_words"
    shutil.copytree(ds, words, dirs_exist_ok=True)
    edited(words / "splits.json", "splits.json", lambda d: d.update(test="room_0"))
    yield "splits.json value a string", ["eval", "--data", str(words), "--split",
                                         "test", "--out", str(work / "e3")]  # fmt: skip
    yield "eval --out an existing file", ["eval", "--data", str(ds), "--split", "test",
                                          "--out", str(work / "afile")]  # fmt: skip
    train = ["train", "object", "--data", str(ds), "--out", str(work / "run")]
    for setting in ("epochs=abc", "epochs=-1", "lr=nan", "batch_size=0", "gan=1",
                    "dropout=2", "nonsense=1"):  # fmt: skip
        yield f"train --set {setting}", [*train, "--set", setting]
    yield "train --set init=missing.pt", [*train, "--set", f"init={work}/no.pt"]
    yield "train --resume with nothing to resume", [*train, "--resume"]
    (work / "done").mkdir(exist_ok=True)
    (work / "done" / "objectnet.pt").write_bytes(b"x")
    yield "train into a finished run folder", [*train[:-1], str(work / "done")]
    (work / "bad_resume" / "checkpoints").mkdir(parents=True, exist_ok=True)
    shutil.copy(payload, work / "bad_resume" / "checkpoints" / "last.ckpt")
    yield (
        "train --resume from a pickle that runs code",
        [*train[:-1], str(work / "bad_resume"), "--resume"],
    )
    yield "ablate --budget nan", ["ablate", "--data", str(ds), "--out",
                                  str(work / "ab"), "--budget", "nan"]  # fmt: skip
    yield "bench --size 0x0", ["bench", "--size", "0x0"]
    yield "pack a junk file", ["pack", str(work / "junk.pt"), "--out",
                               str(work / "w.safetensors")]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", help="scratch folder (default: a temporary one)")
    parser.add_argument("--only", default="", help="run the cases whose name has this")
    args = parser.parse_args()
    work = Path(args.work or tempfile.mkdtemp(prefix="humanscene-faults-"))
    work.mkdir(parents=True, exist_ok=True)
    os.chdir(work)  # a payload that ran would leave PWNED here
    print("| case | exit | what it prints last |\n|---|---|---|")
    try:
        for what, call in cases(work):
            if args.only not in what:
                continue
            signum, after, env = None, 0.0, None
            if isinstance(call, tuple):
                call, signum, after, *extra = call
                env = extra[0] if extra else None
            status, last = run(*call, interrupt=signum, after=after, env=env)
            last = last.replace(str(work), "W").replace("|", "\\|")
            print(f"| {what} | {status} | {last[:160]} |", flush=True)
    finally:
        for name in ("ro", "full"):
            subprocess.run(["umount", str(work / name)], capture_output=True)
    print(f"\npayload ran: {(work / 'PWNED').exists()}")


if __name__ == "__main__":
    main()
