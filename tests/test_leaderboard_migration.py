"""The store's schema versions: a version-1 file (written here with version 1's own DDL, as the old code wrote it)
is migrated on open, atomically and after a backup; a newer file is refused; the ranking reads the same."""

from __future__ import annotations

import hashlib
import json
import sqlite3

import numpy as np
import pytest

from leaderboard import Store, StoreError, leaderboard
from leaderboard import schema as schema_module
from leaderboard.ranking import COLUMNS, table_rows
from leaderboard.schema import SCHEMA_VERSION

BENCH = "bench-migrate-v1"
SHA_EP = "e" * 64
V1_COLUMNS = (
    "success",
    "spl",
    "softspl",
    "distance_to_goal",
    "path_length",
    "steps",
    "collisions",
    "geodesic_distance",
)
V1_DDL = f"""
CREATE TABLE schema_version (version INTEGER NOT NULL);
CREATE TABLE benchmarks (
    name TEXT PRIMARY KEY, scene TEXT NOT NULL, episodes_path TEXT NOT NULL,
    episodes_sha256 TEXT NOT NULL, n_episodes INTEGER NOT NULL, protocol TEXT NOT NULL,
    created TEXT NOT NULL);
CREATE TABLE submissions (
    id INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL, checkpoint_sha256 TEXT NOT NULL,
    benchmark TEXT NOT NULL REFERENCES benchmarks(name), episodes_sha256 TEXT NOT NULL,
    manifest TEXT NOT NULL, source TEXT, eval_seconds REAL NOT NULL, created TEXT NOT NULL,
    UNIQUE (checkpoint_sha256, benchmark));
CREATE INDEX submissions_name ON submissions(name);
CREATE TABLE episodes (
    submission_id INTEGER NOT NULL REFERENCES submissions(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL, episode_id TEXT, {", ".join(f"{m} REAL NOT NULL" for m in V1_COLUMNS)},
    PRIMARY KEY (submission_id, idx));
CREATE TABLE trajectories (
    submission_id INTEGER NOT NULL REFERENCES submissions(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL, data TEXT NOT NULL, PRIMARY KEY (submission_id, idx));
CREATE TABLE failures (
    id INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL, checkpoint_sha256 TEXT NOT NULL,
    benchmark TEXT NOT NULL, reason TEXT NOT NULL, detail TEXT NOT NULL, manifest TEXT NOT NULL,
    created TEXT NOT NULL);
INSERT INTO schema_version VALUES (1);
"""  # version 1 as first released: before plugin metrics (no episode_metrics table)
SUBMISSIONS = {"mid": (0.6, 0.7), "best": (0.9, 0.9), "worst": (0.2, 0.5), "lucky-few": (1.0, 1.0)}
MANIFEST = '{"agent_kind": "policy", "curriculum": "swp10", "training_steps": 1000, "wall_time_s": 60.0}'


def episode_rows(name: str) -> list[dict]:
    p, scale = SUBMISSIONS[name]
    rng = np.random.default_rng(len(name))
    n = 3 if name == "lucky-few" else 40  # a partial entry too
    success = (rng.random(n) < p).astype(float)
    spl = success * np.clip(rng.normal(scale, 0.05, n), 0, 1)
    return [
        dict(zip(V1_COLUMNS, (s, q, min(1.0, q + 0.1), 1 - s, 5.0, 40.0, 1.0, 4.0), strict=True), episode_id=str(i))
        for i, (s, q) in enumerate(zip(success, spl, strict=True))
    ]


def write_v1(path) -> None:
    """A version-1 file with a benchmark, four submissions, their episodes and a failure, as version 1 wrote it."""
    conn = sqlite3.connect(path)
    conn.executescript(V1_DDL)
    conn.execute(
        "INSERT INTO benchmarks VALUES (?, ?, ?, ?, ?, ?, ?)",
        (BENCH, "scene-0", "/x/test.json.gz", SHA_EP, 40, '{"max_steps": 500}', "2025-01-01T00:00:00Z"),
    )
    for i, name in enumerate(SUBMISSIONS):
        cur = conn.execute(
            "INSERT INTO submissions (name, checkpoint_sha256, benchmark, episodes_sha256, manifest, source, "
            "eval_seconds, created) VALUES (?, ?, ?, ?, ?, NULL, 1.0, ?)",
            (name, f"{i:064x}", BENCH, SHA_EP, MANIFEST, "2025-01-01T00:00:00Z"),
        )
        cols = ", ".join(V1_COLUMNS)
        conn.executemany(
            f"INSERT INTO episodes (submission_id, idx, episode_id, {cols}) VALUES (?, ?, ?, {', '.join('?' * 8)})",
            [
                (cur.lastrowid, k, e["episode_id"], *(e[m] for m in V1_COLUMNS))
                for k, e in enumerate(episode_rows(name))
            ],
        )
    conn.execute(
        "INSERT INTO failures (name, checkpoint_sha256, benchmark, reason, detail, manifest, created) "
        "VALUES ('broken', ?, ?, 'NaN action', 'detail', '{}', '2025-01-01T00:00:00Z')",
        ("f" * 64, BENCH),
    )
    conn.commit()
    conn.close()


def sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def tables(conn: sqlite3.Connection) -> set[str]:
    return {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}


