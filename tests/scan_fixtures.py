"""Session fixtures for scan tests: a small two-room home and one shared SAPIEN render of RGB-D sweeps of it."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from scene_import.bundle import SceneBundle, write_bundle
from scene_import.sequences.writers import RenderedFrame, write_sequence
from tests.scene_fixtures import two_rooms

SCAN_PX = 48
SCAN_SPACING = 2.0  # metres between sweep points: 72 frames of the 6 x 3 m home


@pytest.fixture(scope="session")
def scan_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("scan-data")


@pytest.fixture(scope="session")
def scan_home(scan_root) -> SceneBundle:
    return write_bundle("two-rooms", two_rooms(1.0), {"kind": "test"}, scan_root)


@pytest.fixture(scope="session")
def scan_frames(scan_home) -> list[RenderedFrame]:
    """Sweeps of ``scan_home`` rendered for real with SAPIEN at 48 px (12 yaws x 2 pitches per point)."""
    from scene_import.scan import render_scan

    return list(render_scan(scan_home, SCAN_PX, SCAN_PX, SCAN_SPACING))


def written(frames: list[RenderedFrame], folder: Path, fmt: str, **kw) -> Path:
    """``frames`` written as a ``fmt`` sequence in a fresh ``folder``."""
    shutil.rmtree(folder, ignore_errors=True)
    return write_sequence(frames, folder, fmt, **kw)


def tilted(frames: list[RenderedFrame], degrees: float, axis: tuple[float, float, float]) -> list[RenderedFrame]:
    """The frames with their world turned by ``degrees`` about ``axis`` (through the origin): a tilted scan."""
    from scipy.spatial.transform import Rotation

    turn = np.eye(4)
    turn[:3, :3] = Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis) / np.linalg.norm(axis)).as_matrix()
    return [RenderedFrame(f.rgb, f.depth, f.K, turn @ f.pose) for f in frames]
