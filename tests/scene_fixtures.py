"""Small analytic scenes for tests: box rooms, pillars and doorways built from PBR-coloured boxes."""

from __future__ import annotations

import trimesh

from scene_import.procedural import box, material

H = 2.5
T = 0.1


def room_parts(
    x0: float, y0: float, x1: float, y1: float, colour: list[float], door_east: float | None = None, door_y: float = 1.0
) -> list[trimesh.Trimesh]:
    """Floor, ceiling and four walls (outer faces on the rectangle) of a room; optional gap in the east wall."""
    wall = material(colour)
    grey = material([0.8, 0.8, 0.8, 1.0])
    parts = [box((x0, y0, -0.05), (x1, y1, 0.0), grey), box((x0, y0, H), (x1, y1, H + 0.05), grey)]
    parts += [
        box((x0, y0, 0), (x0 + T, y1, H), wall),
        box((x0, y0, 0), (x1, y0 + T, H), wall),
        box((x0, y1 - T, 0), (x1, y1, H), wall),
    ]
    if door_east is None:
        parts.append(box((x1 - T, y0, 0), (x1, y1, H), wall))
    else:
        parts.append(box((x1 - T, y0, 0), (x1, y0 + door_y, H), wall))
        parts.append(box((x1 - T, y0 + door_y + door_east, 0), (x1, y1, H), wall))
    return parts


def box_room_with_pillar() -> trimesh.Scene:
    """A room whose interior is 4 x 3 m (walls 0.1 m thick) with a 0.5 x 0.5 m pillar in the middle."""
    parts = room_parts(-T, -T, 4 + T, 3 + T, [0.8, 0.3, 0.3, 1.0])
    parts.append(box((1.75, 1.25, 0), (2.25, 1.75, H), material([0.2, 0.6, 0.2, 1.0])))
    return trimesh.Scene(parts)


def two_rooms(door_width: float) -> trimesh.Scene:
    """Two 3 x 3 m rooms side by side, joined by a gap of ``door_width`` in the shared wall."""
    a = room_parts(0, 0, 3, 3, [0.8, 0.2, 0.2, 1.0], door_east=door_width)
    b = room_parts(3, 0, 6, 3, [0.2, 0.2, 0.8, 1.0])
    b = [p for p in b if not (p.bounds[1][0] <= 3 + T + 1e-6 and p.bounds[0][0] >= 3 - 1e-6)]  # no 2nd west wall
    return trimesh.Scene(a + b)


def two_rooms_with_sunken_block(door_width: float = 0.9) -> trimesh.Scene:
    """``two_rooms`` plus a closed block modelled from 0.3 m below the floor to the ceiling, pushed into room
    A's west wall: it overlaps the wall and the floor slab, occupying x 0.1..1.0, y 1.0..2.0 of the room."""
    scene = two_rooms(door_width)
    scene.add_geometry(box((-0.2, 1.0, -0.3), (1.0, 2.0, H), material([0.6, 0.5, 0.3, 1.0])))
    return scene
