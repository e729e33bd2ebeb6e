"""A study's archive: a folder you keep (in git, say) from which another machine continues the study.

A data root lives on one machine; a study of a dozen CPU runs outlives a machine. ``benchmark study NAME
--archive DIR`` keeps in DIR, after every finished run, what a new machine needs to continue where this one
stopped, and the study's report as it stands:

    DIR/study.json                      the study's settings
    DIR/table.md, results.csv, curves.png, paths.png
    DIR/scenes/<scene>/vae/*.safetensors the VAEs the runs read (restored before the latent cache is rebuilt)
    DIR/vaes/*.safetensors              the shared VAEs of multi-home runs (``--homes``)
    DIR/runs/<run>/config.json, metrics.json, history.csv, manifest.json
    DIR/runs/<run>/board.json.gz        its leaderboard entry: the evaluator's per-episode results and paths
    DIR/runs/<run>/checkpoints/...      only for a row a transfer run starts from (TL-SWP's SWP-10)
    DIR/baselines/<bench>-<name>.json.gz the random and A* oracle entries on the study's benchmarks (headroom)
    DIR/progress/<run>/config.json, checkpoints/model_N.pt  an unfinished run's newest checkpoint (``.progress``)

Paths under the data root are written as ``${DATA_ROOT}/...``, and a run whose training another data root's run
did (``trained_by``) names that run alone, so the archive names no machine. On a new data
root the same command restores first: the VAEs into the rebuilt scenes, the runs' folders and their leaderboard
entries (as the evaluator recorded them; nothing is evaluated again), then runs only what is left. A VAE or run
that differs from one the data root already holds is refused, never replaced.
"""

from __future__ import annotations

import gzip
import json
import shutil
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from agents.perception.checkpoint import unfinished
from astarnav_core.atomic import atomic_dir, atomic_file, check_output_dir, mark_folder, write_json
from astarnav_core.errors import OutputRefused
from benchmark.rundir import run_path
from leaderboard.errors import LeaderboardError
from scene_import.pins import sha256_file

from .portable import localised, portable, portable_run_json
from .progress import restore_progress, save_progress
from .spec import Cell, StudyError, StudySpec, cell_benchmark, load_spec, narrow_homes, study_dir

RUN_JSON = ("config.json", "metrics.json", "manifest.json")
RUN_FILES = ("history.csv",)
REPORT_FILES = ("table.md", "results.csv", "curves.png", "paths.png", "homes.png")
BOARD_FILE = "board.json.gz"
BASELINE_DIR = "baselines"


def open_archive(folder: str | Path, spec: StudySpec | None = None) -> Path:
    """The archive folder, made if new once ``spec`` is given (checked only, without it); refuses a file, another
    writer's folder, or an archive of another study."""
    path = Path(folder).expanduser()
    try:
        check_output_dir(path, "study-archive", overwrite=True)
    except OutputRefused as exc:
        raise StudyError(f"--archive {folder}: {exc}") from None
    saved = archived_spec(path)
    if spec is not None and saved is not None:
        saved = narrow_homes(saved, spec.homes, lambda run: (path / "runs" / run).exists(), f"--archive {folder}")
    differ = [] if spec is None or saved is None else [k for k, v in spec.to_dict().items() if saved.to_dict()[k] != v]
    if differ and differ != ["transfer"]:  # --transfer adds two runs after the grid and changes none of it
        raise StudyError(
            f"--archive {folder} holds study {saved.name!r} with other settings ({', '.join(differ)}): "
            "give the study's own settings, or another archive folder"
        )
    if spec is not None:
        path.mkdir(parents=True, exist_ok=True)
        mark_folder(path, "study-archive")
    return path


def archived_spec(folder: Path) -> StudySpec | None:
    """The settings an archive was made with (None: a new archive)."""
    return load_spec(Path(folder) / "study.json")


def _copy(src: Path, dest: Path) -> None:
    """Copy ``src`` to ``dest`` atomically, unless ``dest`` already holds the same bytes."""
    if dest.is_file() and sha256_file(dest) == sha256_file(src):
        return
    with atomic_file(dest) as fh, open(src, "rb") as inp:
        shutil.copyfileobj(inp, fh)


