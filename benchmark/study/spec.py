"""A study's settings: which curricula, seeds, preset and budget; saved as ``studies/NAME/study.json``.

A study is a grid of ordinary ``benchmark run`` runs, one per (curriculum, seed), named as ``benchmark run``
names them, so a study reuses any finished run with the same settings (the main job's included). A study
folder made with other settings is refused, naming the setting that differs.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from agents.policy.inputs import DEFAULT_PROFILE, get_input_profile
from astarnav_core.atomic import write_json
from astarnav_core.errors import AstarNavError
from astarnav_core.paths import check_name
from benchmark.presets import PRESET_OPTIONS, get_preset
from benchmark.rundir import run_path
from curricula import CURRICULA, CurriculumError, curriculum_names
from curricula.schedules import check_scale
from scene_import.families import scenes_label

from .homes import home_set, parse_homes, scenes_as_homes

DEFAULT_CURRICULA = ("pointnav", "wp4", "swp10", "fwp")
TRANSFER_CURRICULUM = "swp10"  # the paper's TL-SWP: Quantico -> Pleasant, on the benchmark's ``transfer_to``
DEFAULT_SCENE = "quantico-0"
DEFAULT_SEEDS = 3
BASELINE_CURRICULUM = "pointnav"  # every other curriculum is compared with it, episode by episode


class StudyError(AstarNavError):
    """Bad study settings, or settings that contradict the study folder's."""


def parse_curricula(text: str) -> tuple[str, ...]:
    """``pointnav,wp4,swp10``: known curriculum names, in order, each once."""
    names = [t.strip().lower() for t in str(text).split(",") if t.strip()]
    if not names:
        raise StudyError(f"--curricula {text!r}: name at least one curriculum ({', '.join(curriculum_names())})")
    unknown = [n for n in names if n not in CURRICULA]  # every registered curriculum, as `benchmark run` takes
    if unknown:
        raise StudyError(f"--curricula: unknown curriculum {unknown[0]!r}; curricula: {', '.join(curriculum_names())}")
    if len(set(names)) != len(names):
        raise StudyError(f"--curricula {text!r} names a curriculum twice")
    return tuple(names)


def parse_seeds(text: str) -> tuple[int, ...]:
    """``3`` (seeds 0, 1, 2) or a list ``0,1,5`` of distinct integers >= 0."""
    parts = [t.strip() for t in str(text).split(",") if t.strip()]
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise StudyError(
            f"--seeds {text!r}: seeds are integers, a count (3: seeds 0, 1, 2) or a list (0,1,2)"
        ) from None
    if not values:
        raise StudyError(f"--seeds {text!r}: give a count (3) or a list (0,1,2)")
    if len(values) == 1 and "," not in str(text):
        if values[0] < 1:
            raise StudyError(f"--seeds {text!r}: a seed count must be >= 1")
        return tuple(range(values[0]))
    if any(v < 0 for v in values) or len(set(values)) != len(values):
        raise StudyError(f"--seeds {text!r}: seeds must be distinct integers >= 0")
    return tuple(values)


@dataclass(frozen=True)
class Cell:
    """One run of a study, as ``benchmark run`` is asked for it; ``label`` is its row in the tables."""

    label: str
    task: str
    curriculum: str
    scene: str
    seed: int
    init_from: str | None = None  # a grid row: this run fine-tunes that row's best run (by test SPL)
    scenes: tuple[str, ...] = ()  # the homes it trains in, ``scene`` first (empty: ``scene`` alone)
    transfer: bool = False  # a ``--transfer`` run, after the grid, tested in its own home

    @property
    def training(self) -> tuple[str, ...]:
        """The homes the run trains in."""
        return self.scenes or (self.scene,)

    @property
    def homes(self) -> int:
        return len(self.training)


def scratch_label(curriculum: str) -> str:
    """The row of a transfer cell that trains ``curriculum`` from a random policy in the other home."""
    return f"scratch-{curriculum}"


