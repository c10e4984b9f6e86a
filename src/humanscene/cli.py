"""The ``humanscene`` command: each subcommand parses its flags and calls a function.

Only ``argparse`` is imported up front, so ``--help`` and argument errors answer
at once; each subcommand imports what it needs when it runs.
"""

from __future__ import annotations

import argparse
import gc
import math
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from humanscene import __version__
from humanscene.errors import InputError


def run_validate(paths: Sequence[str]) -> int:
    """Validate scene files (``.glb``/``.gltf`` with the Khronos validator);
    print one line per file. Returns the number of bad ones."""
    from humanscene.scene import Scene

    bad = 0
    for path in paths:
        if Path(path).suffix.lower() in (".glb", ".gltf"):
            bad += _validate_gltf(path)
            continue
        try:
            scene = Scene.load(path)
        except InputError as error:
            print(f"invalid: {error}", file=sys.stderr)
            bad += 1
            continue
        print(
            f"ok: {path} ({len(scene.objects)} objects, {len(scene.humans)} humans, "
            f"{scene.camera.width}x{scene.camera.height})"
        )
    return bad


def _validate_gltf(path: str) -> int:
    """1 when the Khronos validator finds errors in the file, else 0."""
    from humanscene.gltf import gltf_summary, validate_gltf

    try:
        report = validate_gltf(path)
    except InputError as error:
        print(f"invalid: {error}", file=sys.stderr)
        return 1
    errors = report["issues"]["numErrors"]
    verdict = "invalid" if errors else "ok"
    print(f"{verdict}: {path} (glTF: {gltf_summary(report)})",
          file=sys.stderr if errors else sys.stdout)  # fmt: skip
    return int(errors > 0)


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT, e.g. 384x216; got {text!r}"
        ) from None
    if not (32 <= width <= 4096 and 32 <= height <= 4096):
        raise argparse.ArgumentTypeError(
            f"each side must be 32..4096 pixels; got {text!r}"
        )
    return width, height


def run_synth_command(args: argparse.Namespace) -> int:
    """``humanscene synth``: write a dataset, or a preview sheet of one."""
    if args.preview:
        from humanscene.synth.preview import write_preview

        if args.preview_frames < 1:
            raise InputError(
                f"--preview-frames must be at least 1; got {args.preview_frames}"
            )

        print(write_preview(args.preview, args.preview_out, args.preview_frames))
        return 0
    if args.add_keypoints:
        from humanscene.synth.generate import add_keypoints

        count = add_keypoints(args.add_keypoints)
        print(f"ran BlazePose on {count} frames of {args.add_keypoints}")
        return 0
    if args.out is None:
        raise InputError("synth needs --out DIR (or --preview DIR)")
    if not 0.0 <= args.handheld <= 1.0:
        raise InputError(f"--handheld is a share in [0, 1]; got {args.handheld}")
    if args.seed < 0:
        raise InputError(f"--seed must be 0 or more; got {args.seed}")
    from humanscene.synth.generate import SynthConfig, parse_shard, run_synth

    width, height = args.size
    config = SynthConfig(
        args.rooms, args.frames_per_room, args.seed, width, height,
        handheld=args.handheld, keypoints=not args.no_keypoints, people=args.people,
    )  # fmt: skip
    summary = run_synth(args.out, config, parse_shard(args.shard), args.overwrite)
    rejected = sum(summary["rejections"].values())
    print(
        f"wrote {summary['frames']} frames in {summary['rooms']} rooms to {args.out}; "
        f"{rejected} of {summary['attempts']} placements rejected"
    )
    return 0


