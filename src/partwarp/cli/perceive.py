"""``partwarp perceive``: part-labelled clouds from calibrated RGB-D frames (docs/perception.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from partwarp.cli.options import add_seed_option
from partwarp.conventions import OutputExistsError, check_writable


def add_parser(groups: argparse._SubParsersAction) -> None:
    parser = groups.add_parser(
        "perceive", help="segment RGB-D frames into objects and their parts: clouds for "
        "'skill transfer'")
    parser.add_argument("frames", type=Path, help="frames folder: one sub-folder per camera with "
                        "color.png, depth.png (mm) or depth.npy (m), camera.json")
    parser.add_argument("--category", action="append", required=True, metavar="CATEGORY",
                        help="a category on the table (repeat for each object, e.g. --category "
                        "mug --category rack)")
    parser.add_argument("--models", type=Path, required=True, help="category models folder "
                        "(DIR/CATEGORY, from 'partwarp models train'): they name the objects "
                        "and label their parts")
    parser.add_argument("--pose", choices=("upright", "any"), default="upright",
                        help="how the objects may stand (default upright)")
    add_seed_option(parser, "the fits")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder: CATEGORY.npz per object (one (n, 3) array per "
                        "part, as 'skill transfer --child' takes it)")
    parser.add_argument("--force", action="store_true", help="overwrite existing clouds")
    parser.set_defaults(func=_perceive)


def _perceive(args: argparse.Namespace) -> int:
    from partwarp.cli.skill import load_model
    from partwarp.fileformat import write_arrays
    from partwarp.perception import load_frames
    from partwarp.perception.perceive import perceive

    if len(set(args.category)) != len(args.category):
        raise ValueError(f"each --category names one object; got {args.category}")
    targets = [args.out / f"{c}.npz" for c in args.category]
    taken = [t for t in targets if t.exists()]
    if taken and not args.force:
        raise OutputExistsError(f"{taken[0]} exists")
    check_writable(args.out, folder=True)
    frames = load_frames(args.frames)
    models = {c: load_model(args.models, c) for c in args.category}
    found = perceive(frames, models, modes=dict.fromkeys(models, args.pose), rng=args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, target in zip(args.category, targets, strict=True):
        clouds = found.objects[name].clouds()
        write_arrays(target, clouds)
        print(f"wrote {target}: " + ", ".join(f"{p} ({len(c)} points)"
                                              for p, c in clouds.items()))
    cameras = " ".join("--camera " + ",".join(f"{v:.3f}" for v in xyz)
                       for xyz in np.asarray(found.viewpoints))
    print(f"perceived {len(frames)} frames in {found.seconds:.2f} s; the cameras for 'skill "
          f"transfer': --cameras-from {args.frames} (or {cameras})")
    return 0
