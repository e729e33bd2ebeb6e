"""Colour and depth images in two folders (``rgb/``|``color/``|``image/``|``images/`` and ``depth/``), paired."""

from __future__ import annotations

from pathlib import Path

from ..errors import SceneError

COLOR_DIRS = ("rgb", "color", "image", "images")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def color_dir(folder: Path) -> Path | None:
    """The first colour folder present, None where none is."""
    return next((folder / d for d in COLOR_DIRS if (folder / d).is_dir()), None)


def has_image_folders(folder: Path) -> bool:
    return (folder / "depth").is_dir() and color_dir(folder) is not None


def images_in(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())


def paired_images(folder: Path) -> list[tuple[str, Path, Path]]:
    """(name, colour, depth) per frame, sorted by name: paired by file stem where both folders use the same
    stems, else by sorted order; SceneError naming the first frame one folder lacks."""
    colors_at = color_dir(folder)
    if colors_at is None or not (folder / "depth").is_dir():
        raise SceneError(f"{folder}: expected a depth/ folder and one of {', '.join(d + '/' for d in COLOR_DIRS)}")
    colors, depths = images_in(colors_at), images_in(folder / "depth")
    by_stem = {p.stem: p for p in colors}
    depth_stems = {p.stem: p for p in depths}
    if set(by_stem) == set(depth_stems):
        return [(s, by_stem[s], depth_stems[s]) for s in sorted(by_stem)]
    if len(colors) == len(depths):
        return [(d.stem, c, d) for c, d in zip(colors, depths, strict=True)]
    extra = sorted(set(by_stem) ^ set(depth_stems))[0]
    lacking = (folder / "depth") if extra in by_stem else colors_at
    raise SceneError(
        f"{lacking}: no image for frame {extra} ({len(colors)} colour images in {colors_at.name}/, {len(depths)} "
        "depth images in depth/): every frame needs both"
    )
