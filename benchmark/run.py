"""``benchmark run``: scene, episodes and VAE (built or reused), PPO-LSTM training with a curriculum, greedy
test evaluation, and a run folder ``<data_root>/runs/<name>/`` with config, checkpoints, TensorBoard logs,
metrics.json, a training-curve PNG and a trajectories PNG.

The parts: ``benchmark.run_config`` (the typed config), ``run_inputs`` (scene, episodes, VAE, cache, env),
``run_plan`` (calibration, projection, what the budget buys), ``run_train``, ``run_evaluate`` and ``run_report``.

In a torchrun job (``benchmark run --nproc N``, ``benchmark.launch``) every process runs ``execute``: rank 0 claims
the run folder and prepares the scene, episodes, VAE and latent cache while the others wait, then every rank
trains its own envs (seed + rank) in rsl-rl's distributed PPO, and rank 0 alone writes the checkpoints, logs,
curves, history, manifest, leaderboard entry and metrics. The budget counts the env steps of all ranks.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from agents.policy import distributed, latest_checkpoint
from agents.policy.distributed import World
from agents.policy.inputs import DEFAULT_PROFILE
from astarnav_core.errors import AstarNavError
from astarnav_core.paths import data_root, writable_data_root
from benchmark.launch import check_nproc, check_world, in_job
from benchmark.presets import PRESET_OPTIONS, get_preset, option_flag
from benchmark.run_config import DEFAULT_ENV_ID, TASKS, RunConfig, check_seed, load_run_config
from benchmark.run_evaluate import evaluate_run
from benchmark.run_homes import prepare_homes
from benchmark.run_inputs import RunInputs, load_inputs, prepare_inputs, training_cache
from benchmark.run_plan import RunPlanner
from benchmark.run_report import report
from benchmark.run_reuse import adopt_training, resolve_trained_by
from benchmark.run_train import train
from benchmark.rundir import check_free, discard_unstarted, heartbeat, run_path
from benchmark.scene_spec import check_homes_exist, parse_scenes, scenes_label
from benchmark.schedule import unfinished_warning
from curricula import curriculum_names, curriculum_spec
from curricula.errors import CurriculumError
from scene_import.render_device import require_render_device
from tasks.vector import env_class

RUN_DEFAULTS: dict[str, Any] = {
    "task": "pointnav",
    "curriculum": "swp10",
    "preset": "cpu",
    "seed": 0,
    "env_id": DEFAULT_ENV_ID,
    "inputs": "default",
}
RESUME_CHECKED = (
    "task",
    "curriculum",
    "preset",
    "seed",
    "scene",
    "name",
    "obs",
    "env_id",
    "nproc",
    "inputs",
    "scenes",
    "benchmark",
)


def check_task(task: str, curriculum: str, env_id: str = DEFAULT_ENV_ID) -> None:
    """Unknown task, curriculum or env id names list the valid ones; every registered curriculum is accepted."""
    if task not in TASKS:
        raise AstarNavError(f"unknown task {task!r}; tasks: {', '.join(TASKS)}")
    try:
        curriculum_spec(curriculum)
    except CurriculumError:
        raise AstarNavError(f"unknown curriculum {curriculum!r}; curricula: {', '.join(curriculum_names())}") from None
    env_class(env_id)


def check_test_benchmark(name: str | None, env_id: str, root: Path) -> str:
    """``--benchmark NAME``: a benchmark of the run's env id (built in, registered or added on the data root), or
    "" (none given: the run is tested on its home's own benchmark, where it has one)."""
    if not name:
        return ""
    from leaderboard.benchmarks import get_benchmark

    bench = get_benchmark(name, root)
    if bench.env_id != env_id:
        raise AstarNavError(
            f"--benchmark {name}: its env is {bench.env_id}, the run's {env_id}; give a benchmark of {env_id}"
        )
    return bench.name


def resolve_init(init: str, root: Path) -> Path:
    """``--init``: a checkpoint file, or a run name (its latest checkpoint)."""
    p = Path(init).expanduser()
    if p.is_file():
        return p
    try:
        ckpt = latest_checkpoint(run_path(root, init) / "checkpoints")
    except AstarNavError:  # not a run name either
        ckpt = None
    if ckpt is None:
        raise AstarNavError(f"--init {init!r}: neither a checkpoint file nor a run with checkpoints")
    return ckpt


def check_resume_flags(args: Any, cfg: RunConfig, root: Path) -> None:
    """``--resume`` continues a run as configured: a flag that contradicts its config.json is refused, named.

    ``--budget`` is not checked: it may extend the run."""
    settings = cfg.settings()
    for key in RESUME_CHECKED:
        given, value = getattr(args, key, None), settings[key]
        if key == "scenes" and given is not None:
            given = list(parse_scenes(given))
        if given is not None and given != value:
            flag = option_flag(key)
            raise AstarNavError(
                f"--resume {args.resume}: {flag} {given} contradicts the run's {key} {value!r} "
                f"(its config.json); drop {flag}, or start a new run with --name"
            )
    if getattr(args, "minutes", None) is not None:
        raise AstarNavError(f"--resume {args.resume}: --minutes chooses a new run's budget; extend it with --budget")
    if getattr(args, "rebuild", False):
        raise AstarNavError(
            f"--resume {args.resume}: --rebuild trains again the VAE whose latents the run's policy reads; "
            "start a new run with --name"
        )
    for key in PRESET_OPTIONS:
        given, value = getattr(args, key, None), getattr(cfg.preset, key)
        if given is not None and given != value:
            flag = option_flag(key)
            raise AstarNavError(
                f"--resume {args.resume}: {flag} {given} contradicts the run's {value} (its config.json); drop {flag}"
            )
    if getattr(args, "trained_by", None) and str(resolve_trained_by(args.trained_by, root)) != cfg.trained_by:
        raise AstarNavError(
            f"--resume {args.resume}: --trained-by {args.trained_by} contradicts the run's "
            f"{cfg.trained_by!r} (its config.json); drop --trained-by"
        )
    if getattr(args, "init", None) and str(resolve_init(args.init, root)) != cfg.init:
        raise AstarNavError(
            f"--resume {args.resume}: --init {args.init} contradicts the run's init "
            f"{cfg.init!r} (its config.json); drop --init"
        )


def run_config(args: Any, root: Path) -> tuple[Path, RunConfig]:
    """The run folder and its config: new (refusing an existing folder) or, with ``--resume``, the saved one.

    ``--budget`` may extend a resumed run; the other options must agree with it. Unset options take
    ``RUN_DEFAULTS`` for a new run. Every option is checked here, before anything is written.
    """
    if getattr(args, "seed", None) is not None:
        check_seed(args.seed)
    if args.resume:
        run_dir = run_path(root, args.resume)
        cfg_path = run_dir / "config.json"
        if not cfg_path.is_file():
            raise AstarNavError(f"--resume {args.resume!r}: no run config {cfg_path}")
        cfg = load_run_config(cfg_path)
        check_resume_flags(args, cfg, root)
        check_cached_env(cfg.obs, cfg.env_id)
        return run_dir, cfg.with_changes(budget=int(args.budget)) if args.budget else cfg
    if getattr(args, "minutes", None) is not None and args.budget:
        raise AstarNavError("--minutes and --budget both choose the budget: give one")
    opts = {k: v if (v := getattr(args, k, None)) is not None else d for k, d in RUN_DEFAULTS.items()}
    check_task(opts["task"], opts["curriculum"], opts["env_id"])
    preset = get_preset(opts["preset"])
    if getattr(args, "minutes", None) is not None and getattr(args, "curriculum_scale", None) is not None:
        raise AstarNavError(
            "--minutes scales the curriculum with the budget it chooses: give --minutes or --curriculum-scale"
        )
    preset = replace(preset, **{k: float(v) for k in PRESET_OPTIONS if (v := getattr(args, k, None)) is not None})
    scenes = run_scenes(args, opts["task"], root)
    scene = scenes[0]
    if opts["task"] == "pointnav_tl" and not args.init:
        raise AstarNavError("--task pointnav_tl fine-tunes a trained policy: pass --init RUN or --init CHECKPOINT")
    inputs = "" if opts["inputs"] == DEFAULT_PROFILE else f"-{opts['inputs']}"
    label = scenes_label(scenes)
    name = args.name or f"{opts['task']}-{opts['curriculum']}-{label}-{opts['preset']}-s{opts['seed']}{inputs}"
    run_dir = run_path(root, name)
    cfg = RunConfig(
        name=name,
        task=opts["task"],
        curriculum=opts["curriculum"],
        scene=scene,
        seed=opts["seed"],
        env_id=opts["env_id"],
        budget=int(args.budget or preset.budget),
        preset=preset,
        obs=getattr(args, "obs", None) or preset.obs,
        init=str(resolve_init(args.init, root)) if args.init else None,
        nproc=distributed.world().size,
        inputs=opts["inputs"],
        scenes=scenes,
        benchmark=check_test_benchmark(getattr(args, "benchmark", None), opts["env_id"], root),
        trained_by=str(resolve_trained_by(args.trained_by, root)) if getattr(args, "trained_by", None) else None,
    )
    if continues(run_dir, cfg, getattr(args, "obs", None) is None):
        tqdm.write(f"run {name} exists with these settings: continuing it (as --resume {name} does)")
        args.resume = name
        return run_config(args, root)
    check_free(run_dir, name)
    check_cached_env(cfg.obs, cfg.env_id)
    if cfg.multi_home:
        check_multi_home(cfg, getattr(args, "nproc", None))
    return run_dir, cfg


def continues(run_dir: Path, cfg: RunConfig, obs_chosen: bool) -> bool:
    """Whether ``run_dir`` holds the run that ``cfg`` asks for, so that the same command run again (the README's
    main job, say) continues or reports it instead of refusing the name; any other folder is refused."""
    path = run_dir / "config.json"
    if run_dir.is_symlink() or not path.is_file():
        return False
    try:
        return cfg.same_run(load_run_config(path), obs_chosen)
    except AstarNavError:  # a config this version cannot read: refused below as any taken name is
        return False


def run_scenes(args: Any, task: str, root: Path) -> tuple[str, ...]:
    """The homes of a new run: ``--scenes SPEC`` (each one existing or buildable), else ``--scene`` or the task's
    default scene alone."""
    spec = getattr(args, "scenes", None)
    if spec is None:
        return (args.scene or TASKS[task],)
    if args.scene:
        raise AstarNavError(
            "--scene and --scenes both choose the homes: give --scene for one home, --scenes for several"
        )
    scenes = parse_scenes(spec)
    check_homes_exist(scenes, root, spec)
    return scenes


def check_multi_home(cfg: RunConfig, nproc: int | None) -> None:
    """What a multi-home run does not do (one line each): rendered training, a fine-tune, several processes."""
    homes = f"--scenes ({len(cfg.scenes)} homes)"
    if cfg.obs != "cached":
        raise AstarNavError(f"{homes}: multi-home training reads each home's latent cache; drop --obs {cfg.obs}")
    if cfg.init:
        raise AstarNavError(f"{homes}: --init fine-tunes a policy in one home; give --scene")
    if (nproc or 1) > 1 or cfg.nproc > 1:
        raise AstarNavError(f"{homes}: a multi-home run trains in one process; drop --nproc")
    if cfg.preset.num_envs < len(cfg.scenes):
        raise AstarNavError(
            f"{homes}: every home needs a training env and preset {cfg.preset.name!r} has {cfg.preset.num_envs}; "
            f"give at most {cfg.preset.num_envs} homes"
        )


def check_cached_env(obs: str, env_id: str) -> None:
    """Cached training reads latents rendered from the bundle as ``PointNav-v1`` renders it, so an env id whose class
    does not itself declare ``cache_compatible = True`` (a subclass may change lighting, scene or camera; it inherits
    PointNav-v1's code, not its promise) trains rendered or not at all."""
    if obs == "cached" and not vars(env_class(env_id)).get("cache_compatible", False):
        raise AstarNavError(
            f"--env-id {env_id}: cached training reads latents rendered as PointNav-v1 renders the scene, and "
            f"{env_id} may render otherwise (its class does not declare cache_compatible = True): train it with "
            "--obs rendered, or declare cache_compatible = True in the class if it renders as PointNav-v1 does"
        )


def plan_processes(args: Any) -> tuple[int, str]:
    """How many processes ``benchmark run`` starts (``--nproc``, else a resumed run's own count, else 1) and the
    run's name, after every check ``execute`` makes before it writes anything (bad options fail here, once)."""
    _, cfg = run_config(args, data_root(args.data_root))
    nproc = getattr(args, "nproc", None) or (cfg.nproc if args.resume else 1)
    check_nproc(nproc, bool(getattr(args, "force", False)), getattr(args, "device", None) or "cpu")
    return nproc, cfg.name


def training_device(name: str | None, w: World) -> str:
    """``--device``: ``cpu`` (default) or ``cuda`` (``cuda:<LOCAL_RANK>``: one GPU per process)."""
    name = name or "cpu"
    if name not in ("cpu", "cuda"):
        raise AstarNavError(f"unknown --device {name!r}; choose cpu or cuda")
    if name == "cuda":
        check_cuda()
        return f"cuda:{w.local_rank}"
    return "cpu"


def check_cuda() -> int:
    """The number of CUDA GPUs torch sees; raises (naming the way out) if there is none."""
    if not torch.cuda.is_available():
        raise AstarNavError(
            "--device cuda: torch sees no CUDA GPU on this machine (a CPU-only torch wheel, or "
            "no driver); train with --device cpu"
        )
    return torch.cuda.device_count()


@dataclass(frozen=True)
class RunOptions:
    """How this command runs the job (none of it changes the results)."""

    clock_start: float
    device: str
    rebuild_cache: bool
    rebuild: bool  # train the VAE again (and so rebuild its latent caches)
    choose_obs: bool  # a new run without --obs: the cheaper observations by projection
    minutes: float | None


def execute(args: Any) -> dict[str, Any]:
    """The main job; returns the metrics written to metrics.json (on rank 0; another rank of a torchrun job
    returns ``{"rank": r, "run_dir": ...}`` once it has trained)."""
    t0 = time.time()
    root = writable_data_root(args.data_root)
    nproc = getattr(args, "nproc", None)
    w = distributed.world()
    if in_job():
        check_world(nproc, w.size)
    elif nproc not in (None, 1):
        raise AstarNavError(
            f"--nproc {nproc}: execute() runs in one process; `benchmark run --nproc {nproc}` starts the torchrun job"
        )
    options = RunOptions(
        clock_start=t0,
        device=training_device(getattr(args, "device", None), w),
        rebuild_cache=bool(getattr(args, "rebuild_cache", False) or getattr(args, "rebuild", False)),
        rebuild=bool(getattr(args, "rebuild", False)),
        choose_obs=not args.resume and getattr(args, "obs", None) is None,
        minutes=getattr(args, "minutes", None),
    )

    def claim() -> tuple[Path, RunConfig]:
        run_dir, cfg = run_config(args, root)
        check_world(None, w.size, cfg.nproc)
        return run_dir, cfg

    if not w.distributed:
        run_dir, cfg = claim()
        done = finished_metrics(run_dir, cfg) if args.resume else None
        if done is not None:
            return done
        with discard_unstarted(run_dir), heartbeat(run_dir):
            return _run(run_dir, cfg, root, options, w)
    distributed.init(options.device)
    try:
        run_dir, cfg = distributed.share_from_main(claim, "set up the run")
        with discard_unstarted(run_dir) if w.main else contextlib.nullcontext():
            with heartbeat(run_dir) if w.main else contextlib.nullcontext():
                return _run(run_dir, cfg, root, options, w)
    finally:
        distributed.shutdown()


def finished_metrics(run_dir: Path, cfg: RunConfig) -> dict[str, Any] | None:
    """A resumed run with nothing left to do: its ``metrics.json``, when it was tested after training to the
    budget (a larger ``--budget`` trains it further instead). Nothing is calibrated, evaluated or rewritten."""
    try:
        metrics = json.loads((run_dir / "metrics.json").read_text())
        steps = int(metrics["train"]["steps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if steps < cfg.budget or "test" not in metrics:
        return None
    tqdm.write(f"run {cfg.name} is finished: its result, from its metrics.json (a larger --budget trains it on)")
    return metrics | {"run_dir": str(run_dir)}


def _prepare(
    run_dir: Path, cfg: RunConfig, root: Path, options: RunOptions, w: World
) -> tuple[RunConfig, RunInputs, Any, RunPlanner]:
    """Scene, episodes, plan, VAE, run folder with config.json and latent cache: made once (rank 0), then read by
    all. Returns the prepared config, the inputs, the latent cache (None on the rendered path) and the planner."""
    made: dict[str, Any] = {}
    choose_obs = options.choose_obs and not cfg.multi_home  # several homes train on their latent caches
    planner = RunPlanner(
        root, options.clock_start, choose_obs, options.minutes, options.rebuild_cache
    )  # rank 0's: it calibrates

    def prepare() -> RunConfig:
        if cfg.multi_home:
            prepared, made["inputs"] = prepare_homes(cfg, root, planner, options.rebuild, options.rebuild_cache)
        else:
            prepared, made["inputs"] = prepare_inputs(cfg, root, planner, options.rebuild)
        run_dir.mkdir(parents=True, exist_ok=True)
        prepared.save(run_dir / "config.json")
        adopt_training(run_dir, prepared)  # --trained-by: the finished run's checkpoint, checked, before the cache
        if prepared.obs == "cached":  # built (or checked) once, before any rank trains on it; shared when mapped
            made["cache"] = training_cache(prepared, made["inputs"], options.rebuild_cache, mmap=w.distributed)
        return prepared

    cfg = distributed.share_from_main(prepare, "prepare the scene, episodes, VAE and latent cache")
    inputs = made.get("inputs") or load_inputs(cfg, root)
    cache = made.get("cache")
    if cache is None and cfg.obs == "cached":
        cache = training_cache(cfg, inputs, readonly=True)
    return cfg, inputs, cache, planner


def _run(run_dir: Path, cfg: RunConfig, root: Path, options: RunOptions, w: World) -> dict[str, Any]:
    """Seed, prepare, train (every rank), then evaluate and report (rank 0)."""
    require_render_device()
    torch.manual_seed(cfg.seed + w.rank)
    np.random.seed(cfg.seed + w.rank)
    cfg, inputs, cache, planner = _prepare(run_dir, cfg, root, options, w)
    t_prep = time.time()
    trained = train(run_dir, cfg, inputs, root, cache, options.device, w, options.clock_start, options.rebuild_cache)
    t_train = time.time()
    distributed.shutdown()  # training is the only collective part: rank 0 evaluates alone
    if not w.main:
        return {"rank": w.rank, "run_dir": str(run_dir)}
    unfinished = unfinished_warning(inputs.curriculum, trained.curriculum)
    if unfinished:
        tqdm.write(f"warning: {unfinished}")
    evaluation = evaluate_run(run_dir, cfg, inputs, trained, root)
    seconds = {
        "prepare": t_prep - options.clock_start,
        "train": t_train - t_prep,
        "eval": time.time() - t_train,
    }
    metrics = report(
        run_dir,
        cfg,
        inputs,
        trained,
        evaluation,
        seconds,
        options.clock_start,
        planner.projection,
        planner.calibration,
        w.size,
        options.device,
    )
    return metrics | {"run_dir": str(run_dir)}
