"""Camera poses from open3d RGB-D odometry and pose-graph optimisation, as open3d's reconstruction system does.

Each pair of frames is registered with hybrid-term RGB-D odometry started from two guesses: the motion so far
and a feature match (OpenCV SIFT keypoints lifted by the depth map, open3d's correspondence RANSAC), the way
open3d's reconstruction system starts non-adjacent pairs from OpenCV features; the result whose depth agrees
best wins. Consecutive frames give the odometry edges; frames a few apart and keyframes whose estimated views
are close give loop-closure edges (uncertain, pruned when they disagree); ``global_optimization``
(Levenberg-Marquardt) settles the graph.
"""

from __future__ import annotations

import numpy as np
from PIL import Image
from tqdm import tqdm

from .errors import SceneError

MIN_AGREEMENT = 0.3  # fraction of a frame's depth a registration must explain to count


class OdometryError(SceneError):
    """RGB-D odometry could not link two consecutive frames."""


def intrinsic_of(frame: dict):
    import open3d as o3d

    K = frame["K"]
    return o3d.camera.PinholeCameraIntrinsic(frame["width"], frame["height"], K[0, 0], K[1, 1], K[0, 2], K[1, 2])


def lifted(frame: dict, uv: np.ndarray) -> np.ndarray:
    """Camera-space points (N, 3) at pixels ``uv`` (N, 2) from the frame's depth map (z = 0: no reading)."""
    depth = np.asarray(Image.open(frame["depth"]), dtype=np.float64) / frame.get("depth_scale", 1000.0)
    K = frame["K"]
    ij = np.clip(np.round(uv).astype(int), 0, [depth.shape[1] - 1, depth.shape[0] - 1])
    z = depth[ij[:, 1], ij[:, 0]]
    return np.stack([(uv[:, 0] - K[0, 2]) * z / K[0, 0], (uv[:, 1] - K[1, 2]) * z / K[1, 1], z], axis=1)


