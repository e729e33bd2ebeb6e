"""PointNav episodes: sampling on a navmap, and Habitat ``pointnav_v1`` JSON(.gz) import/export.

Frames: ours is z-up (x, y on the floor); Habitat's is y-up with -z forward. Positions convert as
``habitat (x, y, z) = (x_ours, z_ours, -y_ours)``; ``start_rotation`` is Habitat's [x, y, z, w] quaternion
about +y by ``theta``, and our yaw (from +x, counter-clockwise) is ``theta + pi / 2``.
"""

from __future__ import annotations

import gzip
import json
import math
import zlib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
from tqdm import tqdm

from astarnav_core.atomic import atomic_file
from astarnav_core.paths import existing_file
from scene_import import DistanceField, SceneBundle

from .errors import TaskError
from .metrics import SUCCESS_DISTANCE
from .snap import SNAP_TOLERANCE, SnapReport

SPLITS = ("train", "val", "test")
MIN_GEODESIC = 1.0  # meters, Habitat's lower bound
STARTS_PER_GOAL = 64  # candidate starts tried per goal distance field
MAX_EPISODES = 20_000  # per file made or imported (``--max-episodes`` raises it); larger is most likely a typo
FLOOR_TOLERANCE = 0.5  # meters: a start or goal farther above or below the scene's floor is on another storey


@dataclass(frozen=True)
class EpisodeRules:
    """How a home's episodes are drawn (every split alike): Habitat's PointNav rules unless the scene's
    ``scene.json`` has ``episode_rules`` (the Gibson-scale families ask for long, winding episodes).

    An episode has a geodesic distance in ``[min_geodesic, max_geodesic]`` m (the upper end scaled down to 0.8 x
    the home's diagonal), and geodesic / straight-line distance >= ``min_ratio``, except for a fraction
    ``keep_easy`` of the pairs below it, which are kept anyway.
    """

    min_geodesic: float = MIN_GEODESIC
    max_geodesic: float = 30.0
    min_ratio: float = 1.1
    keep_easy: float = 0.05

    def __post_init__(self) -> None:
        values = asdict(self)
        bad = [k for k, v in values.items() if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0)]
        if bad or self.min_geodesic < MIN_GEODESIC or self.max_geodesic <= self.min_geodesic:
            raise TaskError(
                f"episode rules {values}: distances are finite meters with {MIN_GEODESIC:g} <= min_geodesic < "
                "max_geodesic, min_ratio >= 1 and keep_easy in [0, 1]"
            )
        if self.min_ratio < 1 or self.keep_easy > 1:
            raise TaskError(f"episode rules {values}: min_ratio must be >= 1 and keep_easy in [0, 1]")

    @classmethod
    def of(cls, bundle: SceneBundle) -> EpisodeRules:
        """The scene's rules (``scene.json`` ``episode_rules``), Habitat's where it names none."""
        given = bundle.meta.get("episode_rules") or {}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(given) - known) if isinstance(given, dict) else ["(not an object)"]
        if unknown:
            raise TaskError(
                f"scene {bundle.name!r}: episode_rules has unknown keys {unknown}; known: {', '.join(sorted(known))}"
            )
        return cls(**given)