@dataclass(frozen=True)
class StudySpec:
    """Everything that decides a study's results (``--jobs`` does not: it only decides how fast)."""

    name: str
    curricula: tuple[str, ...]
    seeds: tuple[int, ...]
    preset: str
    budget: int
    task: str = "pointnav"
    scene: str = DEFAULT_SCENE
    transfer: bool = False
    inputs: str = DEFAULT_PROFILE  # the agent input profile of every run (agents.policy.inputs)
    homes: tuple[int, ...] = ()  # ``--homes``: training-home counts, a grid per count (empty: ``scene`` alone)
    benchmark: str = ""  # ``--benchmark``: what every run is tested on ("": the scene's own benchmark)
    lattice_spacing: float = 0.0  # ``--lattice-spacing`` of every run (0: the preset's)
    curriculum_scale: float = 0.0  # ``--curriculum-scale`` of every run (0: the preset's)

    def __post_init__(self) -> None:
        check_name(self.name, "study name")

    def run_name(self, cell: Cell) -> str:
        """The run's folder name: ``benchmark run``'s default, plus the budget when it is not the preset's, the
        lattice spacing and curriculum scale when given, the source's home count of a homes study's TL-SWP and the
        test benchmark when it is not the home's own."""
        name = f"{cell.task}-{cell.curriculum}-{scenes_label(cell.training)}-{self.preset}-s{cell.seed}"
        name += "" if self.inputs == DEFAULT_PROFILE else f"-{self.inputs}"
        name += "" if self.budget == get_preset(self.preset).budget else f"-b{self.budget}"
        name += f"-l{self.lattice_spacing:g}" if self.lattice_spacing else ""
        name += f"-c{self.curriculum_scale:g}" if self.curriculum_scale else ""
        if self.homes and cell.init_from:  # one TL-SWP run per source home count
            name += f"-from-x{next(c.homes for c in self.cells() if c.label == cell.init_from)}"
        bench = self.tested_on(cell).removeprefix(f"{self.task}-")  # pointnav-unseen-v1: -on-unseen-v1
        return name + (f"-on-{bench}" if bench else "")

    def cells(self) -> list[Cell]:
        """Every (curriculum, seed) of the grid, seed-major: a study stopped early has every curriculum once.
        With ``homes``, one such grid per home count, smallest first (its shared VAE and caches are made just
        before its runs, so a larger count costs nothing until the smaller ones are done)."""
        if not self.homes:
            return [Cell(c, self.task, c, self.scene, s) for s in self.seeds for c in self.curricula]
        return [
            Cell(f"{c} x{n}", self.task, c, self.scene, s, scenes=home_set(self.scene, n) if n > 1 else ())
            for n in self.homes
            for s in self.seeds
            for c in self.curricula
        ]

    def transfer_cells(self) -> list[Cell]:
        """``--transfer``: TL-SWP (fine-tune the best SWP-10 run on the other home), SWP-10 from scratch there (the
        paper's comparison) and plain PointNav from scratch there (the fair reference: no schedule to outrun when
        the budget buys fewer episodes in a larger home), at the same budget, first seed; all tested on the
        transfer benchmark. Run after the grid.

        With ``homes``: the other home is the family's next seed after the largest set's (a home no run trained
        in, tested on its own test episodes), and TL-SWP starts once from the smallest and once from the largest
        home count's best SWP-10 run."""
        if not self.transfer:
            return []
        seed = self.seeds[0]
        if self.homes:
            there = home_set(self.scene, max(self.homes) + 1)[-1]
            label, tl = f"{TRANSFER_CURRICULUM} x", f"tl-{TRANSFER_CURRICULUM} x"
            sources = {f"{tl}{n}": f"{label}{n}" for n in dict.fromkeys((min(self.homes), max(self.homes)))}
        else:
            there = transfer_scene(self.task, self.scene)
            sources = {f"tl-{TRANSFER_CURRICULUM}": TRANSFER_CURRICULUM}
        fine_tunes = [
            Cell(row, "pointnav_tl", TRANSFER_CURRICULUM, there, seed, init_from=src, transfer=True)
            for row, src in sources.items()
        ]
        scratch = [
            Cell(scratch_label(c), "pointnav", c, there, seed, transfer=True)
            for c in (TRANSFER_CURRICULUM, BASELINE_CURRICULUM)
        ]
        return [*fine_tunes, *scratch]

    def all_cells(self) -> list[Cell]:
        """The grid's cells, then the transfer's."""
        return [*self.cells(), *self.transfer_cells()]

    def transfer_reference(self) -> str:
        """The transfer row every TL-SWP row is paired with: SWP-10 from scratch in the same home (the paper's)."""
        return scratch_label(TRANSFER_CURRICULUM)

    def tested_on(self, cell: Cell) -> str:
        """``--benchmark`` for a grid cell ("" for a transfer cell, tested in its own home, and without one)."""
        return "" if cell.transfer else self.benchmark

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StudySpec:
        known = {f.name for f in fields(cls)}
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if k in known})