def test_a_version_1_file_is_migrated_on_open_with_a_backup(tmp_path):
    path = tmp_path / "lb.sqlite"
    write_v1(path)
    before = sha(path)
    with Store(path) as store:
        assert store.conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 2
        assert store.conn.execute("SELECT version FROM schema_version").fetchone()[0] == SCHEMA_VERSION
        assert "episode_metrics" in tables(store.conn)
        assert [s["name"] for s in store.submissions()] == list(SUBMISSIONS)  # rows kept
        assert [f["reason"] for f in store.failures()] == ["NaN action"]
        for sub in store.submissions():
            kept = store.episodes(sub["id"])
            assert [{m: r[m] for m in (*V1_COLUMNS, "episode_id")} for r in kept] == episode_rows(sub["name"])
        store.add_submission(  # and it takes new ones, plugin metrics included
            "new", "a" * 64, BENCH, SHA_EP, {"agent_kind": "policy"}, [dict(episode_rows("mid")[0], extra=2.0)], 1.0
        )
        new_id = store.find_submission("a" * 64, BENCH)["id"]
        assert store.episodes(new_id)[0]["extra"] == 2.0
    backup = tmp_path / "lb.sqlite.v1.bak"
    assert backup.is_file()
    old = sqlite3.connect(backup)
    assert "episode_metrics" not in tables(old) and old.execute("SELECT version FROM schema_version").fetchone()[0] == 1
    assert old.execute("SELECT COUNT(*) FROM episodes").fetchone()[0] == 3 * 40 + 3
    old.close()
    assert sha(path) != before
    Store(path).close()  # opening again migrates nothing more
    assert sorted(p.name for p in tmp_path.glob("*.bak")) == ["lb.sqlite.v1.bak"]


def test_the_ranking_of_a_migrated_file_is_the_ranking_of_the_same_results(tmp_path):
    """Same entries, order, groups and cells as a store made now from the same episodes; the columns as before."""
    assert COLUMNS == ("#", "name", "agent", "SPL", "success", "SoftSPL", "episodes", "train steps", "wall time",
                       "curriculum", "inputs", "trained on")  # fmt: skip
    write_v1(tmp_path / "old.sqlite")
    fresh = Store(tmp_path / "new.sqlite")
    fresh.register_benchmark(BENCH, "scene-0", "/x/test.json.gz", SHA_EP, 40, {"max_steps": 500})
    for i, name in enumerate(SUBMISSIONS):
        fresh.add_submission(name, f"{i:064x}", BENCH, SHA_EP, json.loads(MANIFEST), episode_rows(name), 1.0)
    with Store(tmp_path / "old.sqlite") as migrated:
        old_entries = leaderboard(migrated, BENCH)
    new_entries = leaderboard(fresh, BENCH)
    fresh.close()
    assert [(e.name, e.rank, e.partial) for e in old_entries] == [
        ("best", 1, False),
        ("mid", 2, False),
        ("worst", 3, False),
        ("lucky-few", 1, True),
    ]
    assert table_rows(old_entries) == table_rows(new_entries)
    best = np.array([e["spl"] for e in episode_rows("best")])
    assert table_rows(old_entries)[0][3] == f"{best.mean():.3f} ± {1.96 * best.std(ddof=1) / np.sqrt(40):.3f}"


def test_a_read_only_open_reads_an_old_file_without_touching_it(tmp_path):
    path = tmp_path / "lb.sqlite"
    write_v1(path)
    before = sha(path)
    with Store(path, readonly=True) as store:
        assert [e.name for e in leaderboard(store, BENCH)] == ["best", "mid", "worst", "lucky-few"]
        assert "episode_metrics" in tables(store.conn)
        with pytest.raises(StoreError, match="cannot write to the database"):
            store.add_failure("x", "4" * 64, BENCH, "crashed", "detail", {})
    assert sha(path) == before and not list(tmp_path.glob("*.bak"))


def test_a_failed_migration_leaves_the_file_as_it_was(tmp_path, monkeypatch):
    path = tmp_path / "lb.sqlite"
    write_v1(path)

    def half_done(cur: sqlite3.Cursor) -> None:
        cur.execute(schema_module.TABLES["episode_metrics"])
        raise sqlite3.OperationalError("disk I/O error")

    monkeypatch.setitem(schema_module.MIGRATIONS, 1, half_done)
    with pytest.raises(StoreError, match="disk I/O error"):
        Store(path)
    conn = sqlite3.connect(path)
    assert "episode_metrics" not in tables(conn) and conn.execute("PRAGMA user_version").fetchone()[0] == 0
    assert conn.execute("SELECT version FROM schema_version").fetchone()[0] == 1
    conn.close()
    monkeypatch.undo()
    with Store(path) as store:  # the next open migrates it
        assert len(store.submissions()) == len(SUBMISSIONS)


@pytest.mark.parametrize("readonly", [False, True])
def test_a_newer_or_foreign_file_is_a_one_line_error(tmp_path, readonly):
    path = tmp_path / "lb.sqlite"
    Store(path).close()
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    conn.close()
    with pytest.raises(StoreError) as err:
        Store(path, readonly=readonly)
    assert str(err.value) == (
        f"{path}: leaderboard schema version {SCHEMA_VERSION + 1} is newer than this program's {SCHEMA_VERSION}; "
        "upgrade astar-nav-bench to open it"
    )
    other = tmp_path / "other.sqlite"
    conn = sqlite3.connect(other)
    conn.execute("CREATE TABLE notes (text TEXT)")
    conn.close()
    with pytest.raises(StoreError, match="not a leaderboard database"):
        Store(other, readonly=readonly)
    assert tables(sqlite3.connect(other)) == {"notes"}  # nothing created in someone else's database