@dataclass
class Episode:
    """One start/goal pair in our (z-up) frame."""

    episode_id: str
    scene: str
    start_xy: np.ndarray
    start_yaw: float
    goal_xy: np.ndarray
    geodesic_distance: float
    floor_z: float = 0.0
    radius: float = SUCCESS_DISTANCE
    scene_sha256: str = ""
    info: dict = field(default_factory=dict)
    goal_z: float | None = None  # the goal's height when a file gives one (ours: the floor, ``floor_z``)

    def to_habitat(self) -> dict:
        """The episode as a Habitat ``pointnav_v1`` record."""
        theta = self.start_yaw - math.pi / 2
        info = dict(self.info)
        info["geodesic_distance"] = float(self.geodesic_distance)
        if self.scene_sha256:
            info["scene_sha256"] = self.scene_sha256
        return {
            "episode_id": self.episode_id,
            "scene_id": f"scenes/{self.scene}/mesh.glb",
            "start_position": to_habitat_xyz(self.start_xy, self.floor_z),
            "start_rotation": [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)],
            "goals": [{"position": to_habitat_xyz(self.goal_xy, self.goal_height), "radius": self.radius}],
            "info": info,
        }

    @property
    def goal_height(self) -> float:
        return self.floor_z if self.goal_z is None else self.goal_z

    def is_finite(self) -> bool:
        """Whether every coordinate (start, goal, heights, yaw) is a finite number."""
        values = [*self.start_xy, *self.goal_xy, self.floor_z, self.goal_height, self.start_yaw]
        return bool(np.isfinite(np.asarray(values, dtype=np.float64)).all())

    @classmethod
    def from_habitat(cls, rec: dict) -> Episode:
        """Parse a Habitat ``pointnav_v1`` record (KeyError/TypeError/ValueError on a malformed one)."""
        sx, sy, sz = (float(v) for v in rec["start_position"])
        gx, gy, gz = (float(v) for v in rec["goals"][-1]["position"])
        qx, qy, qz, qw = (float(v) for v in rec["start_rotation"])
        theta = 2.0 * math.atan2(qy, qw)
        info = dict(rec.get("info") or {})
        radius = rec["goals"][-1].get("radius")
        return cls(
            episode_id=str(rec["episode_id"]),
            scene=scene_name_from_id(str(rec["scene_id"])),
            start_xy=np.array([sx, -sz]),
            start_yaw=wrap_angle(theta + math.pi / 2),
            goal_xy=np.array([gx, -gz]),
            geodesic_distance=float(info.pop("geodesic_distance", float("nan"))),
            floor_z=sy,
            radius=float(radius) if radius is not None else SUCCESS_DISTANCE,
            scene_sha256=str(info.pop("scene_sha256", "")),
            info=info,
            goal_z=gy,
        )


def to_habitat_xyz(xy: np.ndarray, z: float) -> list[float]:
    return [float(xy[0]), float(z), float(-xy[1])]


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi)."""
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def scene_name_from_id(scene_id: str) -> str:
    """Our bundle name for a scene_id: ``scenes/<name>/mesh.glb`` or the file stem (Habitat datasets)."""
    p = Path(scene_id)
    if p.name == "mesh.glb" and p.parent.name:
        return p.parent.name
    return p.name.split(".")[0]


def geodesic_range(bundle: SceneBundle, rules: EpisodeRules | None = None) -> tuple[float, float]:
    """The rules' geodesic range (Habitat's [1, 30] m), the upper end scaled to 0.8 x the home's diagonal."""
    rules = rules or EpisodeRules.of(bundle)
    bounds = np.asarray(bundle.meta["bounds"], dtype=np.float64)
    diag = float(np.linalg.norm(bounds[1, :2] - bounds[0, :2]))
    return rules.min_geodesic, max(rules.min_geodesic + 0.5, min(rules.max_geodesic, 0.8 * diag))


def split_rng(split: str, seed: int) -> np.random.Generator:
    """One independent random stream per (seed, split), so test episodes never repeat train ones."""
    if split not in SPLITS:
        raise TaskError(f"unknown split {split!r}: use one of {', '.join(SPLITS)}")
    return np.random.default_rng(np.random.SeedSequence([int(seed), SPLITS.index(split), 0x9E3779B9]))


def check_episode_count(n: int, cap: int = MAX_EPISODES, option: str = "-n/--num") -> None:
    """Refuse fewer than 1 or more than ``cap`` episodes (a typo such as 10000000 would run for days)."""
    if n < 1:
        raise TaskError(f"{option}: the number of episodes must be at least 1, got {n}")
    if n > cap:
        raise TaskError(
            f"{option}: {n} episodes is above the cap of {cap} (each is sampled or checked with its own "
            f"distance field, so {n} take about {n / cap:.0f}x as long as {cap}); pass --max-episodes {n} "
            "to allow it (a progress bar shows the time left)"
        )


