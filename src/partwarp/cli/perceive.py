"""``partwarp perceive``: part-labelled clouds from calibrated RGB-D frames (docs/perception.md)."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from partwarp.cli.options import add_seed_option, check_output
from partwarp.conventions import OutputExistsError, check_writable

if TYPE_CHECKING:
    from partwarp.perception import PromptSegmenter


def add_parser(groups: argparse._SubParsersAction) -> None:
    parser = groups.add_parser(
        "perceive", help="segment RGB-D frames into objects and their parts: clouds for "
        "'skill transfer'")
    parser.add_argument("frames", type=Path, help="frames folder: one sub-folder per camera with "
                        "color.png, depth.png (mm) or depth.npy (m), camera.json")
    parser.add_argument("--category", action="append", default=[], metavar="CATEGORY",
                        help="an object to find by its category's models, which also label "
                        "its parts (repeat for each, e.g. --category mug --category rack)")
    parser.add_argument("--models", type=Path, help="category models folder (DIR/CATEGORY, "
                        "from 'partwarp models train'), for --category")
    parser.add_argument("--box", action="append", default=[], metavar="CATEGORY=X0,Y0,Z0,X1,Y1,Z1",
                        help="find that --category's object as the one with most points in "
                        "this world box (m; corners lo and hi), instead of by its model's fit")
    parser.add_argument("--prompts", type=Path, help="a prompts file: 2-5 clicked pixels per "
                        "part of each object on one frame (docs/perception.md); those objects "
                        "are found by their clicks and their parts carried to every view")
    parser.add_argument("--sam", type=Path, metavar="CHECKPOINT", help="segment the prompts "
                        "with Segment Anything from this checkpoint (pip install "
                        "'partwarp[sam]'; default: the built-in segmenter, no weights)")
    parser.add_argument("--sam-model", default="vit_b", help="the checkpoint's SAM model type "
                        "(vit_h, vit_l, vit_b; default vit_b)")
    parser.add_argument("--pose", choices=("upright", "any"), default="upright",
                        help="how the objects may stand (default upright)")
    add_seed_option(parser, "the fits")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder: NAME.npz per object (its prompts' name or its "
                        "category; one (n, 3) array per part, as 'skill transfer --child' takes "
                        "it)")
    parser.add_argument("--view", type=Path, metavar="HTML", help="also write an offline HTML "
                        "page of the labelled points (beside their true parts when the frames "
                        "have truth.png)")
    parser.add_argument("--force", action="store_true", help="overwrite existing clouds")
    parser.set_defaults(func=_perceive)


def _perceive(args: argparse.Namespace) -> int:
    from partwarp.cli.skill import load_model
    from partwarp.fileformat import write_arrays
    from partwarp.perception import load_frames, load_prompts, perceive

    if len(set(args.category)) != len(args.category):
        raise ValueError(f"each --category names one object; got {args.category}")
    if args.category and args.models is None:
        raise ValueError("--category needs --models (the folder of the category models)")
    if not args.category and args.prompts is None:
        raise ValueError("name the objects: --category CATEGORY (with --models) or --prompts")
    if args.sam is not None and args.prompts is None:
        raise ValueError("--sam segments prompts: give them with --prompts")
    boxes = dict(_box(text, args.category) for text in args.box)
    prompts = None if args.prompts is None else load_prompts(args.prompts)
    names = list(dict.fromkeys([*(prompts.objects if prompts else ()), *args.category]))
    targets = {name: args.out / f"{name}.npz" for name in names}
    taken = [t for t in targets.values() if t.exists()]
    if taken and not args.force:
        raise OutputExistsError(f"{taken[0]} exists")
    check_writable(args.out, folder=True)
    if args.view is not None:
        check_output(args.view, args.force)
        if importlib.util.find_spec("plotly") is None:
            raise RuntimeError("--view needs the viz extra: pip install 'partwarp[viz]'")
    segmenter = _segmenter(args)
    frames = load_frames(args.frames)
    models = {c: load_model(args.models, c) for c in args.category
              if not (prompts and c in prompts.objects)}
    found = perceive(frames, models, prompts=prompts, segmenter=segmenter, boxes=boxes,
                     modes=dict.fromkeys(names, args.pose), rng=args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, target in targets.items():
        clouds = found.objects[name].clouds()
        write_arrays(target, clouds)
        print(f"wrote {target}: " + ", ".join(f"{p} ({len(c)} points)"
                                              for p, c in clouds.items()))
    if args.view is not None:
        from partwarp.viz.perceived import save_perception_html

        print(f"wrote {save_perception_html(found, frames, args.view)}")
    cameras = " ".join("--camera " + ",".join(f"{v:.3f}" for v in xyz)
                       for xyz in np.asarray(found.viewpoints))
    print(f"perceived {len(frames)} frames in {found.seconds:.2f} s; the cameras for 'skill "
          f"transfer': --cameras-from {args.frames} (or {cameras})")
    return 0


def _box(text: str, categories: list[str]) -> tuple[str, np.ndarray]:
    """A --box value CATEGORY=X0,Y0,Z0,X1,Y1,Z1 as (category, (2, 3) corners)."""
    name, _, numbers = text.partition("=")
    try:
        corners = np.array([float(v) for v in numbers.split(",")])
    except ValueError:
        corners = np.zeros(0)
    if name not in categories or corners.shape != (6,) or not np.isfinite(corners).all():
        raise ValueError(f"--box takes CATEGORY=X0,Y0,Z0,X1,Y1,Z1 (a --category and six "
                         f"numbers, metres), got {text!r}")
    return name, corners.reshape(2, 3)


def _segmenter(args: argparse.Namespace) -> PromptSegmenter | None:
    """The prompts' segmenter: SAM from ``--sam``, else None (the built-in one)."""
    if args.sam is None:
        return None
    from partwarp.perception.sam import SamSegmenter

    return SamSegmenter(args.sam, args.sam_model)