def _scenes(spec: StudySpec) -> list[str]:
    """The homes of the study's one-home runs (each with its own VAE)."""
    return list(dict.fromkeys(c.scene for c in spec.all_cells() if c.homes == 1))


def _shared_vaes(spec: StudySpec, root: Path) -> list[Path]:
    """Where the shared VAEs of the study's multi-home runs live in ``root``."""
    from benchmark.presets import get_preset
    from benchmark.run_vae import shared_vae_path

    sets = dict.fromkeys(c.training for c in spec.cells() if c.homes > 1)
    return [shared_vae_path(root, get_preset(spec.preset), homes) for homes in sets]


def exported_entry(store: Any, sub: dict[str, Any]) -> dict[str, Any]:
    """A store's entry ``sub`` as a pending result (``leaderboard.pending``): what ``restore_entry`` records."""
    from agents.results import EvalResult
    from leaderboard.pending import FinishedEvaluation

    result = EvalResult(
        episodes=store.episodes(sub["id"]),
        trajectories=store.trajectories(sub["id"]),
        seconds=float(sub["eval_seconds"]),
    )
    return FinishedEvaluation(
        sub["name"],
        sub["checkpoint_sha256"],
        sub["benchmark"],
        sub["episodes_sha256"],
        sub["manifest"],
        result,
        source=sub.get("source"),
    ).to_dict()


def board_entry(run_dir: Path, bench: str, root: Path) -> dict[str, Any] | None:
    """The run's leaderboard entry on ``bench`` as a pending result (``leaderboard.pending``), or None."""
    from leaderboard import Store

    sha = sha256_file(run_dir / run_checkpoint(run_dir))
    with Store.open(root) as store:
        sub = store.find_submission(sha, bench)
        return None if sub is None else exported_entry(store, sub)