def make_episodes(bundle: SceneBundle, split: str, n: int, seed: int = 0, progress: bool = False) -> list[Episode]:
    """``n`` episodes on the home's largest island by the scene's ``EpisodeRules``, deterministic by (seed, split)."""
    if n < 1:
        raise TaskError(f"number of episodes must be >= 1, got {n}")
    rng = split_rng(split, seed)
    nav = bundle.navmap
    rules = EpisodeRules.of(bundle)
    lo, hi = geodesic_range(bundle, rules)
    episodes: list[Episode] = []
    tries = 0
    bar = tqdm(total=n, desc=f"episodes {bundle.name}/{split}", disable=not progress, unit="ep")
    while len(episodes) < n:
        tries += 1
        if tries > 50 * n + 200:
            raise TaskError(
                f"scene {bundle.name!r}: could not sample episodes with geodesic in [{lo:g}, {hi:.1f}] m and "
                f"geodesic / straight-line >= {rules.min_ratio:g} ({tries - 1} goals tried): relax its episode_rules"
            )
        goal = nav.sample_free(rng, 1, island=nav.largest_island)[0]
        field_ = DistanceField(nav, goal)
        starts = nav.sample_free(rng, STARTS_PER_GOAL, island=nav.largest_island)
        geo = field_(starts)
        euc = np.linalg.norm(starts - goal, axis=-1)
        ok = np.isfinite(geo) & (geo >= lo) & (geo <= hi)
        hard = geo / np.maximum(euc, 1e-9) >= rules.min_ratio
        ok &= hard | (rng.random(len(starts)) < rules.keep_easy)
        if not ok.any():
            continue
        k = int(rng.choice(np.nonzero(ok)[0]))
        episodes.append(
            Episode(
                episode_id=str(len(episodes)),
                scene=bundle.name,
                start_xy=starts[k],
                start_yaw=float(rng.uniform(-math.pi, math.pi)),
                goal_xy=goal,
                geodesic_distance=float(geo[k]),
                floor_z=nav.floor_z,
                scene_sha256=bundle.sha256,
                info={"euclidean_distance": float(euc[k]), "split": split, "seed": int(seed)},
            )
        )
        bar.update(1)
    bar.close()
    return episodes


def save_episodes(path: str | Path, episodes: list[Episode]) -> Path:
    """Write episodes atomically as Habitat ``pointnav_v1`` JSON (gzip if the name ends in .gz)."""
    path = Path(path)
    text = json.dumps({"episodes": [e.to_habitat() for e in episodes]})
    with atomic_file(path, "wb") as fh:
        data = text.encode()
        fh.write(gzip.compress(data, mtime=0) if path.suffix == ".gz" else data)
    return path


def load_episodes(
    path: str | Path, bundle: SceneBundle | None = None, snap_tolerance: float = SNAP_TOLERANCE
) -> list[Episode]:
    """Read a ``pointnav_v1`` JSON(.gz) file; with ``bundle``, check the scene and the points (see import_episodes)."""
    if bundle is None:
        return read_episodes(path)
    return import_episodes(path, bundle, snap_tolerance)[0]


def import_episodes(
    path: str | Path,
    bundle: SceneBundle,
    snap_tolerance: float = SNAP_TOLERANCE,
    max_episodes: int | None = None,
    progress: bool = False,
) -> tuple[list[Episode], SnapReport]:
    """Episodes of a file checked against ``bundle``: finite coordinates, its scene, starts and goals on the
    scene's floor (within ``FLOOR_TOLERANCE``) and on the navigable map (one off it by at most ``snap_tolerance``
    m snaps to the nearest free cell, its geodesic distance measured again; farther, the episode is refused by
    id), start and goal on one island. With ``max_episodes``, a larger file is refused before any check."""
    if not (math.isfinite(snap_tolerance) and snap_tolerance >= 0):
        raise TaskError(f"snap tolerance must be a distance >= 0 m, got {snap_tolerance}")
    episodes = read_episodes(path, max_episodes)
    check_coordinates(Path(path), episodes, bundle)
    report = SnapReport(len(episodes), snap_tolerance)
    for ep in tqdm(episodes, desc=f"checking episodes on {bundle.name}", unit="ep", disable=not progress):
        check_scene(Path(path), ep, bundle)
        moved = False
        for what in ("start", "goal"):
            xy, dist = bundle.navmap.nearest_free(getattr(ep, f"{what}_xy"), snap_tolerance)
            if dist > snap_tolerance:
                raise TaskError(
                    f"{path}: episode {ep.episode_id}: {what} {np.round(getattr(ep, f'{what}_xy'), 3).tolist()} is "
                    f"off the navigable map of scene {bundle.name!r} by {dist:.2f} m (snap tolerance "
                    f"{snap_tolerance:g} m)"
                )
            if dist > 0:
                setattr(ep, f"{what}_xy", xy)
                report.add(ep.episode_id, what, dist)
                moved = True
        check_island(Path(path), ep, bundle)
        if moved:
            ep.info["snapped_m"] = report.snapped[ep.episode_id]
            ep.info.setdefault("source_geodesic_distance", ep.geodesic_distance)
            ep.geodesic_distance = float(DistanceField(bundle.navmap, ep.goal_xy)(ep.start_xy))
    return episodes, report


