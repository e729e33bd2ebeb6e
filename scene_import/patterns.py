"""Procedural surface textures (wood, tiles, carpet, wallpaper, fabric) and boxes that carry them.

Each texture is a small RGB image (``TEXTURE_PX`` square) made with numpy from a seeded generator; a box gets
per-face UVs from its world coordinates, so a texture repeats every ``tile`` m on every face whatever the box's
size (glTF samplers repeat by default).
"""

from __future__ import annotations

import numpy as np
import trimesh
from PIL import Image
from scipy import ndimage

from .procedural import material

TEXTURE_PX = 256


def _image(rgb: np.ndarray) -> Image.Image:
    return Image.fromarray(np.clip(rgb * 255, 0, 255).astype(np.uint8))


def noise(rng: np.random.Generator, px: int, blur: float) -> np.ndarray:
    """Smooth noise in [-1, 1] of shape (px, px), wrapping at the edges so tiles join."""
    field = ndimage.gaussian_filter(rng.standard_normal((px, px)), blur, mode="wrap")
    return field / (np.abs(field).max() + 1e-9)


def wood(rng: np.random.Generator, base: np.ndarray, px: int = TEXTURE_PX, planks: int = 6) -> Image.Image:
    """Planks with grain along x, shade per plank, dark seams and staggered butt joints."""
    yy, xx = np.mgrid[0:px, 0:px]
    grain = noise(rng, px, 1.5)[:, ::1] * 0.25 + np.sin(xx / px * 2 * np.pi * 3 + noise(rng, px, 6) * 3) * 0.08
    img = base * (1 + grain[..., None] * 0.6)
    rows = px // planks
    for r in range(planks):
        band = slice(r * rows, (r + 1) * rows)
        img[band] *= rng.uniform(0.82, 1.15)
        img[r * rows] *= 0.55
        img[band, int(rng.integers(0, px))] *= 0.6
    return _image(img)


def tiles(rng: np.random.Generator, base: np.ndarray, px: int = TEXTURE_PX, n: int = 4) -> Image.Image:
    """Square tiles with grout lines and a slight per-tile shade and speckle."""
    cell = px // n
    shade = rng.uniform(0.85, 1.1, size=(n, n))
    yy, xx = np.mgrid[0:px, 0:px]
    img = base * shade[yy // cell, xx // cell][..., None] * (1 + 0.06 * noise(rng, px, 0.8)[..., None])
    grout = (yy % cell < 3) | (xx % cell < 3)
    img[grout] = base * 0.45 + 0.35
    return _image(img)


def carpet(rng: np.random.Generator, base: np.ndarray, px: int = TEXTURE_PX) -> Image.Image:
    """Carpet: fine fibre noise over a soft mottling."""
    img = base * (1 + 0.25 * noise(rng, px, 0.6)[..., None] + 0.15 * noise(rng, px, 12)[..., None])
    return _image(img)


def wallpaper(rng: np.random.Generator, base: np.ndarray, px: int = TEXTURE_PX) -> Image.Image:
    """Wallpaper: vertical stripes or a diamond pattern over the base colour."""
    yy, xx = np.mgrid[0:px, 0:px] / px
    if rng.random() < 0.5:
        motif = (np.sin(xx * 2 * np.pi * int(rng.integers(4, 9))) > 0.3).astype(float)
    else:
        k = int(rng.integers(3, 6))
        motif = ((np.abs((xx * k) % 1 - 0.5) + np.abs((yy * k) % 1 - 0.5)) < 0.25).astype(float)
    accent = np.clip(base * rng.uniform(0.6, 0.8), 0, 1)
    img = base * (1 - motif[..., None]) + accent * motif[..., None]
    return _image(img * (1 + 0.04 * noise(rng, px, 1.0)[..., None]))


def fabric(rng: np.random.Generator, base: np.ndarray, px: int = TEXTURE_PX) -> Image.Image:
    """Woven fabric: a fine checked weave."""
    yy, xx = np.mgrid[0:px, 0:px]
    weave = ((yy // 4 + xx // 4) % 2) * 0.12 - 0.06
    return _image(base * (1 + weave[..., None] + 0.08 * noise(rng, px, 1.0)[..., None]))


PATTERNS = {"wood": wood, "tiles": tiles, "carpet": carpet, "wallpaper": wallpaper, "fabric": fabric}


def textured_material(rng: np.random.Generator, pattern: str, base_rgb) -> trimesh.visual.material.PBRMaterial:
    """A PBR material whose base colour is a procedural ``pattern`` texture on ``base_rgb``."""
    image = PATTERNS[pattern](rng, np.asarray(base_rgb, float)[:3])
    return material([1.0, 1.0, 1.0, 1.0], image)


def box_uv(mesh: trimesh.Trimesh, tile: float) -> np.ndarray:
    """UVs of an unmerged mesh from world coordinates, projected along each face's dominant normal axis."""
    normals = np.repeat(mesh.face_normals, 3, axis=0)
    axis = np.abs(normals).argmax(axis=1)
    v = mesh.vertices[mesh.faces.ravel()]
    planes = {0: (1, 2), 1: (0, 2), 2: (0, 1)}
    uv = np.empty((len(v), 2))
    for a, (i, j) in planes.items():
        sel = axis == a
        uv[sel] = v[sel][:, [i, j]] / tile
    return uv


def boxes_mesh(lo: np.ndarray, hi: np.ndarray) -> trimesh.Trimesh:
    """One unmerged mesh of ``N`` axis-aligned boxes from corners ``lo`` (N, 3) to ``hi`` (N, 3)."""
    lo, hi = np.atleast_2d(np.asarray(lo, float)), np.atleast_2d(np.asarray(hi, float))
    unit = trimesh.creation.box()  # unit cube centred on the origin, outward winding
    vertices = (unit.vertices[None] * (hi - lo)[:, None] + ((lo + hi) / 2)[:, None]).reshape(-1, 3)
    faces = (unit.faces[None] + 8 * np.arange(len(lo))[:, None, None]).reshape(-1, 3)
    corners = vertices[faces.ravel()]
    return trimesh.Trimesh(corners, np.arange(len(corners)).reshape(-1, 3), process=False)


def textured_boxes(lo, hi, mat, tile: float = 1.0) -> trimesh.Trimesh:
    """Axis-aligned boxes (``lo``, ``hi``: (N, 3) corners) in one mesh whose faces carry ``mat``'s texture every
    ``tile`` m."""
    out = boxes_mesh(lo, hi)
    out.visual = trimesh.visual.TextureVisuals(uv=box_uv(out, tile), material=mat)
    return out


def textured_box(lo, hi, mat, tile: float = 1.0) -> trimesh.Trimesh:
    """An axis-aligned box from ``lo`` to ``hi`` whose faces carry ``mat``'s texture every ``tile`` m."""
    return textured_boxes(lo, hi, mat, tile)
