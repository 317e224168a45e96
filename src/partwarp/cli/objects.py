"""``partwarp objects``: sample built-in objects, import users' meshes, show objects."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from tqdm import tqdm

from partwarp.objects import FAMILIES, get_family
from partwarp.objects.base import PartObject

_UP_AXES = ("x", "y", "z", "-x", "-y", "-z")


def add_parser(groups: argparse._SubParsersAction) -> None:
    parser = groups.add_parser("objects", help="part-labelled objects: sample, import, show")
    sub = parser.add_subparsers(dest="command", required=True, metavar="ACTION")

    families = sub.add_parser("families", help="list built-in families, their parts and the "
                              "parameter ranges of each distribution")
    families.set_defaults(func=_families)

    sample = sub.add_parser("sample", help="write built-in procedural objects to a folder")
    sample.add_argument("family", help=f"one of {', '.join(FAMILIES)}")
    sample.add_argument("--n", type=int, default=5, help="number of objects (default 5)")
    sample.add_argument("--dist", default="train", help="parameter distribution: train, wide "
                        "(racks also: narrow)")
    sample.add_argument("--seed", type=int, default=0)
    sample.add_argument("--out", type=Path, required=True, help="output folder")
    sample.add_argument("--force", action="store_true", help="overwrite existing objects")
    sample.set_defaults(func=_sample)

    imp = sub.add_parser("import", help="import a mesh (segmented by category) or a folder "
                         "with one mesh per part; writes the parts so you can check them")
    imp.add_argument("source", type=Path, help="mesh file, or folder with <part>.obj|ply|stl|glb")
    imp.add_argument("--category", required=True, help="object category, e.g. mug or rack")
    imp.add_argument("--up", default="z", choices=_UP_AXES,
                     help="the source's up axis (ShapeNet meshes are y-up)")
    imp.add_argument("--scale", type=float, default=1.0, help="factor that converts to metres")
    imp.add_argument("--no-collision", action="store_true",
                     help="skip the convex decomposition of collision pieces")
    imp.add_argument("--out", type=Path, required=True, help="output folder")
    imp.add_argument("--force", action="store_true", help="overwrite an existing output folder")
    imp.set_defaults(func=_import)

    show = sub.add_parser("show", help="render objects with their parts coloured, labelled with "
                          "their parameters (.html: one 3D view per object, in a grid)")
    show.add_argument("sources", nargs="+", help="family names (sampled) and/or object folders")
    show.add_argument("--n", type=int, default=6, help="objects per family name (default 6)")
    show.add_argument("--dist", default="wide")
    show.add_argument("--seed", type=int, default=0)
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
    from partwarp.objects.importing import import_mesh, load_part_folder
    from partwarp.objects.saved import save_object

    if not args.source.exists():
        raise FileNotFoundError(f"{args.source} does not exist")
    options = {"up": args.up, "scale": args.scale, "collision": not args.no_collision}
    if args.source.is_dir():
        obj = load_part_folder(args.source, category=args.category, **options)
    else:
        obj = import_mesh(args.source, args.category, **options)
    save_object(obj, args.out, overwrite=args.force)
    for name, part in obj.parts.items():
        print(f"  {name}: {len(part.mesh.faces)} faces, watertight={part.mesh.is_watertight}, "
              f"{len(part.pieces)} collision pieces")
    print(f"wrote {obj.category} with parts {', '.join(obj.part_names)} to {args.out}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from partwarp.objects.saved import load_object
    from partwarp.viz.objects import save_objects_html, save_objects_png

    suffix = args.out.suffix.lower()
    if suffix not in (".png", ".html"):
        raise ValueError(f"--out must end in .png or .html, got {args.out.name!r}")
    if args.out.exists() and not args.force:
        raise FileExistsError(f"{args.out} exists; pass --force to overwrite it")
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
