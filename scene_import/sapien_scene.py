"""Load a scene bundle into SAPIEN (visual + static collision, lighting) and render RGB-D views."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .bundle import SceneBundle
from .render_device import require_render_device

CAMERA_HEIGHT = 1.25
CAMERA_FOV_DEG = 79.0
MAX_DEPTH = 10.0  # meters; depth beyond (or sky) reads as MAX_DEPTH


def add_lighting(scene) -> None:
    """Ambient light plus two directional lights: even enough that every room is visible."""
    scene.set_ambient_light([0.55, 0.55, 0.55])
    scene.add_directional_light([0.3, 0.2, -1.0], [0.7, 0.7, 0.7])
    scene.add_directional_light([-0.4, -0.3, -1.0], [0.3, 0.3, 0.3])


def load_bundle_scene(bundle: SceneBundle, collision: bool = True):
    """A new ``sapien.Scene`` with the bundle's mesh as one static actor and lights."""
    require_render_device()
    import sapien

    scene = sapien.Scene()
    builder = scene.create_actor_builder()
    builder.add_visual_from_file(str(bundle.mesh_path))
    if collision:
        builder.add_nonconvex_collision_from_file(str(bundle.mesh_path))
    builder.build_static(name=bundle.name)
    add_lighting(scene)
    return scene


def yaw_pitch_quat(yaw: float, pitch: float = 0.0) -> np.ndarray:
    """wxyz quaternion of yaw about +z after pitch about +y (positive pitch looks down)."""
    qz = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    qy = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qy
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


@dataclass
class RGBDFrame:
    rgb: np.ndarray  # uint8 (H, W, 3)
    depth: np.ndarray  # float32 meters (H, W, 1), clipped to max_depth, sky = max_depth


def picture_to_frame(color: np.ndarray, position: np.ndarray, max_depth: float = MAX_DEPTH) -> RGBDFrame:
    """SAPIEN ``Color`` and ``Position`` pictures -> uint8 RGB and metric depth (-z in camera space)."""
    rgb = (np.clip(color[..., :3], 0, 1) * 255 + 0.5).astype(np.uint8)
    depth = -position[..., 2:3]
    depth = np.where(position[..., 3:4] >= 1.0, max_depth, depth)
    return RGBDFrame(rgb=rgb, depth=np.clip(depth, 0.0, max_depth).astype(np.float32))


class RGBDCamera:
    """A pinhole RGB-D camera (79 deg fov) placed at floor + 1.25 m, looking along a yaw."""

    def __init__(
        self,
        scene,
        width: int = 64,
        height: int = 64,
        fov_deg: float = CAMERA_FOV_DEG,
        max_depth: float = MAX_DEPTH,
        name: str = "rgbd",
    ) -> None:
        self.scene = scene
        self.max_depth = max_depth
        self.camera = scene.add_camera(name, width, height, np.deg2rad(fov_deg), 0.05, max_depth + 5.0)

    def set_pose(self, xy: np.ndarray, yaw: float, z: float, pitch: float = 0.0) -> None:
        """Place the camera at world (x, y, z) looking along ``yaw``, tilted down by ``pitch`` (radians)."""
        import sapien

        self.camera.set_local_pose(sapien.Pose([float(xy[0]), float(xy[1]), float(z)], yaw_pitch_quat(yaw, pitch)))

    def render(self) -> RGBDFrame:
        self.scene.update_render()
        self.camera.take_picture()
        return picture_to_frame(self.camera.get_picture("Color"), self.camera.get_picture("Position"), self.max_depth)

    def intrinsic(self) -> np.ndarray:
        return np.asarray(self.camera.get_intrinsic_matrix(), dtype=np.float64)

    def extrinsic_cv(self) -> np.ndarray:
        """World -> camera, OpenCV convention, 4x4."""
        ext = np.eye(4)
        ext[:3] = np.asarray(self.camera.get_extrinsic_matrix(), dtype=np.float64)
        return ext


class BundleViewer:
    """A bundle loaded in SAPIEN with ``num_cameras`` RGB-D cameras: ``view(xy, yaw)`` renders a frame (the first)."""

    def __init__(
        self,
        bundle: SceneBundle,
        width: int = 64,
        height: int = 64,
        fov_deg: float = CAMERA_FOV_DEG,
        max_depth: float = MAX_DEPTH,
        num_cameras: int = 1,
    ) -> None:
        self.bundle = bundle
        self.scene = load_bundle_scene(bundle, collision=False)
        self.cameras = [
            RGBDCamera(self.scene, width, height, fov_deg, max_depth, name=f"rgbd-{k}") for k in range(num_cameras)
        ]
        self.camera = self.cameras[0]
        self.eye_z = bundle.navmap.floor_z + CAMERA_HEIGHT
        self.max_depth = max_depth

    def view(self, xy: np.ndarray, yaw: float, pitch: float = 0.0) -> RGBDFrame:
        """Render from world xy at camera height, looking along ``yaw`` (radians)."""
        self.camera.set_pose(xy, yaw, self.eye_z, pitch)
        return self.camera.render()


class SweepViewer(BundleViewer):
    """A ``BundleViewer`` with one camera per yaw: ``sweep(xy)`` renders every yaw at a point in one update.

    Each camera is the ``RGBDCamera`` that ``view`` uses, so a sweep's frames equal ``BundleViewer``'s views of
    the same poses; sharing one ``update_render`` per point is what makes it faster.
    """

    def __init__(self, bundle: SceneBundle, yaws: np.ndarray, *camera: Any) -> None:
        """``camera``: ``BundleViewer``'s width, height, fov_deg and max_depth, in that order."""
        self.yaws = np.asarray(yaws, dtype=np.float64)
        super().__init__(bundle, *camera, num_cameras=len(self.yaws))

    def sweep(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """uint8 RGB (Y, H, W, 3) and depth metres (Y, H, W, 1) for every yaw at world ``xy``."""
        for cam, yaw in zip(self.cameras, self.yaws, strict=True):
            cam.set_pose(xy, float(yaw), self.eye_z)
        self.scene.update_render()
        for cam in self.cameras:  # queue every picture first, then read them: the renderer works ahead
            cam.camera.take_picture()
        frames = [
            picture_to_frame(cam.camera.get_picture("Color"), cam.camera.get_picture("Position"), self.max_depth)
            for cam in self.cameras
        ]
        return np.stack([f.rgb for f in frames]), np.stack([f.depth for f in frames])
