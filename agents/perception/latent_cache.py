"""Latent observation cache: a frozen VAE's posterior (mu, log sigma^2) rendered and encoded once per lattice pose.

With a frozen VAE in a static scene the policy's visual observation is a function of the pose, so training can
read it from a table instead of rendering (as Matterport3D / R2R agents train on precomputed per-viewpoint
features). The table lives beside the VAE checkpoint (``<bundle>/vae/<vae>.latents/``), is keyed by the VAE file's
sha256, the scene's sha256 and the lattice, is built chunk by chunk with a progress bar (a killed build resumes at
its last chunk), and is written atomically with a crc32 per 4 MiB of its data, verified on every open (a table
zeroed or edited in place is refused, naming the file). Sampled z (the paper's choice) is drawn fresh from
(mu, log sigma^2) at every step; evaluation and the leaderboard keep rendering for real. ``open_cache(...,
mmap=True)`` memory-maps the table read-only instead of reading it, ``readonly=True`` also never builds it (the
ranks of a distributed run share one copy in the page cache; rank 0 builds it first).
"""

from __future__ import annotations

import json
import shutil
import time
import warnings
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from astarnav_core.atomic import atomic_file, write_json
from scene_import.bundle import SceneBundle, sha256_file
from scene_import.sapien_scene import SweepViewer

from .encoder import TwinEncoder
from .errors import PerceptionError
from .lattice import Lattice, LatticeSpec

CACHE_FORMAT = "astarnav-latent-cache/1"
CHECKSUM_CHUNK_BYTES = 4 * 2**20  # crc32 per 4 MiB of table data: a corrupt range is found and named
REBUILD = "rebuild it with `benchmark run ... --rebuild-cache` (the run's own options)"
CHUNK_NODES = 128  # nodes rendered and encoded per resumable chunk (4 608 views)
ENCODE_BATCH = 576
PARTS = ("mu_rgb", "logvar_rgb", "mu_depth", "logvar_depth")


class LatentCacheMismatch(PerceptionError):
    """A cache on disk was built for another VAE, scene or lattice."""


def cache_dir(vae_file: Path) -> Path:
    """Where the cache of a VAE checkpoint lives: beside it, ``<name>.latents``."""
    vae_file = Path(vae_file)
    return vae_file.with_name(f"{vae_file.stem}.latents")


def cache_key(bundle: SceneBundle, vae_file: Path, encoder: TwinEncoder, spec: LatticeSpec) -> dict[str, Any]:
    """What a cache must match to be used: format, VAE file hash, scene hash, lattice, resolution and Nz."""
    return {
        "format": CACHE_FORMAT,
        "vae_sha256": sha256_file(Path(vae_file)),
        "scene_sha256": bundle.sha256,
        "lattice": spec.to_dict(),
        "width": int(encoder.config.width),
        "nz": int(encoder.nz),
    }


def table_checksums(table: np.ndarray) -> list[int]:
    """crc32 of each ``CHECKSUM_CHUNK_BYTES`` of the table's data (a memory map is read once, page by page)."""
    data = memoryview(np.ascontiguousarray(table).reshape(-1).view(np.uint8))
    return [zlib.crc32(data[i : i + CHECKSUM_CHUNK_BYTES]) for i in range(0, len(data), CHECKSUM_CHUNK_BYTES)]


def verify_table(table: np.ndarray, checksum: dict[str, Any] | None, file: Path) -> None:
    """Refuse a table whose data differs from the checksums written at build (zeroed or edited in place)."""
    if not checksum:
        warnings.warn(
            f"latent cache {file} has no checksums (built by an older version): its data cannot be verified; {REBUILD}",
            stacklevel=3,
        )
        return
    if checksum.get("algorithm") != "crc32" or checksum.get("chunk_bytes") != CHECKSUM_CHUNK_BYTES:
        raise LatentCacheMismatch(f"latent cache {file}: unknown checksum scheme {checksum!r}; {REBUILD}")
    found, want = table_checksums(table), list(checksum.get("chunks", []))
    bad = next((k for k, (a, b) in enumerate(zip(found, want, strict=False)) if a != b), None)
    if bad is None and len(found) == len(want):
        return
    where = "its size" if bad is None else f"bytes {bad * CHECKSUM_CHUNK_BYTES}.. of its data"
    raise LatentCacheMismatch(
        f"latent cache {file} is corrupt: {where} differ from the checksums written when it was built; {REBUILD}"
    )