def write_entry(path: Path, entry: dict[str, Any], root: Path) -> None:
    """An exported entry, gzipped JSON with the data root's paths made portable, written atomically."""
    with atomic_file(path, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as fh:
        fh.write(json.dumps(portable(entry, root)).encode())


def save_baselines(archive: Path, spec: StudySpec, root: Path) -> None:
    """Keep the random and A* oracle entries on the study's benchmarks (``baselines/<benchmark>-<name>.json.gz``),
    so that a restored board shows each benchmark's headroom as the study's own did."""
    from leaderboard import Store
    from leaderboard.privileged import BASELINES
    from leaderboard.store import default_db_path

    benches = {b for c in spec.all_cells() if (b := cell_benchmark(spec, c, root))}
    if not benches or not default_db_path(root).is_file():
        return
    kinds = set(BASELINES)
    with Store.open(root) as store:
        for sub in store.submissions():
            if sub["benchmark"] in benches and sub["manifest"].get("agent_kind") in kinds:
                dest = archive / BASELINE_DIR / f"{sub['benchmark']}-{sub['name']}.json.gz"
                if not dest.is_file():
                    dest.parent.mkdir(parents=True, exist_ok=True)
                    write_entry(dest, exported_entry(store, sub), root)


def archived(archive: Path, spec: StudySpec, root: Path, cell: Cell) -> bool:
    """Whether the archive holds the cell's finished run, with its checkpoint when a transfer run starts from
    its row (a row that became a source after it was archived, by ``--transfer`` or a narrower ``--homes``, is
    saved again while the data root has the checkpoint)."""
    name = spec.run_name(cell)
    dest = archive / "runs" / name
    if not (dest / "metrics.json").is_file():
        return False
    if not transfer_source(spec, cell):
        return True
    ckpt = run_checkpoint(run_path(root, name))
    return (dest / ckpt).is_file() or not (run_path(root, name) / ckpt).is_file()  # none here to add


def transfer_source(spec: StudySpec, cell: Cell) -> bool:
    """Whether a transfer run of the study starts from the cell's row (its checkpoint is archived)."""
    return cell.label in {c.init_from for c in spec.transfer_cells()}


def run_checkpoint(run_dir: Path) -> str:
    """The finished run's checkpoint, relative to its folder (its manifest names it)."""
    return json.loads((run_dir / "manifest.json").read_text())["checkpoint"]


def save_run(archive: Path, spec: StudySpec, root: Path, cell: Cell) -> Path:
    """Keep a finished run in the archive: its files, its leaderboard entry, and its checkpoint when a transfer
    run of the study starts from its row."""
    name = spec.run_name(cell)
    run_dir = run_path(root, name)
    dest = archive / "runs" / name
    with atomic_dir(dest, "run", overwrite=True) as tmp:
        for fname in RUN_JSON:
            write_json(tmp / fname, portable_run_json(run_dir / fname, root))
        for fname in RUN_FILES:
            if (run_dir / fname).is_file():
                shutil.copy2(run_dir / fname, tmp / fname)
        bench = cell_benchmark(spec, cell, root)
        entry = board_entry(run_dir, bench, root) if bench else None
        if entry is not None:
            write_entry(tmp / BOARD_FILE, entry, root)
        if transfer_source(spec, cell):
            ckpt = run_checkpoint(run_dir)
            (tmp / ckpt).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(run_dir / ckpt, tmp / ckpt)
    return dest


def save_inputs(archive: Path, spec: StudySpec, root: Path) -> None:
    """Keep the trained VAEs of the study's scenes (the cache is rebuilt from them; views and cache are not
    kept); one whose training stopped midway (written by an older version) is not kept."""
    for scene in _scenes(spec):
        for vae in sorted((Path(root) / "scenes" / scene / "vae").glob("*.safetensors")):
            if not unfinished(vae):
                _copy(vae, archive / "scenes" / scene / "vae" / vae.name)
    for vae in _shared_vaes(spec, root):
        if vae.is_file() and not unfinished(vae):
            _copy(vae, archive / "vaes" / vae.name)


def readers(archive: Path, label: str) -> list[str]:
    """The archived runs whose config reads the VAE ``label`` (``SCENE/FILE`` or a shared VAE's file name)."""
    scene, _, name = label.rpartition("/")
    tail = f"/scenes/{scene}/vae/{name}" if scene else f"/vaes/{name}"
    found = []
    for cfg in sorted((archive / "runs").glob("*/config.json")):
        if str(json.loads(cfg.read_text()).get("vae") or "").endswith(tail):
            found.append(cfg.parent.name)
    return found


def check_trained(archive: Path, vae: Path, label: str) -> bool:
    """Whether the archived VAE is a trained model. One whose training stopped midway (an older version wrote
    those at the VAE's path, and the study then read it as trained) is not restored; archived runs that read it
    are refused, naming them, since their results are those of an untrained VAE."""
    why = unfinished(vae)
    if not why:
        return True
    runs = readers(archive, label)
    if runs:
        raise StudyError(
            f"the archive's VAE {label} is not a trained model ({why}), and archived runs read it: "
            f"{', '.join(runs)}. Remove those runs' folders and that VAE from {archive}; the study trains them again"
        )
    return False


def save_report(archive: Path, spec: StudySpec, root: Path) -> None:
    """Copy the study's settings and its report as it stands into the archive."""
    write_json(archive / "study.json", spec.to_dict())
    folder = study_dir(root, spec.name)
    for fname in REPORT_FILES:
        if (folder / fname).is_file():
            _copy(folder / fname, archive / fname)


def save_all(archive: Path, spec: StudySpec, root: Path, cells: Iterable[Cell]) -> None:
    """After a finished run: the inputs, the finished ``cells`` not archived yet (a finished run does not
    change; a restored one has no checkpoint to hash) and the report."""
    cells = list(cells)
    save_inputs(archive, spec, root)
    save_baselines(archive, spec, root)
    for cell in cells:
        name = spec.run_name(cell)
        if (run_path(root, name) / "metrics.json").is_file() and not archived(archive, spec, root, cell):
            save_run(archive, spec, root, cell)
    save_progress(archive, spec, root, cells)  # a run just archived drops its progress
    save_report(archive, spec, root)


def restore_inputs(archive: Path, spec: StudySpec, root: Path) -> list[str]:
    """The archived VAEs into their scenes (built first when missing); a different VAE there is refused."""
    from benchmark.run_inputs import prepare_scene

    pairs = []
    for scene in _scenes(spec):
        vaes = sorted((archive / "scenes" / scene / "vae").glob("*.safetensors"))
        if vaes:
            bundle = prepare_scene(scene, root)
            pairs += [(vae, bundle.path / "vae" / vae.name, f"{scene}/{vae.name}") for vae in vaes]
    pairs += [(archive / "vaes" / d.name, d, d.name) for d in _shared_vaes(spec, root)]
    done = []
    for vae, dest, label in pairs:
        if not vae.is_file() or not check_trained(archive, vae, label):
            continue
        if dest.is_file() and sha256_file(dest) != sha256_file(vae):
            raise StudyError(
                f"{dest} differs from the archive's {vae}: the archived runs read the archive's VAE; "
                "use another data root, or move that VAE away"
            )
        if not dest.is_file():
            _copy(vae, dest)
            done.append(f"restored VAE {label}")
    return done


def restore_run(archive: Path, spec: StudySpec, root: Path, cell: Cell) -> str | None:
    """The archived run into ``runs/`` and its entry onto the leaderboard; None when it is not archived or the
    data root has it already."""
    name = spec.run_name(cell)
    src, dest = archive / "runs" / name, run_path(root, name)
    if not (src / "metrics.json").is_file() or dest.exists():
        return None
    with atomic_dir(dest, "run") as tmp:
        for fname in RUN_JSON:
            write_json(tmp / fname, localised(json.loads((src / fname).read_text()), root))
        for item in src.rglob("*"):
            rel = item.relative_to(src)
            if item.is_file() and rel.name not in (*RUN_JSON, BOARD_FILE) and not rel.name.startswith("."):
                (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(item, tmp / rel)
    line = f"restored run {name}"
    if (src / BOARD_FILE).is_file():
        line += f" ({restore_entry(src / BOARD_FILE, root)})"
    return line


def restore_entry(path: Path, root: Path) -> str:
    """Record an archived leaderboard entry in the data root's store, on its benchmark (pinned first)."""
    from leaderboard import Store
    from leaderboard.benchmarks import prepare_benchmark
    from leaderboard.pending import FinishedEvaluation
    from leaderboard.submit import record_evaluation

    with gzip.open(path, "rt") as fh:
        done = FinishedEvaluation.from_dict(localised(json.load(fh), root))
    with Store.open(root) as store:
        prepare_benchmark(done.benchmark, store, root)
        done.db = str(store.path)
        return record_evaluation(store, done).status


def restore_baselines(archive: Path, root: Path) -> list[str]:
    """The archived baseline entries onto the data root's board; one the board cannot take is named, not fatal."""
    lines = []
    for path in sorted((archive / BASELINE_DIR).glob("*.json.gz")):
        label = path.name.removesuffix(".json.gz")
        try:
            status = restore_entry(path, root)
        except LeaderboardError as exc:  # e.g. the data root ranks another version of that baseline: its own stays
            lines.append(f"baseline entry {label} not restored: {exc}")
            continue
        if status == "ranked":
            lines.append(f"restored baseline entry {label}")
    return lines


def restore(archive: Path, spec: StudySpec, root: Path) -> list[str]:
    """Everything the archive holds that the data root lacks: VAEs, then runs with their entries, and the
    unfinished runs' progress (resumed by the study)."""
    lines = restore_inputs(archive, spec, root) + restore_baselines(archive, root)
    for cell in spec.all_cells():
        line = restore_run(archive, spec, root, cell) or restore_progress(archive, spec, root, cell)
        if line:
            lines.append(line)
    return lines


def adopt_archived_spec(archive: Path, name: str, root: Path) -> None:
    """A data root without study ``name``: take the archive's settings, so that the study continues with none
    given. An archive of another study is refused."""
    saved = archived_spec(archive)
    if saved is None:
        return
    if saved.name != name:
        raise StudyError(f"--archive {archive} holds study {saved.name!r}, not {name!r}")
    if not (study_dir(root, name) / "study.json").is_file():
        write_json(study_dir(root, name) / "study.json", saved.to_dict())