def study_benchmark(task: str, scene: str) -> str:
    """The built-in benchmark a study's grid on ``scene`` is tested on (StudyError for a scene without one)."""
    from benchmark.record import benchmark_for
    from leaderboard.benchmarks import builtin_benchmarks

    name = benchmark_for(task, scene)
    if name is None:
        scenes = sorted({b.scene for b in builtin_benchmarks() if b.transfer_to})
        raise StudyError(f"--scene {scene!r} has no built-in benchmark to test on; study scenes: {', '.join(scenes)}")
    return name


def cell_benchmark(spec: StudySpec, cell: Cell, root: Path | None = None) -> str | None:
    """The benchmark a cell's run is tested and ranked on: the study's ``--benchmark``, else its home's own."""
    from benchmark.record import benchmark_for

    return spec.tested_on(cell) or benchmark_for(cell.task, cell.scene, root=root)


def transfer_scene(task: str, scene: str) -> str:
    """The other home of ``scene``'s benchmark (its ``transfer_to``): where TL-SWP and its scratch row train."""
    from leaderboard.benchmarks import builtin_benchmarks, get_benchmark

    bench = get_benchmark(study_benchmark(task, scene))
    if not bench.transfer_to:
        homes = sorted(b.scene for b in builtin_benchmarks() if b.transfer_to)
        raise StudyError(
            f"--transfer: benchmark {bench.name!r} names no transfer home; scenes with one: {', '.join(homes)}"
        )
    return get_benchmark(bench.transfer_to).scene


def check_new_spec(spec: StudySpec) -> None:
    """What a new study cannot do, refused before anything runs: a transfer without its SWP-10 row, or of a
    one-home grid tested elsewhere; training homes a benchmark holds out; a run name too long."""
    from leaderboard.held_out import check_trainable

    if spec.transfer and TRANSFER_CURRICULUM not in spec.curricula:
        raise StudyError(
            f"--transfer fine-tunes the best {TRANSFER_CURRICULUM} run: add {TRANSFER_CURRICULUM} to --curricula"
        )
    if spec.transfer and spec.benchmark and not spec.homes:
        raise StudyError(
            "--transfer fine-tunes a one-home grid's best run on its benchmark's other home: "
            "give it without --benchmark, or with --homes"
        )
    cells = spec.all_cells()
    check_trainable(dict.fromkeys(h for c in cells for h in c.training))
    for cell in cells:  # a run name the settings make too long is refused now, not after the first runs
        check_name(spec.run_name(cell), "run name")


def dropped_runs(old: StudySpec, new: StudySpec) -> list[str]:
    """The run names of ``old``'s cells (grid and transfer) that ``new`` does not have."""
    keep = {new.run_name(c) for c in new.all_cells()}
    return [name for c in old.all_cells() if (name := old.run_name(c)) not in keep]


def narrow_homes(saved: StudySpec, homes: tuple[int, ...], has_run: Callable[[str], bool], where: str) -> StudySpec:
    """``saved`` with fewer home counts (``--homes`` a subset of the saved ones), so that a study the budget
    cannot finish still ends, with its transfer on the largest count kept. Refused when ``where`` (a data root
    or an archive; ``has_run`` asks it) holds a run of a cell the narrower grid drops: nothing made is lost."""
    if not saved.homes or not set(homes) < set(saved.homes):
        return saved  # not fewer counts: compared as any other setting
    narrowed = replace(saved, homes=homes)
    made = [name for name in dropped_runs(saved, narrowed) if has_run(name)]
    if made:
        raise StudyError(
            f"--homes {','.join(map(str, homes))}: {where} has {len(made)} run(s) of the cells it would drop "
            f"(first: {made[0]}); keep --homes {','.join(map(str, saved.homes))}, or move those runs away"
        )
    check_new_spec(narrowed)
    return narrowed


def study_dir(root: Path, name: str) -> Path:
    return Path(root) / "studies" / check_name(name, "study name")


