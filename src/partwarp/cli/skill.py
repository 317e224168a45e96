"""``partwarp skill``: make a scripted demonstration, learn a skill from one, transfer it."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from partwarp.cli.options import add_seed_option, check_output


def add_parser(groups: argparse._SubParsersAction) -> None:
    from partwarp.tasks import TASKS

    parser = groups.add_parser("skill", help="one-shot skills: demonstrate, learn, transfer")
    sub = parser.add_subparsers(dest="command", required=True, metavar="ACTION")

    demo = sub.add_parser("demo", help="write a scripted demonstration on built-in objects")
    demo.add_argument("--task", choices=sorted(TASKS), default="mug-on-rack",
                      help="the task to demonstrate (default %(default)s)")
    add_seed_option(demo, "the objects, their scene and the clouds")
    demo.add_argument("--seen", action="store_true",
                      help="store what four cameras around the scene see (partial clouds, "
                      "R-NDF layout) with their positions, not complete surface samples: learn "
                      "from this to transfer to clouds from cameras")
    demo.add_argument("--out", type=Path, required=True, help="demonstration .npz")
    demo.add_argument("--force", action="store_true", help="overwrite an existing file")
    demo.set_defaults(func=_demo)

    learn = sub.add_parser("learn", help="learn a skill from one demonstration")
    learn.add_argument("--demo", type=Path, required=True,
                       help="a partwarp demonstration .npz, or an R-NDF demonstration .npz")
    learn.add_argument("--models", type=Path, required=True,
                       help="folder with one category model per category, as written by "
                       "'partwarp models train CATEGORY --out DIR/CATEGORY'")
    learn.add_argument("--method", default="psw", help="psw (default), iw, psw-all-pairs, "
                       "psw-no-labels")
    learn.add_argument("--child-category", help="child category of an R-NDF file (e.g. mug)")
    learn.add_argument("--parent-category", help="parent category of an R-NDF file (e.g. rack)")
    _add_camera_option(learn, "the demonstration's clouds (overrides those its file holds)")
    add_seed_option(learn, "the fits")
    learn.add_argument("--out", type=Path, required=True, help="skill .npz")
    learn.add_argument("--force", action="store_true", help="overwrite an existing file")
    learn.set_defaults(func=_learn)

    move = sub.add_parser("transfer", help="place a new child relative to a new parent")
    move.add_argument("skill", type=Path, help="a skill .npz written by 'partwarp skill learn'")
    move.add_argument("--child", nargs="+", required=True, metavar="CLOUD",
                      help="the child's segmented cloud: PART=FILE per part (.npy, .ply, .pcd), "
                      "or one .npz holding one (n, 3) array per part")
    move.add_argument("--parent", nargs="+", required=True, metavar="CLOUD",
                      help="the parent's segmented cloud, as --child")
    move.add_argument("--models", type=Path, help="category models folder (default: the one "
                      "the skill was learned with)")
    move.add_argument("--part-map", metavar="LEARNED=SEEN,...",
                      help="the child is of another category than the skill's: its parts as "
                      "the skill's, e.g. body=body,spout=spout,handle=handle for a watering can "
                      "and a teapot skill (learned parts left out take no part)")
    move.add_argument("--child-category", metavar="CATEGORY",
                      help="with --part-map: the child's own category, whose model in --models "
                      "the skill is retargeted onto (e.g. watering_can; more accurate than "
                      "fitting the child with the skill's models, the default)")
    _add_camera_option(move, "the clouds")
    move.add_argument("--cameras-from", type=Path, metavar="FRAMES",
                      help="the cameras' positions from the frames folder the clouds were "
                      "perceived in ('partwarp perceive'), instead of --camera")
    add_seed_option(move, "the fits")
    move.add_argument("--out", type=Path, required=True, help="placement JSON")
    move.add_argument("--force", action="store_true", help="overwrite an existing file")
    move.set_defaults(func=_transfer)


def _add_camera_option(parser: argparse.ArgumentParser, clouds: str) -> None:
    parser.add_argument("--camera", action="append", default=[], metavar="X,Y,Z",
                        help=f"position (world, m) of a camera that made {clouds}; repeat for "
                        "each camera. The fits then also penalise surface where the cameras saw "
                        "free space (e.g. a peg reconstructed too long)")


def _camera(text: str) -> tuple[float, float, float]:
    """A --camera value 'X,Y,Z' as three finite floats."""
    try:
        xyz = tuple(float(v) for v in text.split(","))
    except ValueError:
        xyz = ()
    if len(xyz) != 3 or not np.all(np.isfinite(xyz)):
        raise ValueError(f"--camera takes X,Y,Z (three numbers, metres), got {text!r}")
    return xyz


def _demo(args: argparse.Namespace) -> int:
    from partwarp.objects import get_family
    from partwarp.tasks import get_task, sample_scene

    check_output(args.out, args.force)
    task = get_task(args.task)
    rng = np.random.default_rng(args.seed)
    scene = sample_scene(get_family(task.teacher).sample("train", rng),
                         get_family(task.parent).sample("train", rng), rng)
    demo = task.demonstrate(scene.child, scene.parent, scene.child_pose, scene.parent_pose, rng)
    if args.seen:
        from partwarp.observe import observe_objects

        seen_child, seen_parent = observe_objects([scene.child.transformed(scene.child_pose),
                                                   scene.parent.transformed(scene.parent_pose)],
                                                  rng)
        demo = dataclasses.replace(demo, child=seen_child.clouds, parent=seen_parent.clouds,
                                   viewpoints=seen_child.viewpoints)
    demo.save(args.out)
    seen = "as four cameras saw it" if args.seen else "complete clouds"
    print(f"wrote {args.out}: {args.task} demonstration on train objects (seed {args.seed}, "
          f"{seen})")
    return 0


def _load_demo(args: argparse.Namespace):
    from partwarp.fileformat import npz_names
    from partwarp.skill import Demonstration, load_rndf

    if not args.demo.is_file():
        raise FileNotFoundError(f"{args.demo} does not exist")
    if "multi_obj_start_pcd" not in npz_names(args.demo):
        return Demonstration.load(args.demo)
    if not (args.child_category and args.parent_category):
        raise ValueError(f"{args.demo} is an R-NDF demonstration: give --child-category and "
                         "--parent-category (e.g. mug and rack)")
    return load_rndf(args.demo, args.child_category, args.parent_category)


def load_model(folder: Path, category: str):
    """The ``category`` model of a models folder (``folder/category``), or a clear error."""
    from partwarp.category import CategoryModel

    path = folder / category
    if not (path / "category.json").is_file():
        raise FileNotFoundError(f"no {category} model in {folder}: train one with 'partwarp "
                                f"models train {category} --out {path}'")
    return CategoryModel.load(path)


def _learn(args: argparse.Namespace) -> int:
    from partwarp.skill import learn_skill
    from partwarp.skill.selection import describe

    check_output(args.out, args.force)
    demo = _load_demo(args)
    if args.camera:
        demo = dataclasses.replace(demo, viewpoints=tuple(_camera(t) for t in args.camera))
    child = load_model(args.models, demo.child_category)
    parent = load_model(args.models, demo.parent_category)
    skill = learn_skill(demo, child, parent, method=args.method, rng=args.seed)
    skill = _with_info(skill, {"models": str(args.models.resolve()), "demo": str(args.demo)})
    skill.save(args.out)
    relations = describe(skill.relations, skill.weights)
    print(f"wrote {args.out}: {skill.method.name} skill for {demo.child_category} on "
          f"{demo.parent_category}, relations: {relations}")
    return 0


def _with_info(skill, info: dict):
    return dataclasses.replace(skill, info={**skill.info, **info})


def _read_clouds(items: list[str], side: str) -> dict[str, np.ndarray]:
    from partwarp.clouds import load_cloud
    from partwarp.fileformat import load_arrays
    from partwarp.geometry import check_points

    if len(items) == 1 and items[0].endswith(".npz") and "=" not in items[0]:
        path = Path(items[0])
        if not path.is_file():
            raise FileNotFoundError(f"{path} does not exist")
        return {k: check_points(cloud, f"{side} part {k!r} in {path}")
                for k, cloud in load_arrays(path, what="cloud").items()}
    clouds = {}
    for item in items:
        part, sep, file = item.partition("=")
        if not sep or not part or not file:
            raise ValueError(f"--{side} takes PART=FILE per part or one .npz, got {item!r}")
        clouds[part] = load_cloud(file)
    return clouds


def _transfer(args: argparse.Namespace) -> int:
    from partwarp.fileformat import read_npz
    from partwarp.observation import Observation
    from partwarp.skill import PartMap, Skill, transfer
    from partwarp.skill.learned import FORMAT_NAME, FORMAT_VERSION, SkillFileError
    from partwarp.skill.retarget import retarget

    check_output(args.out, args.force)
    part_map = None if args.part_map is None else PartMap.parse(args.part_map)
    if args.child_category is not None and part_map is None:
        raise ValueError("--child-category needs --part-map: which of its parts are the skill's")
    views = np.array([_camera(text) for text in args.camera]).reshape(-1, 3)
    if args.cameras_from is not None:
        from partwarp.perception import load_frames

        if args.camera:
            raise ValueError("give the cameras by --camera or by --cameras-from, not both")
        views = np.array([frame.position for frame in load_frames(args.cameras_from)])
    meta, _ = read_npz(args.skill, FORMAT_NAME, FORMAT_VERSION, error=SkillFileError)
    folder = args.models or Path(meta.get("info", {}).get("models", ""))
    if not str(folder):
        raise ValueError(f"{args.skill} does not say where its models are: pass --models")
    skill = Skill.load(args.skill, load_model(folder, meta["child_category"]),
                       load_model(folder, meta["parent_category"]))
    if args.child_category is not None and part_map is not None:  # both, or refused above
        skill = retarget(skill, load_model(folder, args.child_category), part_map)
        part_map = None
    result = transfer(skill, Observation(_read_clouds(args.child, "child"), views),
                      Observation(_read_clouds(args.parent, "parent"), views), rng=args.seed,
                      part_map=part_map)
    record = {"skill": str(args.skill), "placement": result.placement.tolist(),
              "pre_placement": result.pre_placement.tolist(),
              "relations": [list(p) for p in result.relations],
              "missing": {"child": list(result.child_fit.missing),
                          "parent": list(result.parent_fit.missing)},
              "confidence": result.confidence, "residual_m": result.residual_m,
              "settled_m": result.settled_m, "fit_costs": dict(result.fit_costs),
              "timings_s": dict(result.timings)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    unused = [f"{c}-{p}" for c, p in skill.relations if (c, p) not in result.relations]
    if unused:
        print(f"warning: relations {', '.join(unused)} unused: the clouds lack their parts")
    with np.printoptions(precision=4, suppress=True):
        print(f"placement (child start -> placed):\n{result.placement}")
    print(f"confidence {result.confidence:.2f}, {result.timings['total_s']:.2f} s; "
          f"wrote {args.out}")
    return 0