class PairRegistration:
    """Motion between any two frames: hybrid RGB-D odometry from the better of a prior and a feature guess."""

    def __init__(self, frames: list[dict], depth_max: float = 6.0, depth_diff_max: float = 0.07) -> None:
        import cv2
        import open3d as o3d

        self.frames, self.depth_max = frames, depth_max
        self.intrinsic = intrinsic_of(frames[0])
        self.option = o3d.pipelines.odometry.OdometryOption(depth_diff_max=depth_diff_max, depth_max=depth_max)
        self.jacobian = o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm()
        self.images, self.features, self.depths = [], [], []
        sift = cv2.SIFT_create(contrastThreshold=0.01)
        for f in tqdm(frames, desc="odometry: loading frames", unit="frame"):
            color, depth = o3d.io.read_image(str(f["color"])), o3d.io.read_image(str(f["depth"]))
            self.images.append(
                o3d.geometry.RGBDImage.create_from_color_and_depth(
                    color, depth, f.get("depth_scale", 1000.0), depth_max, convert_rgb_to_intensity=True
                )
            )
            self.depths.append(np.asarray(self.images[-1].depth, dtype=np.float64))
            gray = (np.asarray(self.images[-1].color) * 255).astype(np.uint8)  # intensity in [0, 1]
            keys, desc = sift.detectAndCompute(gray, None)
            uv = np.array([k.pt for k in keys], dtype=np.float64).reshape(-1, 2)
            self.features.append((desc, lifted(f, uv)))
        self.matcher = cv2.BFMatcher()

    def feature_guess(self, s: int, t: int) -> np.ndarray | None:
        """Rigid motion s -> t from ratio-tested SIFT matches with depth (RANSAC), or None with too few."""
        import open3d as o3d

        (ds, xs), (dt, xt) = self.features[s], self.features[t]
        if ds is None or dt is None or len(ds) < 2 or len(dt) < 2:
            return None
        pairs = [
            (a.queryIdx, a.trainIdx) for a, b in self.matcher.knnMatch(ds, dt, k=2) if a.distance < 0.8 * b.distance
        ]
        pairs = [(i, j) for i, j in pairs if xs[i, 2] > 0 and xt[j, 2] > 0]
        if len(pairs) < 6:
            return None
        reg = o3d.pipelines.registration
        result = reg.registration_ransac_based_on_correspondence(
            o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xs)),
            o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xt)),
            o3d.utility.Vector2iVector(np.array(pairs)),
            0.05,
            reg.TransformationEstimationPointToPoint(False),
            3,
            [],
            reg.RANSACConvergenceCriteria(10000, 0.999),
        )
        return result.transformation if len(result.correspondence_set) >= 6 else None

    def depth_agreement(self, s: int, t: int, trans: np.ndarray, stride: int = 2, tol: float = 0.03) -> float:
        """Fraction of frame ``s``'s depth readings that land on frame ``t``'s depth within ``tol`` m."""
        K = self.frames[s]["K"]
        ds, dt = self.depths[s][::stride, ::stride], self.depths[t]
        v, u = np.nonzero(ds > 0)
        z = ds[v, u]
        pts = np.stack([(u * stride - K[0, 2]) * z / K[0, 0], (v * stride - K[1, 2]) * z / K[1, 1], z], axis=1)
        pts = pts @ trans[:3, :3].T + trans[:3, 3]
        front = pts[:, 2] > 1e-3
        pu = np.round(K[0, 0] * pts[front, 0] / pts[front, 2] + K[0, 2]).astype(int)
        pv = np.round(K[1, 1] * pts[front, 1] / pts[front, 2] + K[1, 2]).astype(int)
        inside = (pu >= 0) & (pv >= 0) & (pu < dt.shape[1]) & (pv < dt.shape[0])
        hit = np.abs(dt[pv[inside], pu[inside]] - pts[front][inside, 2]) < tol
        return float(hit.sum()) / max(len(z), 1)

    def __call__(self, s: int, t: int, prior: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
        """(transform taking frame ``s``'s camera coordinates into ``t``'s, 6x6 information, depth agreement),
        or None when no guess converges onto depth that agrees."""
        import open3d as o3d

        best = None
        for guess in (prior, self.feature_guess(s, t)):
            if guess is None:
                continue
            ok, trans, info = o3d.pipelines.odometry.compute_rgbd_odometry(
                self.images[s], self.images[t], self.intrinsic, guess, self.jacobian, self.option
            )
            if ok:
                score = self.depth_agreement(s, t, trans)
                if best is None or score > best[2]:
                    best = (trans, info, score)
        return best if best is not None and best[2] >= MIN_AGREEMENT else None


def close_pairs(poses: list[np.ndarray], every: int, max_dist: float, max_angle_deg: float) -> list[tuple[int, int]]:
    """Keyframe pairs (i < j, more than one keyframe apart) whose camera-to-world poses are near in place and
    heading: candidates for a loop closure."""
    keys = list(range(0, len(poses), every))
    cos_max = np.cos(np.deg2rad(max_angle_deg))
    pairs = []
    for a, i in enumerate(keys):
        for j in keys[a + 2 :]:
            near = np.linalg.norm(poses[i][:3, 3] - poses[j][:3, 3]) < max_dist
            if near and poses[i][:3, 2] @ poses[j][:3, 2] > cos_max:
                pairs.append((i, j))
    return pairs


def odometry_extrinsics(
    frames: list[dict],
    skips: tuple[int, ...] = (2, 4),
    keyframe_every: int = 5,
    loop_dist: float = 1.5,
    loop_angle_deg: float = 45.0,
) -> list[np.ndarray]:
    """World->camera extrinsics of every frame (the world is the first camera's frame); OdometryError names
    the first consecutive pair nothing can link."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    pair = PairRegistration(frames)
    graph = reg.PoseGraph()
    world_from_cam = [np.eye(4)]
    graph.nodes.append(reg.PoseGraphNode(np.eye(4)))
    last_motion = np.eye(4)
    for s in tqdm(range(len(frames) - 1), desc="odometry: consecutive frames", unit="pair"):
        found = pair(s, s + 1, last_motion)
        if found is None:
            a, b = frames[s]["color"], frames[s + 1]["color"]
            raise OdometryError(
                f"RGB-D odometry cannot link frames {s} ({a}) and {s + 1} ({b}): too far apart or too little"
                " overlap; record closer frames or use --estimate-poses sfm"
            )
        last_motion, info, _ = found
        world_from_cam.append(world_from_cam[-1] @ np.linalg.inv(last_motion))
        graph.nodes.append(reg.PoseGraphNode(world_from_cam[-1]))
        graph.edges.append(reg.PoseGraphEdge(s, s + 1, last_motion, info, uncertain=False))
    extra = [(s, s + k) for k in skips for s in range(len(frames) - k)]
    extra += close_pairs(world_from_cam, keyframe_every, loop_dist, loop_angle_deg)
    for s, t in tqdm(sorted(set(extra)), desc="odometry: loop closures", unit="pair"):
        found = pair(s, t, np.linalg.inv(world_from_cam[t]) @ world_from_cam[s])
        if found is not None:
            graph.edges.append(reg.PoseGraphEdge(s, t, found[0], found[1], uncertain=True))
    option = reg.GlobalOptimizationOption(
        max_correspondence_distance=0.07, edge_prune_threshold=0.25, preference_loop_closure=0.1, reference_node=0
    )
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        reg.global_optimization(
            graph, reg.GlobalOptimizationLevenbergMarquardt(), reg.GlobalOptimizationConvergenceCriteria(), option
        )
    return [np.linalg.inv(node.pose) for node in graph.nodes]