def resolve_spec(
    name: str,
    root: Path,
    curricula: str | None = None,
    seeds: str | None = None,
    preset: str | None = None,
    budget: int | None = None,
    transfer: bool | None = None,
    inputs: str | None = None,
    scene: str | None = None,
    homes: str | None = None,
    benchmark: str | None = None,
    lattice_spacing: float | None = None,
    scenes: str | None = None,
    curriculum_scale: float | None = None,
) -> StudySpec:
    """The study's settings: those given, the rest from its ``study.json`` (or the defaults for a new study).

    A given setting that differs from the saved one is refused, named, before anything runs or is written.
    ``scenes`` (``FAMILY:A-B``) is ``scene`` FAMILY-A with ``homes`` B-A+1.
    """
    saved_path = study_dir(root, name) / "study.json"
    saved = load_spec(saved_path)
    given: dict[str, Any] = {}
    if curricula is not None:
        given["curricula"] = parse_curricula(curricula)
    if seeds is not None:
        given["seeds"] = parse_seeds(seeds)
    if preset is not None:
        get_preset(preset)
        given["preset"] = preset
    if budget is not None:
        given["budget"] = int(budget)
    if transfer:
        given["transfer"] = True
    if inputs is not None:
        given["inputs"] = get_input_profile(inputs).name
    if scenes is not None:
        if scene is not None or homes is not None:
            raise StudyError("--scenes names the homes: give it without --scene and --homes")
        scene, count = scenes_as_homes(scenes)
        given["homes"] = (count,)
    if benchmark is not None:
        from benchmark.run import check_test_benchmark
        from benchmark.run_config import DEFAULT_ENV_ID

        given["benchmark"] = check_test_benchmark(benchmark, DEFAULT_ENV_ID, root)
    if scene is not None:
        if benchmark:  # tested elsewhere: any home trains
            check_name(scene, "--scene")
        else:
            study_benchmark("pointnav", scene)
        given["scene"] = scene
    if homes is not None:
        given["homes"] = parse_homes(homes)
    if lattice_spacing is not None:
        if not lattice_spacing > 0:
            raise StudyError(f"--lattice-spacing {lattice_spacing}: must be > 0 (metres)")
        given["lattice_spacing"] = float(lattice_spacing)
    if curriculum_scale is not None:
        try:
            given["curriculum_scale"] = check_scale(curriculum_scale)
        except CurriculumError as exc:
            raise StudyError(f"--curriculum-scale: {exc}") from None
    if saved is None:
        p = given.get("preset", "cpu")
        spec = StudySpec(
            name,
            given.get("curricula", DEFAULT_CURRICULA),
            given.get("seeds", tuple(range(DEFAULT_SEEDS))),
            p,
            given.get("budget", get_preset(p).budget),
            scene=given.get("scene", DEFAULT_SCENE),
            transfer=bool(transfer),
            **{k: given[k] for k in ("inputs", "homes", "benchmark", *PRESET_OPTIONS) if k in given},
        )
        check_new_spec(spec)
        return spec
    if given.get("transfer") and not saved.transfer:  # adds two runs after the grid; changes none of it
        if TRANSFER_CURRICULUM not in saved.curricula:
            raise StudyError(f"--transfer fine-tunes the best {TRANSFER_CURRICULUM} run, and study {name!r} has none")
        saved = replace(saved, transfer=True)
        check_new_spec(saved)
    if "homes" in given:
        saved = narrow_homes(saved, given["homes"], lambda run: run_path(root, run).exists(), f"data root {root}")
    if "preset" in given and "budget" not in given and given["preset"] != saved.preset:
        given["budget"] = get_preset(given["preset"]).budget
    for key, value in given.items():
        old = getattr(saved, key)
        if value != old:
            show = lambda v: ",".join(map(str, v)) if isinstance(v, tuple) else v  # noqa: E731
            flag = lambda k: k.replace("_", "-")  # noqa: E731
            raise StudyError(
                f"study {name!r} was made with --{flag(key)} {show(old)}, not {show(value)} "
                f"({saved_path}): drop --{flag(key)} to continue it, or start a new study name"
            )
    return saved


def load_spec(path: Path) -> StudySpec | None:
    """The settings saved in ``path`` (a ``study.json``); None when there is none."""
    return StudySpec.from_dict(json.loads(path.read_text())) if path.is_file() else None


def save_spec(spec: StudySpec, root: Path) -> Path:
    path = study_dir(root, spec.name) / "study.json"
    write_json(path, spec.to_dict())
    return path