def run_train_command(args: argparse.Namespace) -> int:
    """``humanscene train <module>``: train and report."""
    from humanscene.config import (
        DiscriminatorTrainConfig,
        HumanTrainConfig,
        LayoutTrainConfig,
        ObjectTrainConfig,
        apply_overrides,
        apply_preset,
        load_config,
    )

    kinds = {
        "discriminator": DiscriminatorTrainConfig,
        "object": ObjectTrainConfig,
        "human": HumanTrainConfig,
        "layout": LayoutTrainConfig,
    }
    cls = kinds[args.module]
    config = load_config(cls, args.config) if args.config else cls()
    if args.preset:
        if args.module in ("discriminator", "layout"):
            raise InputError("--preset applies to train object and train human")
        config = apply_preset(config, args.preset)
    config = apply_overrides(config, args.set)
    progress = sys.stderr.isatty()
    if args.module == "discriminator":
        from humanscene.metrics.report import auc_markdown
        from humanscene.train.discriminator import CHECKPOINT, run_train_discriminator

        if len(args.data) > 1:
            raise InputError("train discriminator takes one --data folder")
        metrics = run_train_discriminator(args.data[0], args.out, config, progress)
        if metrics is None:  # not rank 0 of several processes
            return 0
        print(auc_markdown(metrics), end="")
        print(f"wrote {args.out}/{CHECKPOINT}, metrics.json, auc.md")
        return 0
    if args.module == "object":
        from humanscene.train.object import ObjectModule as module
        from humanscene.train.object import run_train_object as run
    elif args.module == "layout":
        from humanscene.train.layout import LayoutModule as module
        from humanscene.train.layout import run_train_layout as run
    else:
        from humanscene.train.human import HumanModule as module
        from humanscene.train.human import run_train_human as run
    metrics = run(
        args.data, args.out, config, resume=args.resume, progress=progress,
        overwrite=args.overwrite,
    )  # fmt: skip
    if metrics is None:  # not rank 0 of several processes
        return 0
    print(module.markdown(metrics), end="")
    print(f"wrote {args.out}/{module.MODEL_FILE}, metrics.json, metrics.md")
    return 0


def run_eval_command(args: argparse.Namespace) -> int:
    """``humanscene eval [scene|object|human]``: metrics on a split."""
    if args.module == "scene":
        if args.ckpt:
            raise InputError(
                "eval scene takes --object-ckpt and --human-ckpt, not --ckpt"
            )
        from humanscene.evaluate import evaluated_runs, run_eval
        from humanscene.metrics.report import report_markdown

        metrics = run_eval(
            args.data, args.out, args.split, args.object_ckpt, args.human_ckpt,
            args.precision, args.limit, progress=sys.stderr.isatty(),
            refine=args.refine, masks=args.masks, compare=args.compare,
            runtime=args.runtime,
        )  # fmt: skip
        print(report_markdown(evaluated_runs(metrics)).split("## humanscene, ")[0])
        print(f"wrote {args.out}/metrics.json, report.md, plots, qualitative.png")
        return 0
    if args.object_ckpt or args.human_ckpt:
        raise InputError(f"eval {args.module} takes --ckpt")
    if args.masks != "true" and args.module != "object":
        raise InputError(
            f"--masks applies to eval scene and eval object, not {args.module}"
        )
    import json

    from humanscene.files import check_writable, write_all_atomic

    check_writable(args.out)

    from humanscene.data.frames import HumanFrames, ObjectFrames
    from humanscene.evaluate import evaluate_human_net, evaluate_object_net
    from humanscene.metrics.report import (
        human_metrics_markdown,
        object_metrics_markdown,
    )
    from humanscene.models import load_human_net, load_object_net
    from humanscene.models.human_net import body_model_for

    if args.module == "object":
        from humanscene.body import load_body_model

        net = load_object_net(args.ckpt)
        frames = ObjectFrames(args.data, args.split, load_body_model("anny"))
        metrics = evaluate_object_net(net, frames, masks=args.masks)
        text = object_metrics_markdown(metrics)
    elif args.module == "layout":
        from humanscene.data.frames import LayoutFrames
        from humanscene.evaluate import evaluate_layout_net, layout_metrics_markdown
        from humanscene.models.checkpoints import load_layout_net

        metrics = evaluate_layout_net(
            load_layout_net(args.ckpt), LayoutFrames(args.data, args.split)
        )
        text = layout_metrics_markdown(metrics)
    else:
        net = load_human_net(args.ckpt)
        body = body_model_for(net.config)
        frames = HumanFrames(args.data, args.split, body)
        metrics = evaluate_human_net(net, body, frames)
        text = human_metrics_markdown(metrics)
    write_all_atomic(
        args.out, {"metrics.json": json.dumps(metrics, indent=1), "metrics.md": text}
    )
    print(text, end="")
    return 0


