"""View datasets: 36 RGB-D views (10 degree steps) at random navigable points, in npz shards per resolution.

Layout: ``<bundle>/vae/data_<W>px/manifest.json`` and ``shard_00000.npz`` ... Each shard holds
``rgb`` uint8 (V, W, W, 3), ``depth_mm`` uint16 (V, W, W), ``xy`` float32 (V, 2), ``yaw`` float32 (V,),
``point`` int32 (V,) (global point index). Shard k's points come from ``default_rng([seed, k])``, so
a collection resumes shard by shard and a larger ``points`` only adds shards.
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from astarnav_core.atomic import atomic_file, write_json
from scene_import.bundle import SceneBundle, sha256_file
from scene_import.sapien_scene import CAMERA_HEIGHT, MAX_DEPTH, BundleViewer

from .config import VIEWS_PER_POINT, YAW_STEP_DEG
from .errors import DatasetError

FORMAT_VERSION = 1
SHARD_POINTS = 64
HELD_OUT_EVERY = 10  # points whose index % 10 == 9 are held out for validation
MANIFEST_KEYS = ("scene_sha256", "width", "height", "seed", "points", "shard_points", "shards")


def dataset_dir(bundle: SceneBundle, width: int) -> Path:
    return bundle.path / "vae" / f"data_{width}px"


@dataclass
class ViewSet:
    """Views in memory: ``rgb`` uint8 (V, W, W, 3), ``depth`` float32 meters (V, W, W, 1), pose and point."""

    rgb: np.ndarray
    depth: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray
    point: np.ndarray

    def __len__(self) -> int:
        return len(self.rgb)

    def subset(self, mask: np.ndarray) -> ViewSet:
        return ViewSet(self.rgb[mask], self.depth[mask], self.xy[mask], self.yaw[mask], self.point[mask])

    def split(self) -> tuple[ViewSet, ViewSet]:
        """(train, held-out): whole points are held out, every ``HELD_OUT_EVERY``-th."""
        held = self.point % HELD_OUT_EVERY == HELD_OUT_EVERY - 1
        return self.subset(~held), self.subset(held)


def concat_views(sets: list[ViewSet]) -> ViewSet:
    """The union of several homes' views; each home's point indices are moved past the previous home's by a
    multiple of ``HELD_OUT_EVERY``, so every home holds out the same points as it does alone."""
    offset, points = 0, []
    for views in sets:
        points.append(views.point.astype(np.int64) + offset)
        top = int(views.point.max()) + 1 if len(views) else 0
        offset += -(-top // HELD_OUT_EVERY) * HELD_OUT_EVERY
    cat = lambda name: np.concatenate([getattr(v, name) for v in sets])  # noqa: E731
    return ViewSet(cat("rgb"), cat("depth"), cat("xy"), cat("yaw"), np.concatenate(points))


def points_of_shard(seed: int, k: int, n: int, bundle: SceneBundle) -> np.ndarray:
    """The ``n`` world xy points of shard ``k`` (on the largest island)."""
    rng = np.random.default_rng([seed, k])
    return bundle.navmap.sample_free(rng, n, island=bundle.navmap.largest_island)


def render_points(
    viewer: BundleViewer, points: np.ndarray, first_point: int, bar: tqdm | None = None
) -> dict[str, np.ndarray]:
    """36 views per point with a ``BundleViewer``, as a shard's arrays."""
    yaws = np.deg2rad(np.arange(VIEWS_PER_POINT) * YAW_STEP_DEG)
    rgb, depth, xy, yaw, idx = [], [], [], [], []
    for p, point in enumerate(points):
        for a in yaws:
            f = viewer.view(point, float(a))
            rgb.append(f.rgb)
            depth.append(np.round(f.depth[..., 0] * 1000.0).astype(np.uint16))
            xy.append(point)
            yaw.append(a)
            idx.append(first_point + p)
        if bar is not None:
            bar.update(1)
    return {
        "rgb": np.stack(rgb),
        "depth_mm": np.stack(depth),
        "xy": np.asarray(xy, np.float32),
        "yaw": np.asarray(yaw, np.float32),
        "point": np.asarray(idx, np.int32),
    }


def read_manifest(folder: Path) -> dict | None:
    path = folder / "manifest.json"
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
        if manifest.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"format_version {manifest.get('format_version')!r}, expected {FORMAT_VERSION}")
        missing = [k for k in MANIFEST_KEYS if k not in manifest]
        if missing:
            raise ValueError(f"no {', '.join(missing)}")
        return manifest
    except (json.JSONDecodeError, ValueError, AttributeError) as exc:
        raise DatasetError(f"{path}: corrupt dataset manifest ({exc})") from exc


def check_manifest(manifest: dict, bundle: SceneBundle, width: int, folder: Path) -> None:
    """Raise DatasetError when the dataset was collected from another scene or at another resolution."""
    where = folder / "manifest.json"
    if manifest.get("scene_sha256") != bundle.sha256:
        raise DatasetError(
            f"{where}: collected from another scene (mesh sha256 {str(manifest.get('scene_sha256'))[:12]}, "
            f"scene {bundle.name!r} has {bundle.sha256[:12]}); collect again with --overwrite"
        )
    if manifest.get("width") != width or manifest.get("height") != width:
        raise DatasetError(
            f"{where}: views are {manifest.get('width')}x{manifest.get('height')} px, not {width}x{width}"
        )


