"""``partwarp objects``: sample built-in objects, import users' meshes, show objects."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np
from tqdm import tqdm

from partwarp.cli.options import add_seed_option, check_output
from partwarp.clouds import CLOUD_EXTENSIONS
from partwarp.conventions import OutputExistsError, check_writable
from partwarp.objects import FAMILIES, get_family
from partwarp.objects.base import PartObject

_UP_AXES = ("x", "y", "z", "-x", "-y", "-z")
_DIST_HELP = ("the family's parameter distribution: train, wide (racks also: narrow; "
              "'partwarp objects families' lists their ranges; default %(default)s)")


def add_parser(groups: argparse._SubParsersAction) -> None:
    parser = groups.add_parser("objects", help="part-labelled objects: sample, import, show")
    sub = parser.add_subparsers(dest="command", required=True, metavar="ACTION")

    families = sub.add_parser("families", help="list built-in families, their parts and the "
                              "parameter ranges of each distribution")
    families.set_defaults(func=_families)

    sample = sub.add_parser("sample", help="write built-in procedural objects to a folder")
    sample.add_argument("family", help=f"one of {', '.join(FAMILIES)}")
    sample.add_argument("--n", type=int, default=5, help="number of objects (default 5)")
    sample.add_argument("--dist", default="train", help=_DIST_HELP)
    add_seed_option(sample, "the objects")
    sample.add_argument("--out", type=Path, required=True, help="output folder")
    sample.add_argument("--force", action="store_true", help="overwrite existing objects")
    sample.set_defaults(func=_sample)

    imp = sub.add_parser("import", help="import a mesh (segmented by category) or a folder "
                         "with one mesh per part; writes the parts so you can check them")
    imp.add_argument("source", type=Path, help="mesh file, or folder with <part>.obj|ply|stl|glb")
    imp.add_argument("--category", required=True, help="object category, e.g. mug or rack")
    imp.add_argument("--up", default="auto", choices=("auto", *_UP_AXES),
                     help="the source's up axis (ShapeNet meshes are y-up); auto: detected from "
                     "the geometry (a mug's or bowl's opening, a rack's trunk, a teapot's lid), "
                     "a given axis is refused where the geometry clearly disagrees; write "
                     "--up=-y for a negative one (default "
                     "%(default)s)")
    imp.add_argument("--scale", type=float, default=1.0, help="factor that converts to metres; "
                     "sizes implausible for the category are refused (default %(default)s)")
    imp.add_argument("--no-collision", action="store_true",
                     help="skip the convex decomposition of collision pieces")
    imp.add_argument("--out", type=Path, required=True, help="output folder")
    imp.add_argument("--force", action="store_true", help="overwrite an existing output folder")
    imp.set_defaults(func=_import)

    seen = sub.add_parser("observe", help="write what the benchmark's four cameras see of "
                          "built-in objects on the table: a segmented partial cloud (a file per "
                          "part) of each, and the cameras' positions")
    seen.add_argument("families", nargs="+", metavar="FAMILY",
                      help="one or two families, e.g. mug rack: the first stands where a "
                      "task's child starts, the second where its parent stands")
    seen.add_argument("--dist", default="train", help=_DIST_HELP)
    add_seed_option(seen, "the objects, their poses and the clouds")
    seen.add_argument("--format", choices=[e[1:] for e in CLOUD_EXTENSIONS], default="ply",
                      help="cloud file format (default %(default)s)")
    seen.add_argument("--out", type=Path, required=True,
                      help="output folder: FAMILY/PART.FORMAT per part, and cameras.txt")
    seen.add_argument("--force", action="store_true", help="overwrite existing clouds")
    seen.set_defaults(func=_observe)

    show = sub.add_parser("show", help="render objects with their parts coloured, labelled with "
                          "their parameters (.html: one 3D view per object, in a grid)")
    show.add_argument("sources", nargs="+", help="family names (sampled) and/or object folders")
    show.add_argument("--n", type=int, default=6, help="objects per family name (default 6)")
    show.add_argument("--dist", default="wide", help=f"for family names: {_DIST_HELP}")
    add_seed_option(show, "the objects of family names")
    show.add_argument("--out", type=Path, required=True, help="a .png picture or .html view")
    show.add_argument("--force", action="store_true", help="overwrite an existing picture")
    show.set_defaults(func=_show)


def _families(args: argparse.Namespace) -> int:
    print(families_markdown())
    return 0


def families_markdown() -> str:
    """A Markdown table per family: parameter, default and the range of every distribution."""
    lines = []
    for family in FAMILIES.values():
        dists = list(family.distributions)
        lines += [f"### {family.name}: parts {', '.join(family.part_names)}", "",
                  "| parameter | default | " + " | ".join(dists) + " |",
                  "|---|---|" + "---|" * len(dists)]
        for f in dataclasses.fields(family.params_type):
            cells = []
            for d in dists:
                r = family.distributions[d].get(f.name)
                cells.append(f"{r.lo:g} .. {r.hi:g}" if r else "default")
            lines.append(f"| {f.name} | {f.default:g} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _sample(args: argparse.Namespace) -> int:
    from partwarp.objects.saved import save_object

    family = get_family(args.family)
    if args.n <= 0:
        raise ValueError(f"--n must be positive, got {args.n}")
    family.check_dist(args.dist)
    check_writable(args.out, folder=True)
    args.out.mkdir(parents=True, exist_ok=True)
    targets = [args.out / f"{family.name}_{i:03d}" for i in range(args.n)]
    taken = [t for t in targets if t.exists() and any(t.iterdir())]
    if taken and not args.force:
        raise FileExistsError(f"{len(taken)} object folder(s) already exist in {args.out} "
                              f"(e.g. {taken[0].name}); pass --force to overwrite them")
    objects = family.sample_many(args.dist, args.n, args.seed)
    for obj, target in tqdm(list(zip(objects, targets, strict=True)), desc="writing objects"):
        save_object(obj, target, overwrite=args.force)
    print(f"wrote {args.n} {family.name} objects ({args.dist}, seed {args.seed}) to {args.out}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from partwarp.objects.convex import progress_shown
    from partwarp.objects.importing import import_mesh, load_part_folder
    from partwarp.objects.plausible import ImplausibleSizeError
    from partwarp.objects.saved import save_object
    from partwarp.objects.upright import UpAxisError

    if not args.source.exists():
        raise FileNotFoundError(f"{args.source} does not exist")
    check_writable(args.out, folder=True)
    options = {"up": args.up, "scale": args.scale, "collision": not args.no_collision}
    with warnings.catch_warnings(record=True) as caught, progress_shown():
        warnings.simplefilter("always")
        try:
            if args.source.is_dir():
                obj = load_part_folder(args.source, category=args.category, **options)
            else:
                obj = import_mesh(args.source, args.category, **options)
        except ImplausibleSizeError as err:
            raise ValueError(f"{err}; pass --scale {err.factor:g}") from err
        except UpAxisError as err:
            hint = f"--up {err.detected}" if err.detected else f"--up {'|'.join(_UP_AXES)}"
            raise ValueError(f"{err}; pass {hint}") from err
    save_object(obj, args.out, overwrite=args.force)  # only once every check has passed
    for warning in caught:
        print(f"partwarp: warning: {warning.message}", file=sys.stderr)
    _print_checks(obj)
    for name, part in obj.parts.items():
        print(f"  {name}: {len(part.mesh.faces)} faces, watertight={part.mesh.is_watertight}, "
              f"{len(part.pieces)} collision pieces")
    print(f"wrote {obj.category} with parts {', '.join(obj.part_names)} to {args.out}")
    return 0


def _print_checks(obj: PartObject) -> None:
    """The size, up axis and split statistics that the import recorded in ``obj.params``."""
    p = obj.params
    how = f"detected: {p['up_evidence']}" if p["up_detected"] else p["up_evidence"]
    print(f"  size {' x '.join(f'{v:.1f}' for v in p['size_cm'])} cm (x, y, z upright, scale "
          f"{p['scale']:g}); the file's up axis: {p['up']} ({how})")
    if "segmentation" in p:
        s = p["segmentation"]
        print(f"  {s['part']}: {100 * s['area_share']:.1f}% of the area, "
              f"{s['azimuth_span_deg']:.0f} deg around the axis, "
              f"{100 * s['protruding_share']:.0f}% standing out of the body")


def _observe(args: argparse.Namespace) -> int:
    from partwarp.clouds import save_cloud
    from partwarp.observe import observe_objects
    from partwarp.sim.cameras import FOCUS
    from partwarp.tasks import sample_scene

    if len(args.families) > 2 or len(set(args.families)) < len(args.families):
        raise ValueError(f"objects observe takes one or two different families, got "
                         f"{' '.join(args.families)}")
    families = [get_family(name) for name in args.families]
    for family in families:
        family.check_dist(args.dist)
    targets = [args.out / name for name in args.families] + [args.out / "cameras.txt"]
    taken = [t for t in targets if t.exists()]
    if taken and not args.force:
        raise OutputExistsError(f"{taken[0]} exists")
    check_writable(args.out, folder=True)
    rng = np.random.default_rng(args.seed)
    objects = [family.sample(args.dist, rng) for family in families]
    scene = sample_scene(objects[0], objects[-1], rng)  # one object: where a child starts
    poses = (scene.child_pose, scene.parent_pose)[:len(objects)]
    posed = [obj.transformed(pose) for obj, pose in zip(objects, poses, strict=True)]
    # the benchmark's cameras look at a fixed point over the table, whatever stands there
    seen = observe_objects(posed, rng, focus=FOCUS)
    for name, observation in zip(args.families, seen, strict=True):
        (args.out / name).mkdir(parents=True, exist_ok=True)
        files = []
        for part, cloud in observation.clouds.items():
            save_cloud(args.out / name / f"{part}.{args.format}", cloud)
            files.append(f"{part}.{args.format} ({len(cloud)} points)")
        print(f"wrote {args.out / name}: {', '.join(files)}")
    cameras = [",".join(f"{v:.3f}" for v in xyz) for xyz in seen[0].viewpoints]
    (args.out / "cameras.txt").write_text("\n".join(cameras) + "\n")
    print(f"wrote {args.out / 'cameras.txt'}, the cameras' positions (world, m); pass them to "
          f"'skill transfer' as\n  " + " ".join(f"--camera {c}" for c in cameras))
    return 0


def _show(args: argparse.Namespace) -> int:
    from partwarp.objects.saved import load_object
    from partwarp.viz.objects import save_objects_html, save_objects_png

    suffix = args.out.suffix.lower()
    if suffix not in (".png", ".html"):
        raise ValueError(f"--out must end in .png or .html, got {args.out.name!r}")
    check_output(args.out, args.force)
    objects: list[PartObject] = []
    titles: list[str] = []
    for source in args.sources:
        path = Path(source)
        if source in FAMILIES:
            new = get_family(source).sample_many(args.dist, args.n, args.seed)
            objects += new
            titles += [f"{source} #{i} ({args.dist}, seed {args.seed})" for i in range(len(new))]
        elif path.is_dir():
            folders = [path] if (path / "object.json").exists() else sorted(
                p for p in path.iterdir() if (p / "object.json").exists())
            if not folders:
                raise FileNotFoundError(f"{path} holds no saved object (no object.json)")
            objects += [load_object(f) for f in folders]
            titles += [f.name for f in folders]
        else:
            raise ValueError(f"{source!r} is neither a family ({', '.join(FAMILIES)}) nor a "
                             "folder of saved objects")
    save = save_objects_png if suffix == ".png" else save_objects_html
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save(objects, args.out, titles)
    print(f"wrote {args.out} ({len(objects)} objects)")
    return 0