def run_reconstruct_command(args: argparse.Namespace) -> int:
    """``humanscene reconstruct IMAGE|DIR|VIDEO``: photos to scene files."""
    from humanscene.data.detections import Detections
    from humanscene.data.images import read_rgb
    from humanscene.export import export_scene
    from humanscene.files import check_writable
    from humanscene.infer import Reconstructor
    from humanscene.scene import Camera, load_intrinsics
    from humanscene.sequence import is_sequence, reconstruct_frame

    many = is_sequence(args.image)
    if many and not Path(args.image).exists():
        raise InputError(f"{args.image}: no such video file")
    image = None if many else read_rgb(args.image)
    check_writable(args.out)
    camera, intrinsics = None, None
    if args.camera:
        camera, posed = Camera.read(args.camera)
        if image is not None:
            _check_camera_size(camera, args.camera, args.image, *image.shape[1::-1])
        if not posed:  # intrinsics alone: the pose is estimated
            camera, intrinsics = None, camera.K
    elif args.intrinsics:
        intrinsics = load_intrinsics(args.intrinsics)
    detections = args.detections
    if image is not None and detections is not None:  # its errors before loading
        detections = Detections.load(detections, *image.shape[1::-1])
    from humanscene.synth.calibration import calibration_frames

    reconstructor = Reconstructor.from_checkpoint(
        args.object_ckpt,
        args.human_ckpt,
        args.precision,
        refine=args.refine,
        runtime=args.runtime,
        calibration=calibration_frames,
    )
    if many:
        return _reconstruct_many(args, reconstructor, camera, intrinsics)
    scene = reconstruct_frame(
        reconstructor, image, args.image, detections, camera, intrinsics
    )
    if "detections" in scene.meta:
        print(scene.meta["detections"])
    scene.image = str(Path(args.image).resolve())
    for path in export_scene(scene, image, args.out, reconstructor.body):
        print(path)
    for line in summary_lines(scene):
        print(line)
    return 0


def _reconstruct_many(args, reconstructor, camera, intrinsics) -> int:
    from humanscene.sequence import INDEX, reconstruct_sequence

    counts = reconstruct_sequence(
        reconstructor, args.image, args.out, args.detections, camera, intrinsics
    )
    print(
        f"{args.image}: {counts['frames']} frames; wrote {counts['written']} into "
        f"{args.out}/frame_*/ ({INDEX} indexes them), {counts['skipped']} were "
        f"there already, {counts['failed']} failed"
    )
    if counts["failed"]:
        print(
            f"humanscene: error: {counts['failed']} frames failed (their errors "
            f"are in {args.out}/{INDEX}); fix them and run again to add them",
            file=sys.stderr,
        )
        return 2
    return 0


def run_view_command(args: argparse.Namespace) -> int:
    """``humanscene view OUT``: the reconstruction in the browser until Ctrl-C."""
    import time

    from humanscene.view import serve

    viewer = serve(args.folder, args.port)
    print(f"viewing {args.folder} at {viewer.url} (Ctrl-C stops)", flush=True)
    try:
        while True:
            time.sleep(1)
    except KeyboardInterrupt:
        return 0
    finally:
        viewer.stop()


def _check_camera_size(camera, path, image, width: int, height: int) -> None:
    if (camera.width, camera.height) != (width, height):
        raise InputError(
            f"{path}: the camera is {camera.width}x{camera.height}, the image "
            f"{image} {width}x{height}; give the camera of this image"
        )


