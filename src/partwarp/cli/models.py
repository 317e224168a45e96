"""``partwarp models``: train shape models from objects, fit a model to a point cloud."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from partwarp.category import WHOLE
from partwarp.cli.options import (
    add_seed_option,
    add_units_options,
    per_category,
    positive_number,
)
from partwarp.conventions import MODES, check_writable


def add_parser(groups: argparse._SubParsersAction) -> None:
    parser = groups.add_parser("models", help="shape models: train from meshes, fit to clouds")
    sub = parser.add_subparsers(dest="command", required=True, metavar="ACTION")

    train = sub.add_parser("train", help="train a category model: one shape model per part, "
                           "their relations, and a whole-object model")
    source = train.add_mutually_exclusive_group(required=True)
    source.add_argument("family", nargs="?", help="built-in family to sample training objects from")
    source.add_argument("--examples", type=Path, help="folder of example objects: folders "
                        "holding one mesh per part named <part>.obj|ply|stl|glb, or single "
                        "meshes split by the category's segmenter (mug, rack)")
    train.add_argument("--category", help="the examples' category (default: the object.json "
                       "in the folder, else the folder's name)")
    add_units_options(train)
    train.add_argument("--n", type=int, default=5, help="built-in objects to train on (default 5)")
    add_seed_option(train, "the built-in objects and the training")
    train.add_argument("--components", type=int, default=None,
                       help="PCA components (default: examples - 1, at most 8)")
    train.add_argument("--out", type=Path, required=True, help="output folder")
    train.add_argument("--force", action="store_true", help="overwrite existing model files")
    train.set_defaults(func=_train)

    fit = sub.add_parser("fit", help="fit a model to a point cloud (.npy, .ply, .pcd)")
    fit.add_argument("model", type=Path, help="a model file written by 'models train'")
    fit.add_argument("--cloud", type=Path, required=True, help="observed points, world frame")
    fit.add_argument("--mode", choices=MODES, default="upright",
                     help="upright: the object stands on the table (turns about world z only); "
                     "any: any orientation (default %(default)s)")
    add_seed_option(fit, "the fit")
    fit.add_argument("--out", type=Path, required=True,
                     help="fit JSON; the reconstruction goes next to it as <stem>.points.npy, "
                     "<stem>.points.ply and <stem>.mesh.obj")
    fit.add_argument("--force", action="store_true", help="overwrite existing output files")
    fit.set_defaults(func=_fit)


def _check_free(paths: list[Path], force: bool) -> None:
    existing = [str(p) for p in paths if p.exists()]
    if existing and not force:
        raise FileExistsError(f"{', '.join(existing)} already exist(s); use --force to overwrite")


def _train(args: argparse.Namespace) -> int:
    from partwarp.category import train_category

    check_writable(args.out, folder=True)
    if args.examples is not None:
        objects, source = _load_examples(args), str(args.examples)
    else:
        if args.category or args.up or args.scale:
            raise ValueError("--category, --up and --scale are for --examples")
        from partwarp.objects import get_family

        family = get_family(args.family)
        if args.n < 2:
            raise ValueError(f"--n must be at least 2 to learn shape variation, got {args.n}")
        objects, source = family.sample_many("train", args.n, args.seed), args.family
    if (args.out / "category.json").exists() and not args.force:
        raise FileExistsError(f"{args.out} already holds a category model; use --force to "
                              "overwrite it")
    model = train_category(objects, np.random.default_rng(args.seed), progress=True,
                           n_components=args.components,
                           metadata={"source": source, "seed": args.seed})
    model.save(args.out, overwrite=args.force)
    for name in (*model.part_names, WHOLE):
        part = model.whole if name == WHOLE else model.parts[name]
        print(f"{args.out / (name + '.npz')}: {part.n_components} components from "
              f"{len(objects)} examples")
    relations = ", ".join("-".join(p) for p in model.adjacency) or "none"
    print(f"{args.out}: {model.category} category model, relations: {relations}")
    return 0


def _load_examples(args: argparse.Namespace) -> list:
    """The objects of ``--examples``, of ``--category`` (else its object.json's, else the
    folder's name), read with ``--up`` / ``--scale`` (bare or ``CATEGORY=``)."""
    from partwarp.objects.importing import load_objects
    from partwarp.objects.sources import read_settings

    folder = args.examples
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder of example objects")
    category = args.category or read_settings(folder).get("category") or folder.name
    up = per_category(args.up, "--up", [category], str).get(category)
    scale = per_category(args.scale, "--scale", [category], positive_number).get(category)
    objects = load_objects(folder, category, up=up, scale=scale, collision=False)
    if len(objects) < 2:
        raise ValueError(f"{folder}: needs at least 2 example objects, found {len(objects)}")
    return objects


def _fit(args: argparse.Namespace) -> int:
    from partwarp.clouds import load_cloud, save_cloud
    from partwarp.geometry import check_cloud
    from partwarp.warp import ShapeModel, fit_shape

    check_writable(args.out)  # its folder holds the other outputs too
    model = ShapeModel.load(args.model)
    cloud = check_cloud(load_cloud(args.cloud), str(args.cloud))  # named by its file
    stem = args.out.with_suffix("")
    outputs = {"json": args.out, "npy": Path(f"{stem}.points.npy"),
               "ply": Path(f"{stem}.points.ply")}
    if model.has_mesh:
        outputs["obj"] = Path(f"{stem}.mesh.obj")
    _check_free(list(outputs.values()), args.force)
    result = fit_shape(model, cloud, mode=args.mode, rng=args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    points = result.points(model)
    save_cloud(outputs["npy"], points)
    save_cloud(outputs["ply"], points)
    if "obj" in outputs:
        result.mesh(model).export(outputs["obj"])
    record = {"model": str(args.model), "cloud": str(args.cloud), "seed": args.seed,
              **result.to_dict(), "outputs": {k: str(v) for k, v in outputs.items()}}
    outputs["json"].write_text(json.dumps(record, indent=2) + "\n")
    print(f"{args.out}: chamfer {result.chamfer_m * 1e3:.2f} mm, cost {result.cost:.3f}, "
          f"{result.time_s:.2f} s")
    return 0
