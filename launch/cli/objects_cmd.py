"""`physhsi objects list | preview | import`: inspect procedural families, render sheets, import meshes."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from launch.cli.common import add_config_arguments, config_from_args

HELP = "list procedural object families, preview them as a contact sheet, or import a user mesh"
PREVIEW_SETS = ("test-sit", "test-lie")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds the list / preview / import sub-actions and their options."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="print a table of families (or one family's instances)")
    ls.add_argument("--family", help="list the first --count instances of this family")
    ls.add_argument("--count", type=int, default=8)
    add_config_arguments(ls)
    pv = sub.add_parser("preview", help="render a contact-sheet PNG with targets marked")
    pv.add_argument("--family", required=True, help="a family name, test-sit or test-lie")
    pv.add_argument("--count", type=int, default=8, help="instances to draw for a family")
    pv.add_argument("--out", required=True, help="output PNG path")
    add_config_arguments(pv)
    im = sub.add_parser("import", help="import a mesh file as a physhsi object directory")
    im.add_argument("mesh", help="OBJ/STL/PLY/GLB file")
    im.add_argument(
        "--category", required=True, help="chair, armchair, table, low_stool, high_stool, sofa, bed, box"
    )
    im.add_argument(
        "--units",
        default="auto",
        choices=["m", "cm", "mm", "inch", "arbitrary", "auto"],
        help="file units; arbitrary = rescale to the category's typical height; auto = scored guess",
    )
    im.add_argument(
        "--up",
        default="auto",
        choices=["+x", "-x", "+y", "-y", "+z", "-z", "y", "z", "auto"],
        help="the file's up axis (y = +y, z = +z); auto = scored guess, printed with its reasons",
    )
    im.add_argument(
        "--facing", default="auto", help="direction a seated person faces in the file: +x -x +y -y auto"
    )
    im.add_argument("--name", help="object name (default: the file stem)")
    im.add_argument("--pitch", type=float, default=0.02, help="voxel size (m) of the collision approximation")
    im.add_argument("--out", help="object directory to write (default: ./objects/<name>)")


def _list(args: argparse.Namespace) -> int:
    from physhsi.scene.families import FAMILIES, TASK_FAMILIES, allocate, family_objects

    cfg = config_from_args(args).scene
    if args.family:
        print(f"{'name':<22} {'size (m)':<20} {'mass':>7} {'seat':>6} {'sit target':<22} lie")
        for o in family_objects(args.family, args.count, cfg.seed):
            d = o.describe()
            sit = "-" if d["sit"] is None else " ".join(f"{v:.2f}" for v in d["sit"])
            seat = "-" if d["seat_height"] is None else f"{d['seat_height']:.2f}"
            size = " x ".join(f"{v:.2f}" for v in d["size"])
            print(
                f"{o.name:<22} {size:<20} {o.mass:7.1f} {seat:>6} {sit:<22} {'yes' if d['lie_hip'] else '-'}"
            )
        return 0
    shares = {t: allocate(w, cfg.train_instances) for t, w in TASK_FAMILIES.items()}
    print(f"{'family':<12} {'category':<11} {'sit train':>9} {'lie train':>9} {'carry':>6}  parameters")
    for name, fam in FAMILIES.items():
        counts = [shares[t].get(name, 0) for t in ("sit", "lie", "carry")]
        print(
            f"{name:<12} {fam.category:<11} {counts[0]:>9} {counts[1]:>9} {counts[2]:>6}  {', '.join(fam.ranges)}"
        )
    print(f"held-out test: {cfg.test_sit_instances} sit, {cfg.test_lie_instances} lie (seed {cfg.seed})")
    return 0


def _preview(args: argparse.Namespace) -> int:
    from physhsi.scene.families import family_objects, test_objects
    from physhsi.scene.preview import contact_sheet

    cfg = config_from_args(args).scene
    if args.family in PREVIEW_SETS:
        objs = test_objects(args.family.split("-")[1], cfg)
    else:
        objs = family_objects(args.family, args.count, cfg.seed)
    path = contact_sheet(objs, args.out)
    print(f"wrote {path} ({len(objs)} objects)")
    return 0


def _report(line: str) -> None:
    """Prints an import note: the orientation choice to stdout, warnings to stderr."""
    print(line, file=sys.stderr if line.startswith("warning:") else sys.stdout)


def _import(args: argparse.Namespace) -> int:
    from physhsi.scene.importer import import_mesh
    from physhsi.scene.io import save_object

    obj = import_mesh(
        args.mesh, args.category, args.units, args.up, args.facing, args.name, args.pitch, report=_report
    )
    out = Path(args.out) if args.out else Path("objects") / obj.name
    save_object(obj, out)
    d = obj.describe()
    print(
        f"wrote {out}: {obj.category} {d['size']} m, {len(obj.parts)} collision parts, mass {obj.mass:.1f} kg"
    )
    for key in ("seat_height", "sit", "lie_hip", "lie_head", "grasp_points"):
        if d[key] is not None:
            print(f"  {key}: {d[key]}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Runs the chosen action; returns 0 on success (errors surface as PhyshsiError)."""
    return {"list": _list, "preview": _preview, "import": _import}[args.action](args)