def summary_lines(scene) -> list[str]:
    """One line per person (how well the body fits what BlazePose sees), then
    what was assumed or left out."""
    lines = []
    for p, score in enumerate(scene.meta.get("consistency", [])):
        error, iou = score["keypoint_error"], score["mask_iou"]
        if error is None and iou is None:
            lines.append(f"person {p}: BlazePose found nobody in the box (no scores)")
            continue
        parts = []
        if error is not None:
            parts.append(f"2D joint error {100 * error:.1f}% of the box")
        if iou is not None:
            parts.append(f"mask IoU {iou:.2f}")
        lines.append(f"person {p}: " + ", ".join(parts))
    for key in ("people", "camera_pose", "skipped_detections"):
        if key in scene.meta:
            lines.append(f"{key.replace('_', ' ')}: {scene.meta[key]}")
    return lines


def run_demo_command(args: argparse.Namespace) -> int:
    """``humanscene demo``: an unseen synthetic room, reconstructed and scored."""
    if args.frames < 1:
        raise InputError(f"--frames must be at least 1; got {args.frames}")
    from humanscene.demo import run_demo

    text = run_demo(
        args.out, args.frames, args.object_ckpt, args.human_ckpt, args.precision,
        refine=args.refine, runtime=args.runtime,
    )  # fmt: skip
    print(text, end="")
    print(f"wrote {args.out}/frame_*/ (scene.json, scene.glb, overlay.png, views.png)")
    return 0


def run_ablate_command(args: argparse.Namespace) -> int:
    """``humanscene ablate``: Tables 4 and 6, and the physical terms, over seeds."""
    from humanscene.ablate import run_ablation
    from humanscene.metrics.report import ablation_markdown

    if not (math.isfinite(args.budget) and args.budget > 0) or args.seeds < 1:
        raise InputError(
            f"--budget must be a positive number of minutes and --seeds at least 1; "
            f"got {args.budget} and {args.seeds}"
        )
    modules = (args.only,) if args.only else ("object", "human")
    variants = tuple(v for v in (args.variants or "").split(",") if v)
    summary = run_ablation(
        args.data, args.out, args.budget, args.seeds, args.preset, tuple(args.set),
        modules, progress=sys.stderr.isatty(),
        log=lambda text: print(text, file=sys.stderr),
        epochs=args.epochs, variants=variants,
    )  # fmt: skip
    print(ablation_markdown(summary), end="")
    print(f"wrote {args.out}/ablation.json, ablation.md")
    return 0


def run_bench_command(args: argparse.Namespace) -> int:
    """``humanscene bench``: seconds per frame, end to end and per stage."""
    if args.frames < 1:
        raise InputError(f"--frames must be at least 1; got {args.frames}")
    import json

    import torch

    from humanscene.bench import run_bench
    from humanscene.metrics.report import bench_markdown

    width, height = args.size
    result = run_bench(
        args.frames, width=width, height=height, precision=args.precision,
        refine=args.refine, runtime=args.runtime,
    )  # fmt: skip
    if args.json:
        print(json.dumps(result))
    else:
        size = f"{width}x{height}"
        threads = torch.get_num_threads()
        precision = result["precision"]
        print(bench_markdown(result, args.frames, size, precision, threads), end="")
    return 0


def run_pack_command(args: argparse.Namespace) -> int:
    """``humanscene pack CKPT --out FILE``: a checkpoint in the compact format."""
    if Path(args.out).suffix != ".safetensors":
        raise InputError(f"--out {args.out}: name the file NAME.safetensors")
    import json

    from humanscene.files import read_torch_file
    from humanscene.weights import save_compact

    data = read_torch_file(args.ckpt)
    if not isinstance(data, dict) or not {"state_dict", "config"} <= data.keys():
        raise InputError(
            f"{args.ckpt}: not an objectnet.pt or humannet.pt written by "
            "`humanscene train`"
        )
    path = save_compact(
        data["state_dict"], json.loads(data["config"]), args.out, not args.float16
    )
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0


