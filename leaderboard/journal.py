"""An evaluation's journal: the episodes it has finished, so that one killed part way resumes where it stopped.

The parent appends each episode the child streams, as one JSON line, to
``<data_root>/evaluations/<benchmark>-<sha>-s<seed>.jsonl`` (flushed and synced, so a ``kill -9`` loses at most
the line being written). The first line is the journal's key: the submission's sha256, the benchmark and the
sha256 of its episodes, the seed and what else shapes the result. The same evaluation started again reads the
episodes back and the child plays from the next one; a journal of another key, or one that cannot be read, is
started afresh. A deterministic agent's episode does not depend on which env of the batch plays it or after which
episode (``agents.evaluate.play_episodes``), so for the oracle or a greedy policy on the VAE's mean a resumed
evaluation records what one played straight through records; an agent that draws random numbers (the random
baseline, a policy sampling z) makes fresh draws after the resume, as it would with another batch size. The
journal is removed once the evaluation is recorded (or kept pending). It is the evaluator's own file, in the
operator's data root: nothing in it comes from a submission's files.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any

from astarnav_core.paths import data_root

from .pending import json_scalar

JOURNAL_DIR = "evaluations"
FORMAT = "astarnav-eval-journal/1"


class EvalJournal:
    """The finished episodes of one evaluation (``key``), read back by ``load`` and extended by ``append``."""

    def __init__(self, path: Path, key: dict[str, Any]) -> None:
        self.path, self.key = Path(path), json.loads(json.dumps(key, default=json_scalar))
        self.cpu_s = 0.0  # the CPU seconds the earlier parts used (the total limit counts them)

    @classmethod
    def for_evaluation(cls, root: str | Path | None, key: dict[str, Any]) -> EvalJournal:
        """The journal of the evaluation ``key`` (its ``benchmark``, ``sha256`` and ``seed`` name the file)."""
        name = f"{key['benchmark']}-{str(key['sha256'])[:16]}-s{key['seed']}.jsonl"
        return cls(data_root(root) / JOURNAL_DIR / name, key)

    def load(self) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
        """The episodes (in order from the first) and trajectories recorded so far; none, and the file started
        again, when it is missing, unreadable or of another evaluation."""
        episodes, trajectories = [], []
        try:
            lines = self.path.read_text(encoding="utf-8").splitlines()
            head = json.loads(lines[0]) if lines else {}
        except (OSError, ValueError):
            lines, head = [], {}
        if head.get("format") == FORMAT and head.get("key") == self.key:
            for line in lines[1:]:
                try:
                    rec = json.loads(line)
                except ValueError:
                    break  # the line a kill cut short: that episode is played again
                if not isinstance(rec, dict) or rec.get("index") != len(episodes):
                    break
                episodes.append(rec["episode"])
                if rec.get("trajectory") is not None:
                    trajectories.append(rec["trajectory"])
                self.cpu_s = float(rec.get("cpu_s", self.cpu_s))
        self._start(episodes, trajectories)
        return episodes, trajectories

    def _start(self, episodes: list[dict[str, Any]], trajectories: list[dict[str, Any]]) -> None:
        """Rewrite the file as its key and the episodes kept (drops a torn last line and anything after it)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(json.dumps({"format": FORMAT, "key": self.key}) + "\n")
            for i, ep in enumerate(episodes):  # the trajectories kept are those of the first episodes
                traj = trajectories[i] if i < len(trajectories) else None
                fh.write(json.dumps({"index": i, "episode": ep, "trajectory": traj, "cpu_s": self.cpu_s}) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)

    def append(self, index: int, episode: dict[str, Any], trajectory: dict[str, Any] | None, cpu_s: float) -> None:
        """Record one finished episode (``cpu_s``: the CPU seconds the evaluation has used in all)."""
        rec = {"index": index, "episode": episode, "trajectory": trajectory, "cpu_s": cpu_s}
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(rec, default=json_scalar) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def discard(self) -> None:
        """Remove the journal (the evaluation is recorded, kept pending or refused), and its folder once empty."""
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        with contextlib.suppress(OSError):
            self.path.parent.rmdir()
