"""`physhsi motions synth|import|info|render`: build, import, inspect and watch motion clips."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "motion clips: synthesize the built-in set, import poselib/BVH/AMASS, list, render"
FORMATS = ("auto", "poselib", "bvh", "amass")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds the synth / import / info / render actions and their options."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    p = sub.add_parser("synth", help="generate the built-in clips (deterministic) into --out")
    p.add_argument("--out", required=True, metavar="DIR")
    p = sub.add_parser("import", help="convert poselib .npy / BVH / AMASS .npz files into physhsi clips")
    p.add_argument("paths", nargs="+", metavar="PATH")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--format", choices=FORMATS, default="auto")
    p.add_argument(
        "--mapping",
        metavar="FILE",
        help="joint mapping YAML/JSON {our body: source joint} (BVH default: a preset, else names + hierarchy)",
    )
    p.add_argument("--scale", default="auto", help="BVH units -> metres ('auto', or a number, CMU 0.056444)")
    p.add_argument("--up", choices=("y", "z"), default="y", help="BVH up axis")
    p = sub.add_parser("info", help="print a table of the clips in folders / files / dataset YAMLs")
    p.add_argument("paths", nargs="+", metavar="DIR_OR_FILE")
    p = sub.add_parser("render", help="play clips kinematically into an mp4 (or a --grid PNG)")
    p.add_argument("paths", nargs="+", metavar="CLIP")
    p.add_argument("--out", required=True, metavar="FILE")
    p.add_argument("--grid", action="store_true", help="one tile per clip side by side in a PNG")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--stride", type=int, default=1, help="render every n-th frame")


def _detect(path: Path, fmt: str) -> str:
    if fmt != "auto":
        return fmt
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        return "bvh"
    if suffix == ".npy":
        return "poselib"
    if suffix == ".npz":
        return "amass"
    from physhsi.errors import DataError

    raise DataError(f"{path}: cannot tell the format from the suffix; pass --format")


def _import(args: argparse.Namespace) -> int:
    from physhsi.motion.clip import save_clip
    from physhsi.motion.importers.retarget import load_mapping

    mapping = load_mapping(args.mapping) if args.mapping else None
    out = Path(args.out)
    for raw in args.paths:
        path = Path(raw)
        fmt = _detect(path, args.format)
        if fmt == "poselib":
            from physhsi.motion.importers.poselib import import_poselib

            clip = import_poselib(path, mapping)
        elif fmt == "bvh":
            from physhsi.motion.importers.bvh import import_bvh

            clip = import_bvh(path, mapping, args.scale, args.up, report=print)
        else:
            from physhsi.motion.importers.amass import import_amass

            clip = import_amass(path, mapping)
        dest = save_clip(clip, out / f"{clip.name}.npz")
        print(f"{path} -> {dest} ({clip.num_frames} frames, {clip.fps:g} fps, {clip.duration:.2f} s)")
    return 0


def _clip_files(paths: list[str]) -> list[Path]:
    from physhsi.motion.library import read_dataset

    return [p for raw in paths for p, _ in read_dataset(raw)]


def _info(args: argparse.Namespace) -> int:
    from physhsi.motion.clip import load_clip

    rows = [("name", "frames", "fps", "seconds", "object", "source")]
    for f in _clip_files(args.paths):
        c = load_clip(f)
        obj = "" if c.obj is None else f"{c.obj.category} {'x'.join(f'{v:.2f}' for v in c.obj.dims)}"
        rows.append((c.name, str(c.num_frames), f"{c.fps:g}", f"{c.duration:.2f}", obj or "-", c.source))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip())
    print(f"{len(rows) - 1} clips")
    return 0


def run(args: argparse.Namespace) -> int:
    """Runs the chosen action; returns 0 on success."""
    if args.action == "synth":
        from physhsi.motion.synth import write_builtin

        dataset = write_builtin(args.out)
        print(f"wrote built-in clips and {dataset}")
        return 0
    if args.action == "import":
        return _import(args)
    if args.action == "info":
        return _info(args)
    from physhsi.motion.clip import load_clip
    from physhsi.motion.render import render_grid, render_video

    clips = [load_clip(f) for f in _clip_files(args.paths)]
    if args.grid:
        out = render_grid(clips, args.out, width=args.width, height=args.height)
    else:
        out = render_video(clips[0], args.out, args.width, args.height, args.stride)
    print(f"wrote {out}")
    return 0
