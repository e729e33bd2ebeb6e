"""SDF files for Gazebo world import: XML with line numbers, poses, and ``model://`` resolved along a model path.

Parsing uses expat directly (so every element knows its line) and refuses a DOCTYPE, which SDF never has, so no
entity can expand. A model is a folder ``NAME`` holding ``model.config`` (which names its SDF file) and that file.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

import numpy as np
import trimesh

from .errors import SceneError

MODEL_PATH_ENV = "GAZEBO_MODEL_PATH"
MAX_DEPTH = 16  # nested models and includes; deeper means an include cycle


@dataclass
class SdfDoc:
    """One parsed SDF (world or model) file: its root element and each element's line."""

    path: Path
    root: ET.Element
    lines: dict[int, int] = field(default_factory=dict)

    def where(self, el: ET.Element) -> str:
        """``FILE line N`` of an element, for errors."""
        line = self.lines.get(id(el))
        return f"{self.path} line {line}" if line else str(self.path)

    def error(self, el: ET.Element, why: str) -> SceneError:
        return SceneError(f"{self.where(el)}: {why}")


def parse_sdf(path: Path) -> SdfDoc:
    """Parse an SDF/XML file; SceneError naming the file and line of a syntax error."""
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate()
    lines: dict[int, int] = {}

    def start(tag: str, attrs: dict[str, str]) -> None:
        lines[id(builder.start(tag, attrs))] = parser.CurrentLineNumber

    def doctype(*_args) -> None:
        raise SceneError(f"{path} line {parser.CurrentLineNumber}: a DOCTYPE is not allowed in an SDF file")

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    parser.StartDoctypeDeclHandler = doctype
    try:
        parser.Parse(Path(path).read_bytes(), True)
    except expat.ExpatError as exc:
        raise SceneError(f"{path} line {exc.lineno}: not valid XML ({expat.errors.messages[exc.code]})") from exc
    except OSError as exc:
        raise SceneError(f"{path}: cannot read ({exc})") from exc
    return SdfDoc(Path(path), builder.close(), lines)


def floats(doc: SdfDoc, el: ET.Element, count: int | tuple[int, ...], what: str) -> np.ndarray:
    """The whitespace-separated numbers of an element's text (``count`` of them, or one of several counts)."""
    counts = (count,) if isinstance(count, int) else count
    try:
        values = np.array([float(v) for v in (el.text or "").split()])
    except ValueError:
        values = np.array([np.nan])
    if len(values) not in counts or not np.all(np.isfinite(values)):
        wanted = " or ".join(str(c) for c in counts)
        raise doc.error(el, f"<{el.tag}> must hold {wanted} numbers ({what}), not {(el.text or '').strip()!r}")
    return values


def child_floats(
    doc: SdfDoc, el: ET.Element, tag: str, count: int | tuple[int, ...], default: list[float], what: str
) -> np.ndarray:
    """Numbers of child ``tag`` of ``el``, or ``default`` when it has none."""
    sub = el.find(tag)
    return np.array(default, dtype=np.float64) if sub is None else floats(doc, sub, count, what)


def pose_matrix(doc: SdfDoc, el: ET.Element | None) -> np.ndarray:
    """4x4 of an element's ``<pose>``: ``x y z roll pitch yaw`` (radians, or degrees="true") or, with
    rotation_format="quat_xyzw", ``x y z qx qy qz qw``; identity without one."""
    pose = None if el is None else el.find("pose")
    if pose is None:
        return np.eye(4)
    quat = pose.get("rotation_format") == "quat_xyzw"
    v = floats(doc, pose, 7 if quat else 6, "x y z qx qy qz qw" if quat else "x y z roll pitch yaw")
    if quat:
        m = trimesh.transformations.quaternion_matrix([v[6], v[3], v[4], v[5]])
    else:
        angles = np.deg2rad(v[3:]) if pose.get("degrees") == "true" else v[3:]
        m = trimesh.transformations.euler_matrix(*angles, axes="sxyz")  # fixed axes: Rz(yaw) Ry(pitch) Rx(roll)
    m[:3, 3] = v[:3]
    return m


def relative_frame(doc: SdfDoc, el: ET.Element, parent: np.ndarray, model: np.ndarray) -> np.ndarray:
    """The frame ``el``'s pose is expressed in: its parent's by default, ``__model__`` or ``world`` if named."""
    pose = el.find("pose")
    target = "" if pose is None else pose.get("relative_to", "")
    frames = {"": parent, "__model__": model, "world": np.eye(4)}
    if target not in frames:
        raise doc.error(
            pose, f"pose relative_to={target!r} is not supported (use the parent's frame, __model__ or world)"
        )
    return frames[target] @ pose_matrix(doc, el)


class ModelPath:
    """Folders searched for ``model://NAME``: the ``--models`` folders, then ``$GAZEBO_MODEL_PATH``."""

    def __init__(self, dirs: list[str | Path] | None = None, env: str | None = None) -> None:
        env = os.environ.get(MODEL_PATH_ENV, "") if env is None else env
        given = [Path(d).expanduser() for d in dirs or []]
        for d in given:
            if not d.is_dir():
                raise SceneError(f"--models {d}: not a folder (it should hold one folder per model)")
        self.dirs = given + [Path(d).expanduser() for d in env.split(os.pathsep) if d]

    def describe(self) -> str:
        shown = ", ".join(str(d) for d in self.dirs) or "empty"
        return f"searched: {shown} (--models DIR and ${MODEL_PATH_ENV})"

    def find(self, name: str) -> Path | None:
        """The first folder ``DIR/name`` holding a ``model.config``."""
        for d in self.dirs:
            if (d / name / "model.config").is_file():
                return (d / name).resolve()
        return None

    def resolve_uri(self, doc: SdfDoc, el: ET.Element, uri: str) -> Path:
        """A file or folder a ``<uri>`` names: ``model://NAME/rest``, ``file://PATH`` or a path relative to the
        SDF file; a model not on the path or a URL is a SceneError naming the line."""
        uri = uri.strip()
        if uri.startswith("model://"):
            name, _, rest = uri[len("model://") :].partition("/")
            folder = self.find(name)
            if folder is None:
                raise doc.error(
                    el, f"model {name!r} ({uri}) not found: no folder {name}/ with a model.config; {self.describe()}"
                )
            return folder / rest if rest else folder
        if "://" in uri and not uri.startswith("file://"):
            raise doc.error(el, f"{uri}: cannot download models; fetch it into a folder and pass --models DIR")
        p = Path(uri.removeprefix("file://")).expanduser()
        return p if p.is_absolute() else doc.path.parent / p


def model_sdf_file(folder: Path) -> Path:
    """The SDF file of a model folder: the newest ``<sdf version=...>`` its model.config names."""
    config = parse_sdf(folder / "model.config")
    entries = config.root.findall("sdf")
    if not entries:
        candidate = folder / "model.sdf"
    else:

        def version(e: ET.Element) -> tuple[int, ...]:
            try:
                return tuple(int(x) for x in e.get("version", "0").split("."))
            except ValueError:
                return (0,)

        candidate = folder / (max(entries, key=version).text or "").strip()
    if not candidate.is_file():
        raise SceneError(f"{folder / 'model.config'}: its model file {candidate} is missing")
    return candidate