def read_episodes(path: str | Path, max_episodes: int | None = None) -> list[Episode]:
    """Parse a ``pointnav_v1`` JSON(.gz) file (ours or Habitat's), checking nothing against a scene; a file of
    more than ``max_episodes`` is refused before its records are parsed."""
    path = existing_file(path, "episodes file")
    try:
        raw = path.read_bytes()
        text = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
        doc = json.loads(text)
    except (OSError, EOFError, zlib.error, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise TaskError(f"{path}: malformed episodes file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        raise TaskError(f"{path}: malformed episodes file (expected an object with an 'episodes' list)")
    if max_episodes is not None and len(doc["episodes"]) > max_episodes:
        check_episode_count(len(doc["episodes"]), max_episodes, str(path))
    episodes = []
    for i, rec in enumerate(doc["episodes"]):
        try:
            episodes.append(Episode.from_habitat(rec))
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise TaskError(f"{path}: malformed episode #{i} ({type(exc).__name__}: {exc})") from exc
    if not episodes:
        raise TaskError(f"{path}: the episodes file holds no episodes")
    return episodes


def check_coordinates(path: Path, episodes: list[Episode], bundle: SceneBundle) -> None:
    """Refuse non-finite coordinates, and starts or goals off the scene's floor (another storey), with counts."""
    bad = [ep.episode_id for ep in episodes if not ep.is_finite()]
    if bad:
        raise TaskError(
            f"{path}: {len(bad)} of {len(episodes)} episodes have coordinates that are not finite (NaN or inf; "
            f"episode ids {', '.join(bad[:5])}{', ...' if len(bad) > 5 else ''}): fix or drop them"
        )
    floor = float(bundle.navmap.floor_z)
    off = [(ep, z - floor) for ep in episodes for z in (ep.floor_z, ep.goal_height) if abs(z - floor) > FLOOR_TOLERANCE]
    if off:
        ep, dz = off[0]
        n = len({e.episode_id for e, _ in off})
        raise TaskError(
            f"{path}: {n} of {len(episodes)} episodes start or end off the floor of scene {bundle.name!r} "
            f"(z = {floor:.2f} m, tolerance {FLOOR_TOLERANCE:g} m): episode {ep.episode_id} is {dz:+.2f} m from it "
            "(another storey?); use the scene of that storey"
        )


def check_scene(path: Path, ep: Episode, bundle: SceneBundle) -> None:
    """Raise TaskError if ``ep`` belongs to another scene."""
    source_stem = Path(str(bundle.meta.get("source", {}).get("path", ""))).name.split(".")[0]
    if ep.scene_sha256:
        other = ep.scene_sha256 != bundle.sha256
    else:
        other = ep.scene not in (bundle.name, source_stem)
    if other:
        raise TaskError(
            f"{path}: episode {ep.episode_id} is for scene {ep.scene!r}"
            f"{' (mesh sha256 ' + ep.scene_sha256[:12] + ')' if ep.scene_sha256 else ''}, not {bundle.name!r}"
        )


def check_island(path: Path, ep: Episode, bundle: SceneBundle) -> None:
    """Raise TaskError if the start and goal of ``ep`` (both on free cells) lie on different islands."""
    nav = bundle.navmap
    if nav.island_at(ep.start_xy) != nav.island_at(ep.goal_xy):
        raise TaskError(f"{path}: episode {ep.episode_id}: start and goal lie on different islands")


def default_episodes_path(bundle: SceneBundle, split: str) -> Path:
    """Where ``benchmark episodes make`` writes a split: ``<bundle>/episodes/<split>.json.gz``."""
    return bundle.path / "episodes" / f"{split}.json.gz"