def describe_mismatch(found: dict[str, Any], want: dict[str, Any]) -> str:
    names = {
        "vae_sha256": "VAE",
        "scene_sha256": "scene",
        "lattice": "lattice",
        "width": "resolution",
        "nz": "Nz",
        "format": "format",
    }
    diffs = [
        f"{names.get(k, k)} ({str(found.get(k))[:24]} vs {str(want[k])[:24]})" for k in want if found.get(k) != want[k]
    ]
    return ", ".join(diffs)


class LatentCache:
    """The table (num_nodes, 36, 4, Nz) float16 and its lattice; ``lookup`` interpolates poses."""

    def __init__(self, lattice: Lattice, table: np.ndarray, key: dict[str, Any], path: Path | None = None) -> None:
        if table.shape[:3] != (lattice.num_nodes, lattice.spec.headings, len(PARTS)):
            raise PerceptionError(
                f"latent table {table.shape} does not fit the lattice "
                f"({lattice.num_nodes} nodes x {lattice.spec.headings} headings)"
            )
        self.lattice = lattice
        with warnings.catch_warnings():  # a read-only memory map: lookups only read it
            warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
            self.table = torch.from_numpy(np.ascontiguousarray(table))
        self.flat = self.table.reshape(-1, self.table.shape[2] * self.table.shape[3])  # a view: one row a pose
        self.key = key
        self.path = path

    @property
    def nz(self) -> int:
        return int(self.table.shape[-1])

    @property
    def device(self) -> torch.device:
        return self.table.device

    def to(self, device: torch.device | str) -> LatentCache:
        """This cache with its table on ``device`` (itself when it is there already); lookups run there."""
        device = torch.device(device)
        if device == self.table.device:
            return self
        moved = LatentCache.__new__(LatentCache)
        moved.lattice, moved.key, moved.path = self.lattice, self.key, self.path
        moved.table = self.table.to(device)
        moved.flat = moved.table.reshape(self.flat.shape)
        return moved

    @property
    def nbytes(self) -> int:
        return int(self.table.numel() * self.table.element_size())

    def lookup(self, xy: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
        """(N, 4, Nz) float32 (mu_rgb, logvar_rgb, mu_depth, logvar_depth) at poses (N, 2), (N,), on the table's
        device."""
        dev = self.table.device
        ids, heads, w = self.lattice.weights(xy.to(dev), yaw.to(dev))
        n, h = len(ids), self.lattice.spec.headings
        rows = self.flat.index_select(0, (ids[:, :, None] * h + heads[:, None, :]).reshape(-1))  # (N*8, 4*Nz)
        out = torch.bmm(w.reshape(n, 1, -1), rows.float().reshape(n, w.shape[1] * w.shape[2], -1))
        return out.reshape(n, len(PARTS), -1)

    # ---------------------------------------------------------------- on disk
    @classmethod
    def load(cls, folder: Path, lattice: Lattice, want: dict[str, Any], mmap: bool = False) -> LatentCache:
        """The cache in ``folder`` if it was built for ``want``; ``mmap``: memory-mapped read-only, not read."""
        meta_path = folder / "cache.json"
        try:
            found = json.loads(meta_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise LatentCacheMismatch(
                f"latent cache {folder}: unreadable cache.json ({exc}); rebuild it with --rebuild-cache"
            ) from exc
        diff = describe_mismatch(found.get("key", {}), want)
        if diff:
            raise LatentCacheMismatch(
                f"latent cache {folder} was built for another {diff}; rebuild it with --rebuild-cache"
            )
        try:
            table = np.load(folder / "latents.npy", allow_pickle=False, mmap_mode="r" if mmap else None)
        except (OSError, ValueError) as exc:
            raise LatentCacheMismatch(
                f"latent cache {folder}: unreadable latents.npy ({exc}); rebuild it with --rebuild-cache"
            ) from exc
        verify_table(table, found.get("checksum"), folder / "latents.npy")
        return cls(lattice, table, want, folder)


def _encode_chunk(encoder: TwinEncoder, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """(V, 4, Nz) float16 posteriors of V views, in batches."""
    out = []
    for k in range(0, len(rgb), ENCODE_BATCH):
        (mu_r, lv_r), (mu_d, lv_d) = encoder.encode_dist(rgb[k : k + ENCODE_BATCH], depth[k : k + ENCODE_BATCH])
        out.append(torch.stack([mu_r, lv_r, mu_d, lv_d], dim=1).to(torch.float16).cpu().numpy())  # (a GPU encoder)
    return np.concatenate(out)


def _render_chunk(viewer: SweepViewer, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every heading of every node: RGB (V, H, W, 3) and depth (V, H, W, 1), node-major."""
    sweeps = [viewer.sweep(xy) for xy in nodes]
    return np.concatenate([r for r, _ in sweeps]), np.concatenate([d for _, d in sweeps])


def build_cache(
    bundle: SceneBundle,
    vae_file: Path,
    encoder: TwinEncoder,
    lattice: Lattice,
    key: dict[str, Any],
    folder: Path,
    progress: bool = True,
) -> dict[str, Any]:
    """Render every lattice pose with the VAE's own camera and encode it; resumable by chunk; returns stats."""
    staging = folder.with_name(f".{folder.name}.build")
    build_meta = staging / "build.json"
    if staging.exists() and (not build_meta.is_file() or json.loads(build_meta.read_text()) != key):
        shutil.rmtree(staging)  # a build for another VAE, scene or lattice: start again
    staging.mkdir(parents=True, exist_ok=True)
    write_json(build_meta, key)
    width = int(encoder.config.width)
    n_chunks = -(-lattice.num_nodes // CHUNK_NODES)
    todo = [c for c in range(n_chunks) if not (staging / f"chunk_{c:05d}.npy").is_file()]
    nodes_of = lambda c: lattice.nodes_xy[c * CHUNK_NODES : (c + 1) * CHUNK_NODES]  # noqa: E731
    t0 = time.time()
    kept = lattice.num_poses - sum(len(nodes_of(c)) for c in todo) * lattice.spec.headings
    with (
        tqdm(
            total=lattice.num_poses, initial=kept, unit="pose", desc=f"latent cache {bundle.name}", disable=not progress
        ) as bar,
        ThreadPoolExecutor(1) as renderer,
    ):
        viewer = SweepViewer(bundle, lattice.yaws, width, width) if todo else None
        render = lambda c: _render_chunk(viewer, nodes_of(c))  # noqa: E731
        pending = renderer.submit(render, todo[0]) if todo else None
        for k, c in enumerate(todo):  # chunk c+1 renders while chunk c encodes
            rgb, depth = pending.result()
            if k + 1 < len(todo):
                pending = renderer.submit(render, todo[k + 1])
            latents = _encode_chunk(encoder, rgb, depth)
            with atomic_file(staging / f"chunk_{c:05d}.npy") as fh:
                np.save(fh, latents.reshape(len(nodes_of(c)), lattice.spec.headings, len(PARTS), -1))
            bar.update(len(nodes_of(c)) * lattice.spec.headings)
    table = np.concatenate([np.load(staging / f"chunk_{c:05d}.npy") for c in range(n_chunks)])
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_file(folder / "latents.npy") as fh:
        np.save(fh, table)
    stats = {
        "poses": lattice.num_poses,
        "nodes": lattice.num_nodes,
        "megabytes": round(table.nbytes / 2**20, 1),
        "build_seconds": round(time.time() - t0, 1),
    }
    checksum = {"algorithm": "crc32", "chunk_bytes": CHECKSUM_CHUNK_BYTES, "chunks": table_checksums(table)}
    write_json(folder / "cache.json", {"key": key, "stats": stats, "parts": list(PARTS), "checksum": checksum})
    shutil.rmtree(staging, ignore_errors=True)
    return stats


def open_cache(
    bundle: SceneBundle,
    vae_file: Path,
    encoder: TwinEncoder,
    spec: LatticeSpec | None = None,
    rebuild: bool = False,
    progress: bool = True,
    readonly: bool = False,
    mmap: bool = False,
    folder: Path | None = None,
) -> LatentCache:
    """The VAE's latent cache for ``bundle``: loaded, built when missing, refused when it does not match.

    ``rebuild`` replaces a mismatched (or any) cache; a half-built one resumes either way. ``mmap``: memory-map the
    table read-only instead of reading it; ``readonly``: that, and never build (a missing cache is an error).
    ``folder``: where the cache lives (default ``cache_dir(vae_file)``; a VAE of several homes has one per home).
    """
    spec = spec or LatticeSpec()
    lattice = Lattice(bundle.navmap, spec)
    key = cache_key(bundle, vae_file, encoder, spec)
    folder = Path(folder) if folder is not None else cache_dir(vae_file)
    if readonly:
        if not (folder / "cache.json").is_file():
            raise LatentCacheMismatch(f"latent cache {folder} is missing (it is built before training starts)")
        return LatentCache.load(folder, lattice, key, mmap=True)
    if (folder / "cache.json").is_file() and not rebuild:
        return LatentCache.load(folder, lattice, key, mmap=mmap)
    (folder / "cache.json").unlink(missing_ok=True)  # until the new table is whole, there is no cache
    build_cache(bundle, vae_file, encoder, lattice, key, folder, progress)
    return LatentCache.load(folder, lattice, key, mmap=mmap)
