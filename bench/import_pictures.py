"""The pictures of docs/imports.md's "Robot maps" and "Gazebo worlds": the tests' floor plan and lab world,
imported as a user would (``benchmark scenes import``), then drawn top-down and rendered in SAPIEN.

    python bench/import_pictures.py [--out docs/img] [--size 96]

Writes ``ros-map-top.png``, ``ros-map-views.png``, ``gazebo-world-top.png`` and ``gazebo-world-views.png``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from anywhere: the fixtures live in tests/

from astarnav_core.atomic import atomic_file  # noqa: E402
from benchmark.cli import main as cli_main  # noqa: E402
from scene_import import SceneBundle  # noqa: E402
from scene_import.topdown import save_topdown, save_views  # noqa: E402
from tests.world_fixtures import CRATE_AT, DOOR_AB, cell_box_m, write_floor_plan, write_world  # noqa: E402


def small_png(path: Path) -> Path:
    """Rewrite a PNG with a 256-colour palette (a third of the size, the same picture to the eye)."""
    with Image.open(path) as img:
        small = img.convert("RGB").quantize(256)
    with atomic_file(path) as fh:
        small.save(fh, format="PNG", optimize=True)
    return path


def picture_pair(bundle: SceneBundle, out: Path, stem: str, size: int, look_at: np.ndarray | None) -> None:
    """The top-down map (as ``scenes show`` draws it) and four RGB-D views of one bundle."""
    title = f"{bundle.name}: {bundle.meta['navigable_area_m2']:.1f} m^2 navigable"
    print(f"wrote {small_png(save_topdown(bundle.navmap, out / f'{stem}-top.png', title))}")
    views = save_views(bundle, out / f"{stem}-views.png", n=4, size=size, look_at=look_at)
    print(f"wrote {small_png(views)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"))
    parser.add_argument("--size", type=int, default=96, help="view size in pixels")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="import-pictures-") as tmp:
        folder = Path(tmp)
        root = ["--data-root", str(folder / "data")]
        plan = write_floor_plan(folder / "map")
        world = write_world(folder / "world")
        assert cli_main(["scenes", "import", str(plan), "--name", "floor-plan", *root]) == 0
        models = ["--models", str(folder / "world" / "models")]
        assert cli_main(["scenes", "import", str(world), "--name", "gazebo-lab", *models, *root]) == 0
        door = np.reshape(cell_box_m(DOOR_AB), (2, 2)).mean(axis=1)  # the views look towards the door
        picture_pair(SceneBundle.load("floor-plan", root[1]), args.out, "ros-map", args.size, door)
        lab = SceneBundle.load("gazebo-lab", root[1])
        picture_pair(lab, args.out, "gazebo-world", args.size, np.array([CRATE_AT[0] - 0.5, 0.8]))


if __name__ == "__main__":
    main()
