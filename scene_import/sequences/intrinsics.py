"""Camera intrinsics from the files sequences ship them in, or from --intrinsics / --fx --fy --cx --cy."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SceneError
from .frame import ReadOptions

FOUND_NAMES = ("intrinsics.json", "camera.json", "camera.yaml", "camera.yml", "camera-intrinsics.txt")
FLAGS_HINT = "pass --intrinsics FILE (a JSON, YAML or 3x3 text file) or --fx --fy --cx --cy"


@dataclass
class Intrinsics:
    """A pinhole K (pixels), the image size it was calibrated at where the file says, and where it came from."""

    K: np.ndarray
    size: tuple[int, int] | None
    source: str

    def for_image(self, depth_size: tuple[int, int], color_size: tuple[int, int]) -> np.ndarray:
        """K of the depth image: scaled from the colour image's size where the calibration is of that size."""
        if self.size is None or tuple(self.size) == tuple(depth_size) or tuple(self.size) != tuple(color_size):
            return self.K
        sx, sy = depth_size[0] / color_size[0], depth_size[1] / color_size[1]
        return np.diag([sx, sy, 1.0]) @ self.K


def pinhole(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dtype=np.float64)


def from_mapping(data: dict, path: Path) -> Intrinsics:
    """open3d's PinholeCameraIntrinsic JSON (``intrinsic_matrix``, column-major), or fx/fy/cx/cy keys (also
    ORB-SLAM's ``Camera.fx`` or nested under ``camera``), with optional width/height."""
    if isinstance(data.get("camera"), dict):
        data = {**data, **data["camera"]}
    data = {str(k).removeprefix("Camera.").removeprefix("Camera_"): v for k, v in data.items()}
    size = (int(data["width"]), int(data["height"])) if "width" in data and "height" in data else None
    try:
        if "intrinsic_matrix" in data:
            K = np.asarray(data["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T  # open3d: column-major
        else:
            K = pinhole(*(float(data[k]) for k in ("fx", "fy", "cx", "cy")))
    except (KeyError, TypeError, ValueError) as exc:
        raise SceneError(f"{path}: no intrinsics in it (expected intrinsic_matrix, or fx fy cx cy): {exc}") from exc
    return Intrinsics(check_K(K, path), size, str(path))


def check_K(K: np.ndarray, path: Path | str) -> np.ndarray:
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise SceneError(f"{path}: not a pinhole intrinsic matrix (fx, fy must be positive): {K.tolist()}")
    return K


def read_intrinsics_file(path: Path) -> Intrinsics:
    """Intrinsics from a JSON, YAML or whitespace text file (a 3x3 matrix, or ``fx fy cx cy``)."""
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"{path}: intrinsics file not found ({FLAGS_HINT})")
    text = path.read_text(errors="replace")
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            return from_mapping(json.loads(text), path)
        except json.JSONDecodeError as exc:
            raise SceneError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from exc
    if suffix in (".yaml", ".yml"):
        import yaml

        text = "\n".join(line for line in text.splitlines() if not line.startswith("%YAML"))  # OpenCV's header
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise SceneError(f"{path}: not valid YAML ({exc})") from exc
        if not isinstance(data, dict):
            raise SceneError(f"{path}: expected a YAML mapping with fx fy cx cy")
        return from_mapping(data, path)
    try:
        values = [float(v) for v in text.split()]
    except ValueError as exc:
        raise SceneError(f"{path}: expected 9 numbers (a 3x3 matrix) or 4 (fx fy cx cy): {exc}") from exc
    if len(values) == 9:
        return Intrinsics(check_K(np.asarray(values).reshape(3, 3), path), None, str(path))
    if len(values) == 4:
        return Intrinsics(pinhole(*values), None, str(path))
    raise SceneError(f"{path}: {len(values)} numbers, expected 9 (a 3x3 matrix) or 4 (fx fy cx cy)")


def find_intrinsics(folder: Path, options: ReadOptions, extra_names: tuple[str, ...] = ()) -> Intrinsics:
    """The given intrinsics (flags, then --intrinsics), else the first of the usual files in ``folder``."""
    K = options.given_intrinsics()
    if K is not None:
        return Intrinsics(K, None, "--fx --fy --cx --cy")
    if options.intrinsics is not None:
        return read_intrinsics_file(options.intrinsics)
    for name in extra_names + FOUND_NAMES:
        if (folder / name).is_file():
            return read_intrinsics_file(folder / name)
    raise SceneError(
        f"{folder}: no camera intrinsics found (looked for {', '.join(extra_names + FOUND_NAMES)}): {FLAGS_HINT}"
    )
