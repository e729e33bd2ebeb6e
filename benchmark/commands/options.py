"""Option helpers shared by the verbs: a verb's parser, ``--data-root`` (before or after an action word),
``--db``, the submission argument and the evaluation options of ``eval`` and ``submit``."""

from __future__ import annotations

import argparse

from astarnav_core.paths import DEFAULT_DATA_ROOT, ENV_VAR
from astarnav_core.seeds import SEED_MAX
from benchmark.validate import seconds_at_least, seed_int
from leaderboard import DEFAULT_BENCHMARK, EvalLimits, benchmark_names
from leaderboard.evaluate import WALL_FACTOR

DATA_ROOT_HELP = f"where scenes, runs and the leaderboard live (default: ${ENV_VAR} or {DEFAULT_DATA_ROOT})"


def common_parser() -> argparse.ArgumentParser:
    """Options every verb takes: ``--data-root``."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--data-root", default=None, metavar="DIR", help=DATA_ROOT_HELP)
    return common


def add_verb(
    sub: argparse._SubParsersAction, common: argparse.ArgumentParser, name: str, help: str, description: str | None
) -> argparse.ArgumentParser:
    """The parser of verb ``name``: ``common``'s options, ``help`` in the verb list, ``description`` in its --help."""
    return sub.add_parser(name, parents=[common], help=help, description=description)


def action_parser() -> argparse.ArgumentParser:
    """``--data-root`` for the action words of a verb (``episodes make``, ``scenes build``...): SUPPRESS keeps
    a value given before the action word (``episodes --data-root X make``) from being reset to the default."""
    late = argparse.ArgumentParser(add_help=False)
    late.add_argument("--data-root", default=argparse.SUPPRESS, metavar="DIR", help=DATA_ROOT_HELP)
    return late


def add_db_option(p: argparse.ArgumentParser, late: bool = False) -> None:
    """``--db FILE``: the leaderboard database (``late``: an action word's, keeping a value given before it)."""
    p.add_argument(
        "--db",
        default=argparse.SUPPRESS if late else None,
        metavar="FILE",
        help="leaderboard database (default <data-root>/leaderboard.sqlite)",
    )


def add_target_argument(p: argparse.ArgumentParser) -> None:
    """The positional submission: a run folder, a checkpoint or a manifest."""
    p.add_argument(
        "target",
        metavar="RUN_OR_CHECKPOINT",
        help="a run folder (with manifest.json), a checkpoint (.pt/.safetensors) or a manifest .json",
    )


def add_eval_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``submit`` and ``eval``."""
    p.add_argument(
        "--benchmark",
        default=DEFAULT_BENCHMARK,
        metavar="NAME",
        help=f"benchmark to play (default {DEFAULT_BENCHMARK}; known: {', '.join(benchmark_names())}; "
        "`benchmark leaderboard add` makes more)",
    )
    p.add_argument(
        "--manifest", default=None, metavar="JSON", help="manifest of a bare checkpoint (default: X.json beside X.pt)"
    )
    add_db_option(p)
    _add_seconds_option(
        p,
        "--episode-timeout",
        EvalLimits.MIN_EPISODE_S,
        EvalLimits.episode_s,
        "one episode (of the evaluator's CPU time, so other jobs do not fail an agent; a blocked step fails)",
    )
    _add_seconds_option(
        p,
        "--timeout",
        EvalLimits.MIN_TOTAL_S,
        EvalLimits.total_s,
        f"the whole evaluation (of the evaluator's CPU time; ended after {WALL_FACTOR:g}x this in wall time)",
    )
    p.add_argument("--seed", type=seed_int, default=0, help=f"evaluation seed, 0..{SEED_MAX} (default 0)")


def _add_seconds_option(p: argparse.ArgumentParser, flag: str, minimum: float, default: float, what: str) -> None:
    """``flag S``: the seconds ``what`` may take, at least ``minimum``."""
    p.add_argument(
        flag,
        type=seconds_at_least(minimum),
        default=default,
        metavar="S",
        help=f"seconds {what} may take (at least {minimum:g}; default %(default)s)",
    )


def limits_from(args: argparse.Namespace, **kw) -> EvalLimits:
    return EvalLimits(episode_s=args.episode_timeout, total_s=args.timeout, **kw)
