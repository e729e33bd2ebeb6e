"""What our SAPIEN lights do to a texture's colours, measured, and its inverse for colours that are already lit.

A scan's colours were captured under the light of the scene it saw; baked as a base-colour texture and lit
again by ``add_lighting`` they would render darker (a grey texture value v renders at about 0.8 v). The
response is measured by rendering grey probe boxes (textured like any bundle, through a glb) facing the
camera from the four horizontal directions and from above, and inverted by interpolation.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

LEVELS = np.array([0, 16, 32, 64, 96, 128, 160, 192, 224, 255])
SPACING = 6.0  # meters between probe boxes
# camera offset from a box centre and its (yaw, pitch): looking at the west, east, south, north faces and the top
VIEWS = (((-1.5, 0, 0), 0.0, 0.0), ((1.5, 0, 0), np.pi, 0.0), ((0, -1.5, 0), np.pi / 2, 0.0),
         ((0, 1.5, 0), -np.pi / 2, 0.0), ((0, 0, 1.5), 0.0, np.pi / 2))  # fmt: skip


def probe_scene() -> trimesh.Scene:
    """One 2 m grey box per level of ``LEVELS``, along +x, each with a constant base-colour texture."""
    from .procedural import box

    parts = []
    for k, level in enumerate(LEVELS):
        image = Image.fromarray(np.full((4, 4, 3), level, np.uint8))
        mat = trimesh.visual.material.PBRMaterial(
            baseColorFactor=[255, 255, 255, 255], baseColorTexture=image, metallicFactor=0.0, roughnessFactor=0.9
        )
        x = k * SPACING
        part = box((x - 1, -1, -1), (x + 1, 1, 1), mat)
        part.visual.uv[:] = 0.5
        parts.append(part)
    return trimesh.Scene(parts)


@functools.lru_cache(maxsize=1)
def texture_response() -> np.ndarray:
    """Mean rendered value (0-255) of each texture level in ``LEVELS``, over the five probe views."""
    from .render_device import require_render_device
    from .sapien_scene import RGBDCamera, add_lighting

    require_render_device()
    import sapien

    out = np.zeros(len(LEVELS))
    with tempfile.TemporaryDirectory() as tmp:  # SAPIEN reads the file at the first render
        path = Path(tmp) / "probe.glb"
        probe_scene().export(path)
        scene = sapien.Scene()
        builder = scene.create_actor_builder()
        builder.add_visual_from_file(str(path))
        builder.build_static(name="probe")
        add_lighting(scene)
        cam = RGBDCamera(scene, 16, 16)
        for k in range(len(LEVELS)):
            for offset, yaw, pitch in VIEWS:
                centre = np.array([k * SPACING, 0.0, 0.0]) + offset
                cam.set_pose(centre[:2], yaw, centre[2], pitch)
                out[k] += cam.render().rgb[6:10, 6:10].astype(np.float64).mean() / len(VIEWS)
    return out


def delight_table() -> np.ndarray:
    """(256,) uint8: the texture value that renders as each observed value (clipped where none is bright enough)."""
    response = np.maximum.accumulate(texture_response())  # monotonic for interpolation
    return np.clip(np.interp(np.arange(256), response, LEVELS) + 0.5, 0, 255).astype(np.uint8)