def _inference_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--precision", choices=["auto", "bf16", "32", "int8"], default="auto",
        help="bf16: the image trunks and the large linear layers in bfloat16, "
        "the rest float32; 32: all float32; int8: the trunks quantized "
        "(openvino; calibrated once on synthetic rooms, then cached), the "
        "large linear layers bfloat16; auto (default): int8 on openvino where "
        "the CPU has VNNI but no AMX, else bf16",
    )  # fmt: skip
    parser.add_argument(
        "--refine", action=argparse.BooleanOptionalAction, default=True,
        help="the joint physical refinement after the networks (default: on; "
        "--no-refine gives the paper's pure feed-forward output)",
    )  # fmt: skip
    parser.add_argument(
        "--refine-shape", action="store_true",
        help="the refinement also changes the people's shape (on the test "
        "rooms 4 mm nearer the true joints, for a fifth more time per frame)",
    )  # fmt: skip
    parser.add_argument(
        "--runtime", choices=["torch", "openvino"], default=None,
        help="where the networks' image trunks run (default: $HUMANSCENE_RUNTIME, "
        "else openvino where it is installed, else torch)",
    )  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="humanscene",
        description="Physically plausible 3D human and scene reconstruction "
        "from one RGB image.",
    )
    parser.add_argument("--version", action="version", version=__version__)
    parser.add_argument(
        "-v", "--verbose", action="store_true",
        help="also show the frameworks' own log lines and deprecation warnings",
    )  # fmt: skip
    commands = parser.add_subparsers(dest="command", required=True)

    validate = commands.add_parser(
        "validate", help="check scene.json files (and .glb with the glTF validator)"
    )
    validate.add_argument("paths", nargs="+", metavar="SCENE_JSON|GLB")
    validate.set_defaults(handler=lambda args: 1 if run_validate(args.paths) else 0)

    synth = commands.add_parser(
        "synth", help="write a synthetic PROX-like dataset (or --preview one)"
    )
    synth.add_argument("--out", help="dataset folder to write")
    synth.add_argument("--rooms", type=int, default=10)
    synth.add_argument("--frames-per-room", type=int, default=8)
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--size", type=_size, default=(384, 216), help="WIDTHxHEIGHT")
    synth.add_argument("--shard", help="I/N: write rooms with index %% N == I")
    synth.add_argument(
        "--overwrite", action="store_true", help="write into a non-empty folder"
    )
    synth.add_argument(
        "--handheld", type=float, default=0.5, metavar="SHARE",
        help="share of frames taken by a handheld camera, the rest by the "
        "room's static one (default 0.5)",
    )  # fmt: skip
    synth.add_argument(
        "--people", type=int, default=1, metavar="N",
        help="most people per frame: each frame holds 1..N (default 1)",
    )  # fmt: skip
    synth.add_argument(
        "--no-keypoints", action="store_true",
        help="do not run BlazePose on the frames (blazepose.npz)",
    )  # fmt: skip
    synth.add_argument(
        "--add-keypoints", metavar="DIR",
        help="run BlazePose on the frames of dataset DIR that lack blazepose.npz",
    )  # fmt: skip
    synth.add_argument("--preview", metavar="DIR", help="write a contact sheet of DIR")
    synth.add_argument(
        "--preview-out", metavar="PNG", help="sheet path (default DIR/preview.png)"
    )
    synth.add_argument("--preview-frames", type=int, default=16)
    synth.set_defaults(handler=run_synth_command)

    train = commands.add_parser("train", help="train a module")
    train.add_argument("module", choices=["discriminator", "object", "human", "layout"])
    train.add_argument(
        "--data", required=True, action="append",
        help="dataset folder (repeat it to train on several together)",
    )  # fmt: skip
    train.add_argument("--out", required=True, help="run folder")
    train.add_argument("--config", help="a config.json to start from")
    train.add_argument(
        "--preset",
        choices=["paper", "light", "photo"],
        help="train object or human: a named configuration",
    )
    train.add_argument(
        "--resume", action="store_true", help="continue from RUN/checkpoints/last.ckpt"
    )
    train.add_argument(
        "--overwrite",
        action="store_true",
        help="train again into a run folder that holds a run",
    )
    train.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="edit a setting"
    )
    train.set_defaults(handler=run_train_command)

    evaluate = commands.add_parser(
        "eval", help="evaluate the whole reconstruction (or one module) on a split"
    )
    evaluate.add_argument(
        "module", nargs="?", default="scene",
        choices=["scene", "object", "human", "layout"],
        help="scene (default): the Reconstructor, objects and human together",
    )  # fmt: skip
    evaluate.add_argument("--data", required=True, help="dataset folder or PROX root")
    evaluate.add_argument("--split", default="test")
    evaluate.add_argument(
        "--ckpt",
        help="object|human|layout: RUN/objectnet.pt, humannet.pt or layoutnet.pt "
        "(default: shipped)",
    )
    evaluate.add_argument("--object-ckpt", help="scene: ObjectNet (default: shipped)")
    evaluate.add_argument("--human-ckpt", help="scene: HumanNet (default: shipped)")
    evaluate.add_argument(
        "--masks", choices=["true", "box"], default="true",
        help="scene|object: the objects' true occlusion masks, or their filled "
        "2D boxes as a detector gives them (people: BlazePose's masks)",
    )  # fmt: skip
    _inference_flags(evaluate)
    evaluate.add_argument(
        "--compare", action="store_true",
        help="scene: the networks alone too, beside the refined in report.md",
    )  # fmt: skip
    evaluate.add_argument("--limit", type=int, help="scene: only the first N frames")
    evaluate.add_argument(
        "--out", required=True, help="folder for metrics.json and the report"
    )
    evaluate.set_defaults(handler=run_eval_command)

    reconstruct = commands.add_parser(
        "reconstruct", help="one image with its detections -> scene files"
    )
    reconstruct.add_argument(
        "image", help="an RGB image file, a folder of them, or a video"
    )
    reconstruct.add_argument(
        "--detections",
        help="detections JSON (see README), or for a folder or video a folder of "
        "NAME.json per frame; without people in it, people are found (NanoDet, "
        "BlazePose); without it, the furniture too",
    )
    known = reconstruct.add_mutually_exclusive_group()
    known.add_argument(
        "--camera",
        help="camera JSON (K, width, height, world_from_camera); without "
        "world_from_camera the pose is estimated",
    )
    known.add_argument(
        "--intrinsics",
        metavar="CAM_K_TXT",
        help="Total3D's cam_K.txt (3x3 K as text); the pose is estimated",
    )
    reconstruct.add_argument("--out", required=True, help="folder for the outputs")
    reconstruct.add_argument(
        "--object-ckpt", help="RUN/objectnet.pt (default: shipped weights)"
    )
    reconstruct.add_argument(
        "--human-ckpt", help="RUN/humannet.pt (default: shipped weights)"
    )
    _inference_flags(reconstruct)
    reconstruct.set_defaults(handler=run_reconstruct_command)

    view = commands.add_parser(
        "view", help="a reconstruction in an interactive 3D page in the browser"
    )
    view.add_argument("folder", help="a reconstruct --out folder (scene.json)")
    view.add_argument("--port", type=int, default=8080, help="default 8080; "
                      "the next free one when taken")  # fmt: skip
    view.set_defaults(handler=run_view_command)

    demo = commands.add_parser(
        "demo", help="reconstruct an unseen synthetic room with the shipped weights"
    )
    demo.add_argument("--out", default="outputs/demo", help="folder for the outputs")
    demo.add_argument("--frames", type=int, default=4, help="frames in the room")
    demo.add_argument("--object-ckpt", help="default: shipped weights")
    demo.add_argument("--human-ckpt", help="default: shipped weights")
    _inference_flags(demo)
    demo.set_defaults(handler=run_demo_command)

    ablate = commands.add_parser(
        "ablate", help="train and evaluate the paper's ablations over seeds"
    )
    ablate.add_argument("--data", required=True, help="dataset folder")
    ablate.add_argument("--out", required=True, help="folder for runs and tables")
    ablate.add_argument(
        "--budget", type=float, default=5.0, help="minutes of training per run"
    )
    ablate.add_argument(
        "--epochs", type=int, default=0,
        help="train each run this many epochs instead, without a clock (equal epochs)",
    )  # fmt: skip
    ablate.add_argument(
        "--variants", metavar="NAMES",
        help="comma-separated run folders to train (default: all), e.g. "
        "baseline,physics",
    )  # fmt: skip
    ablate.add_argument("--seeds", type=int, default=3)
    ablate.add_argument("--preset", default="light", help="paper or light")
    ablate.add_argument("--only", choices=["object", "human"])
    ablate.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="a setting for every run (e.g. batch_size=16)",
    )  # fmt: skip
    ablate.set_defaults(handler=run_ablate_command)

    bench = commands.add_parser(
        "bench", help="seconds per frame at the paper configuration and shipped weights"
    )
    bench.add_argument("--frames", type=int, default=20, help="timed frames")
    bench.add_argument("--size", type=_size, default=(640, 480), help="WIDTHxHEIGHT")
    _inference_flags(bench)
    bench.add_argument("--json", action="store_true", help="one JSON object")
    bench.set_defaults(handler=run_bench_command)

    pack = commands.add_parser(
        "pack", help="a trained checkpoint as a compact .safetensors weights file"
    )
    pack.add_argument("ckpt", help="RUN/objectnet.pt or RUN/humannet.pt")
    pack.add_argument("--out", required=True, help="NAME.safetensors")
    pack.add_argument(
        "--float16", action="store_true",
        help="store every weight as float16 (twice the size of int8 matrices)",
    )  # fmt: skip
    pack.set_defaults(handler=run_pack_command)
    return parser


