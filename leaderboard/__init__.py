"""Leaderboard: submissions, held-out evaluation in a child process, SQLite ranking and a static site.

Public face::

    from leaderboard import submit, Store, leaderboard, build_site, prepare_benchmark, Manifest
"""

from .benchmarks import (
    DEFAULT_BENCHMARK,
    PROTOCOL,
    BenchmarkDef,
    PreparedBenchmark,
    benchmark_names,
    get_benchmark,
    prepare_benchmark,
    register_benchmark_def,
)
from .errors import LeaderboardError, StoreError, SubmissionRefused
from .evaluate import EvalLimits, EvalResult, evaluate
from .ranking import Entry, Estimate, confidence_interval, leaderboard, rank_entries, rich_table
from .registry import agent_kinds, register_agent_kind, register_kind
from .site import build_site
from .store import Store, default_db_path
from .submission import Manifest, Submission, load_submission, load_weights
from .submit import SubmitOutcome, submit, submit_baselines

__all__ = [
    "DEFAULT_BENCHMARK",
    "PROTOCOL",
    "BenchmarkDef",
    "Entry",
    "Estimate",
    "EvalLimits",
    "EvalResult",
    "LeaderboardError",
    "Manifest",
    "PreparedBenchmark",
    "Store",
    "StoreError",
    "Submission",
    "SubmissionRefused",
    "SubmitOutcome",
    "agent_kinds",
    "benchmark_names",
    "build_site",
    "confidence_interval",
    "default_db_path",
    "evaluate",
    "get_benchmark",
    "leaderboard",
    "load_submission",
    "load_weights",
    "prepare_benchmark",
    "rank_entries",
    "register_agent_kind",
    "register_benchmark_def",
    "register_kind",
    "rich_table",
    "submit",
    "submit_baselines",
]