def collect(
    bundle: SceneBundle,
    width: int,
    points: int,
    seed: int = 0,
    overwrite: bool = False,
    progress: bool = True,
    shard_points: int = SHARD_POINTS,
) -> Path:
    """Render (or resume) a dataset of ``points`` x 36 views; returns its folder.

    Complete shards already on disk (same scene, resolution, seed, hash) are kept; each new shard is
    written atomically and the manifest updated after it, so an interrupted run loses at most one shard.
    """
    if points < 1 or shard_points < 1:
        raise DatasetError(f"points and shard_points must be >= 1, not {points} and {shard_points}")
    folder = dataset_dir(bundle, width)
    manifest = None if overwrite else read_manifest(folder)
    if manifest is not None:
        check_manifest(manifest, bundle, width, folder)
        if manifest.get("seed") != seed:
            raise DatasetError(
                f"{folder / 'manifest.json'}: collected with seed {manifest.get('seed')}, "
                f"not {seed}; pass --overwrite to start again"
            )
    same_split = manifest is not None and manifest.get("shard_points") == shard_points
    old_shards = manifest.get("shards", {}) if same_split else {}
    if overwrite and folder.exists():
        for f in folder.glob("shard_*.npz"):
            f.unlink()
    manifest = {
        "format_version": FORMAT_VERSION,
        "scene": bundle.name,
        "scene_sha256": bundle.sha256,
        "width": width,
        "height": width,
        "seed": seed,
        "points": points,
        "shard_points": shard_points,
        "views_per_point": VIEWS_PER_POINT,
        "yaw_step_deg": YAW_STEP_DEG,
        "camera_height": CAMERA_HEIGHT,
        "max_depth": MAX_DEPTH,
        "depth_unit": "mm",
        "shards": {},
    }
    n_shards = -(-points // shard_points)
    todo = []
    for k in range(n_shards):
        name, count = f"shard_{k:05d}.npz", min(shard_points, points - k * shard_points)
        old = old_shards.get(name)
        if (
            old
            and old.get("points") == count
            and (folder / name).is_file()
            and sha256_file(folder / name) == old.get("sha256")
        ):
            manifest["shards"][name] = old
        else:
            todo.append((k, name, count))
    write_json(folder / "manifest.json", manifest)
    for stale in set(p.name for p in folder.glob("shard_*.npz")) - {f"shard_{k:05d}.npz" for k in range(n_shards)}:
        (folder / stale).unlink()  # left by an earlier, larger collection
    if not todo:
        return folder
    viewer = BundleViewer(bundle, width, width)
    kept = points - sum(c for _, _, c in todo)
    with tqdm(
        total=points, initial=kept, unit="pt", desc=f"views {bundle.name} {width}px", disable=not progress
    ) as bar:
        for k, name, count in todo:
            arrays = render_points(viewer, points_of_shard(seed, k, count, bundle), k * shard_points, bar)
            buf = io.BytesIO()
            np.savez_compressed(buf, **arrays)
            data = buf.getvalue()
            with atomic_file(folder / name) as fh:
                fh.write(data)
            manifest["shards"][name] = {"points": count, "sha256": hashlib.sha256(data).hexdigest()}
            write_json(folder / "manifest.json", manifest)
    return folder


def load_views(bundle: SceneBundle, width: int) -> ViewSet:
    """All views of a complete dataset, checked against the scene, resolution and shard hashes."""
    folder = dataset_dir(bundle, width)
    manifest = read_manifest(folder)
    if manifest is None:
        raise DatasetError(
            f"no {width}px view dataset for scene {bundle.name!r} at {folder}; "
            f"run `benchmark vae collect --scene {bundle.name}` first"
        )
    check_manifest(manifest, bundle, width, folder)
    n_shards = -(-manifest["points"] // manifest["shard_points"])
    names = [f"shard_{k:05d}.npz" for k in range(n_shards)]
    missing = [n for n in names if n not in manifest["shards"]]
    if missing:
        raise DatasetError(
            f"{folder}: incomplete dataset ({len(missing)} of {n_shards} shards missing); "
            f"run `benchmark vae collect --scene {bundle.name}` again to resume"
        )
    parts = [read_shard(folder / n, manifest["shards"][n], width) for n in names]
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    depth = cat["depth_mm"].astype(np.float32)[..., None] / 1000.0
    return ViewSet(cat["rgb"], depth, cat["xy"], cat["yaw"], cat["point"])


def read_shard(path: Path, entry: dict, width: int) -> dict[str, np.ndarray]:
    """One shard's arrays; DatasetError naming the file if it is missing, altered or unreadable."""
    if not path.is_file():
        raise DatasetError(f"{path}: shard listed in the manifest is missing")
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != entry.get("sha256"):
        raise DatasetError(f"{path}: corrupt shard (sha256 differs from the manifest); collect again")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in ("rgb", "depth_mm", "xy", "yaw", "point")}
    except Exception as exc:
        raise DatasetError(f"{path}: corrupt shard ({type(exc).__name__}: {exc})") from exc
    views = entry["points"] * VIEWS_PER_POINT
    if arrays["rgb"].shape != (views, width, width, 3) or arrays["depth_mm"].shape != (views, width, width):
        raise DatasetError(f"{path}: corrupt shard (rgb {arrays['rgb'].shape}, expected {(views, width, width, 3)})")
    return arrays