class _Termination:
    """SIGTERM stops a command the way Ctrl-C does (a training run keeps its
    last finished epoch, no output is left half-written); exit status 143."""

    def __init__(self) -> None:
        self.received = False

    def __call__(self, signum: int, frame: object) -> None:
        self.received = True
        raise KeyboardInterrupt


def _settle_refinement(args: argparse.Namespace) -> None:
    """``--refine-shape`` turns ``args.refine`` into the settings it asks for."""
    if not getattr(args, "refine_shape", False):
        return
    if not args.refine:
        raise InputError("--refine-shape changes the refinement: drop --no-refine")
    from humanscene.physics.refine import RefineConfig

    args.refine = RefineConfig(reshape=True)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not args.verbose:
        from humanscene.quiet import quiet_frameworks

        quiet_frameworks()
    termination = _Termination()
    previous = signal.signal(signal.SIGTERM, termination)
    try:
        _settle_refinement(args)
        return args.handler(args)
    except InputError as error:
        print(f"humanscene: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if termination.received:
            print("humanscene: terminated", file=sys.stderr)
            return 143
        print("humanscene: interrupted", file=sys.stderr)
        return 130
    except OSError as error:  # a full disk, a read-only folder, a name too long
        where = f"{error.filename}: " if error.filename else ""
        reason = error.strerror or str(error)
        print(f"humanscene: error: {where}{reason}", file=sys.stderr)
        return 2
    finally:
        signal.signal(signal.SIGTERM, previous)
        if argv is None:  # the program's own run (a caller passes its arguments)
            gc.freeze()  # its exit then skips collecting torch's objects: ~1 s


if __name__ == "__main__":
    sys.exit(main())
