"""``benchmark scenes build|import|scan|fuse|show|list``: scene bundles."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from astarnav_core.errors import AstarNavError
from astarnav_core.paths import existing_file, writable_data_root
from benchmark.commands.options import action_parser
from benchmark.validate import new_output_file, positive_float, positive_int
from leaderboard.protection import check_scene_replaceable
from scene_import import SceneBundle, list_scene_names, scenes_dir, sha256_file
from scene_import.families import build_family_scene, scene_family_names
from scene_import.importers import ImportOptions, import_scene, source_kind
from scene_import.pose_estimation import DEFAULT_METHOD, METHODS
from scene_import.sequences.writers import WRITERS
from scene_import.sources import reimport_source
from scene_import.texture import COLOURS, TEXTURE_SIZE

POSES_HELP = (
    f"the folder's frames have no poses (rgb/, depth/ in mm, intrinsics.json): estimate them ({DEFAULT_METHOD})"
)
TEXTURE_HELP = f"texels per side of the texture the scan's colours are baked into (default {TEXTURE_SIZE}; 0: none)"
IMPORT_TEXTURE_HELP = (
    f"texels per side of the texture a mesh's vertex colours are baked into (default {TEXTURE_SIZE}; 0: none, "
    "they render grey); UV textures are kept"
)
COLOURS_HELP = (
    "a mesh's vertex colours are lit (photographs: a scan, a phone app, Replica; the renderer's lighting is undone as "
    "fuse does; default) or base (albedo colours, baked as they are)"
)


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser("scenes", parents=[common], help="build, import, scan, fuse, show and list scene bundles")
    verbs = p.add_subparsers(dest="scenes_verb", metavar="ACTION", required=True)
    late = action_parser()  # --data-root before or after the action word

    b = verbs.add_parser("build", parents=[late], help="generate a procedural home")
    b.add_argument(
        "--family",
        default="quantico",
        choices=scene_family_names(),
        help="scene family (default quantico; plugins add more)",
    )
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--name", default=None, help="bundle name (default: FAMILY-SEED)")
    b.add_argument("--overwrite", action="store_true", help="replace an existing bundle of that name")
    b.set_defaults(func=cmd_build)

    i = verbs.add_parser(
        "import",
        parents=[late],
        help="import a mesh (.glb/.gltf/.obj/.ply), a ROS map (.yaml) or a Gazebo world (.sdf/.world)",
    )
    i.add_argument("mesh", metavar="FILE", help="mesh file, map_server YAML or SDF world (chosen by suffix)")
    i.add_argument("--name", required=True)
    i.add_argument(
        "--up",
        default=None,
        choices=["y", "z", "auto"],
        help="a mesh's up axis (default z; habitat/glTF: y; auto: level it on its floor plane)",
    )
    i.add_argument("--scale", type=float, default=None, help="a mesh's factor to meters (default 1)")
    i.add_argument("--overwrite", action="store_true")
    i.add_argument(
        "--allow-missing-textures",
        action="store_true",
        help="import a .gltf whose texture files are missing, untextured (default: refused)",
    )
    i.add_argument(
        "--models",
        action="append",
        default=[],
        metavar="DIR",
        help="a world's model folders for model://NAME (repeatable; then $GAZEBO_MODEL_PATH)",
    )
    i.add_argument("--texture-size", type=int, default=None, metavar="PX", help=IMPORT_TEXTURE_HELP)
    i.add_argument("--colours", default=None, choices=COLOURS, help=COLOURS_HELP)
    i.set_defaults(func=cmd_import)

    s = verbs.add_parser("scan", parents=[late], help="render RGB-D sweeps of a scene, write COLMAP, fuse a twin")
    s.add_argument("name")
    s.add_argument("--out-name", default=None, help="twin bundle name (default: NAME-scan)")
    s.add_argument("--resolution", type=positive_int, default=128, help="scan image size in pixels")
    s.add_argument("--spacing", type=positive_float, default=1.2, help="meters between sweep positions")
    s.add_argument("--texture-size", type=int, default=TEXTURE_SIZE, metavar="PX", help=TEXTURE_HELP)
    s.add_argument(
        "--format",
        default="colmap",
        choices=list(WRITERS),
        help="the sequence format the sweeps are written in (default colmap)",
    )
    s.add_argument("--overwrite", action="store_true")
    s.set_defaults(func=cmd_scan)

    add_fuse_parser(verbs, late)

    sh = verbs.add_parser("show", parents=[late], help="top-down PNG of a scene's navigable map")
    sh.add_argument("name")
    sh.add_argument(
        "--out",
        default=None,
        type=new_output_file,
        help="PNG path of the top-down map (default, without --views: NAME-top.png in the current folder)",
    )
    sh.add_argument(
        "--views",
        default=None,
        metavar="PNG",
        type=new_output_file,
        help="render RGB and depth views into this PNG (the map too only with --out)",
    )
    sh.set_defaults(func=cmd_show)

    c = verbs.add_parser("compare", parents=[late], help="RGB error of scenes' views against a reference's")
    c.add_argument("reference", help="the scene whose poses and views are the reference (e.g. quantico-0)")
    c.add_argument("others", nargs="+", help="scenes to compare with it (e.g. its scanned twin)")
    c.add_argument("--size", type=int, default=64, help="view size in pixels (default 64)")
    c.add_argument(
        "--out",
        default=None,
        metavar="PNG",
        type=new_output_file,
        help="also write the views side by side into this PNG",
    )
    c.set_defaults(func=cmd_compare)

    ls = verbs.add_parser("list", parents=[late], help="table of scene bundles")
    ls.set_defaults(func=cmd_list)


def add_fuse_parser(verbs: argparse._SubParsersAction, late: argparse.ArgumentParser) -> None:
    """``scenes fuse DIR``: an RGB-D sequence in any known format (detected, or --format) into a levelled bundle."""
    from scene_import.level import UP_AXES
    from scene_import.sequences import SEQUENCE_FORMATS

    f = verbs.add_parser(
        "fuse", parents=[late], help="fuse an RGB-D sequence (COLMAP, TUM, 7-Scenes, Redwood, poses.txt) into a twin"
    )
    f.add_argument("scan_dir", metavar="DIR", help="the sequence's folder")
    f.add_argument("--name", required=True)
    f.add_argument(
        "--format", default=None, choices=SEQUENCE_FORMATS.names(), help="the sequence's format (default: detected)"
    )
    f.add_argument("--intrinsics", default=None, metavar="FILE", help="camera intrinsics (JSON, YAML or 3x3 text)")
    for k in ("fx", "fy", "cx", "cy"):
        f.add_argument(f"--{k}", type=positive_float, default=None, help=f"intrinsic {k} in pixels (all four)")
    f.add_argument(
        "--depth-scale", type=positive_float, default=None, help="depth units per metre (default: the format's)"
    )
    f.add_argument(
        "--every", type=positive_int, default=None, help="keep every N-th frame (default: keyframes by motion)"
    )
    f.add_argument(
        "--up",
        default="auto",
        choices=["auto", *UP_AXES],
        help="the scan's up axis (default auto: level it on its floor plane)",
    )
    f.add_argument("--voxel", type=positive_float, default=0.03, help="TSDF voxel size in meters")
    f.add_argument("--texture-size", type=int, default=TEXTURE_SIZE, metavar="PX", help=TEXTURE_HELP)
    f.add_argument("--estimate-poses", nargs="?", const=DEFAULT_METHOD, choices=METHODS, help=POSES_HELP)
    f.add_argument("--overwrite", action="store_true")
    f.set_defaults(func=cmd_fuse)


def describe(bundle: SceneBundle) -> str:
    m = bundle.meta
    lo, hi = m["bounds"]
    return (
        f"scene {m['name']}: {hi[0] - lo[0]:.1f} x {hi[1] - lo[1]:.1f} m, navigable {m['navigable_area_m2']:.1f} m^2 "
        f"({m['navmap']['islands']} island(s)), floor z={m['floor_z']:.2f} m -> {bundle.path}"
    )


def guard_overwrite(args: argparse.Namespace, name: str, source: dict | None = None) -> None:
    """``--overwrite`` never replaces a scene holding a benchmark's held-out episodes, except to rebuild it from
    the ``source`` it was made from (which keeps them)."""
    if args.overwrite:
        check_scene_replaceable(name, args.data_root, source)


def cmd_build(args: argparse.Namespace) -> int:
    writable_data_root(args.data_root)
    guard_overwrite(args, args.name or f"{args.family}-{args.seed}", {"family": args.family, "seed": args.seed})
    print(describe(build_family_scene(args.family, args.seed, args.name, args.data_root, args.overwrite)))
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    opts = ImportOptions(args.up, args.scale, args.models, args.allow_missing_textures, args.texture_size, args.colours)
    if args.overwrite:
        if source_kind(args.mesh) == "mesh":
            size = TEXTURE_SIZE if args.texture_size is None else args.texture_size
            source = reimport_source(args.mesh, args.name, args.up or "z", args.scale or 1.0, size, args.data_root)
        else:
            source = {"sha256": sha256_file(existing_file(args.mesh, "file to import")), "up": "z", "scale": 1.0}
        guard_overwrite(args, args.name, source)
    bundle = import_scene(args.mesh, args.name, opts, args.data_root, args.overwrite)
    missing = bundle.meta["source"].get("missing_textures")
    if missing:
        print(f"warning: imported without the missing texture file(s) {', '.join(missing)}", file=sys.stderr)
    print(describe(bundle))
    texture = bundle.meta["source"].get("texture")  # meshes only: maps and worlds carry their own textures
    if texture:
        print(f"colour: {texture['message']}")
    return 0


def cmd_scan(args: argparse.Namespace) -> int:
    from scene_import.scan import scan_bundle

    src = SceneBundle.load(args.name, args.data_root)
    guard_overwrite(args, args.out_name or f"{src.name}-scan")
    twin = scan_bundle(
        src,
        args.out_name,
        args.data_root,
        args.resolution,
        args.resolution,
        args.spacing,
        args.overwrite,
        args.texture_size,
        fmt=args.format,
    )
    print(f"RGB-D frames ({args.format}): {src.path / 'scan'}")
    print(describe(twin))
    print(f"colour: {twin.meta['source']['texture']['message']}")
    return 0


def cmd_fuse(args: argparse.Namespace) -> int:
    from scene_import.pose_estimation import pose_estimator
    from scene_import.scan import fuse_scan
    from scene_import.sequences import ReadOptions

    folder = Path(args.scan_dir)
    if not folder.is_dir():
        raise AstarNavError(f"scan folder not found: {folder}")
    guard_overwrite(args, args.name)
    options = ReadOptions(
        intrinsics=Path(args.intrinsics) if args.intrinsics else None,
        fx=args.fx,
        fy=args.fy,
        cx=args.cx,
        cy=args.cy,
        depth_scale=args.depth_scale,
        every=args.every,
        require_poses=not args.estimate_poses,
    )
    bundle = fuse_scan(
        folder,
        args.name,
        args.data_root,
        args.voxel,
        args.overwrite,
        texture_size=args.texture_size,
        fmt=args.format,
        options=options,
        up=args.up,
        estimate_poses=pose_estimator(args.estimate_poses) if args.estimate_poses else None,
    )
    src = bundle.meta["source"]
    lev = src["levelling"]
    print(f"read {src['frames']} {src['format']} frames; levelled: {lev['method']} (tilt {lev['tilt_deg']:.1f} deg)")
    for note in src.get("notes", []):
        print(f"note: {note}")
    print(describe(bundle))
    print(f"colour: {src['texture']['message']}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from scene_import.compare import compare_views, save_comparison

    ref = SceneBundle.load(args.reference, args.data_root)
    others = [SceneBundle.load(name, args.data_root) for name in args.others]
    cmp = compare_views(ref, others, size=args.size)
    for b in others:
        print(
            f"{b.name}: RGB mean absolute error {cmp.mae(b.name):.1f} (0-255) against {ref.name},"
            f" {len(cmp.poses)} views"
        )
    if args.out:
        print(f"wrote {save_comparison(cmp, ref.name, Path(args.out))}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from scene_import.topdown import save_topdown

    bundle = SceneBundle.load(args.name, args.data_root)
    out = args.out
    if out is None and not args.views:  # the default map, never over a file already there
        try:
            out = new_output_file(f"{bundle.name}-top.png")
        except argparse.ArgumentTypeError as exc:
            raise AstarNavError(f"{exc} (or give --out)") from None
    if out is not None:
        title = f"{bundle.name}: {bundle.meta['navigable_area_m2']:.1f} m^2 navigable"
        print(f"wrote {save_topdown(bundle.navmap, out, title)}")
    if args.views:
        from scene_import.topdown import save_views

        print(f"wrote {save_views(bundle, Path(args.views))}")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from rich.table import Table

    from benchmark.console import console

    folder = scenes_dir(args.data_root)
    names = list_scene_names(folder)
    if not names:
        print(f"no scenes in {folder} (make one: benchmark scenes build --family quantico --seed 0)")
        return 0
    table = Table(title=f"scenes in {folder}")
    for col in ("name", "source", "area m^2", "size m", "islands", "rooms"):
        table.add_column(col)
    for name in names:
        try:
            m = SceneBundle.load_dir(folder / name).meta
        except AstarNavError as exc:
            table.add_row(name, f"[red]broken: {exc}[/red]", "", "", "", "")
            continue
        src = m["source"]
        kind = f"{src['kind']} {src.get('family', '')}{'-' + str(src['seed']) if 'seed' in src else ''}".strip()
        if src["kind"] != "procedural":
            kind = f"{src['kind']} {Path(src.get('path', '')).name}"
        lo, hi = m["bounds"]
        table.add_row(
            name,
            kind,
            f"{m['navigable_area_m2']:.1f}",
            f"{hi[0] - lo[0]:.1f} x {hi[1] - lo[1]:.1f}",
            str(m["navmap"]["islands"]),
            str(len(m["layout"]["rooms"])) if m.get("layout") else "",  # `scenes stats` segments the others
        )
    console().print(table)
    return 0
