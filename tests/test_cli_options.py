"""``--data-root`` (and ``--db``) are taken before or after an action word, and never silently dropped."""

from __future__ import annotations

import pytest

from benchmark.cli import build_parser


@pytest.mark.parametrize(
    "argv",
    [
        ["episodes", "--data-root", "X", "make", "--scene", "s"],
        ["episodes", "make", "--scene", "s", "--data-root", "X"],
        ["episodes", "--data-root", "X", "import", "f.json", "--scene", "s"],
        ["scenes", "--data-root", "X", "build"],
        ["scenes", "build", "--data-root", "X"],
        ["scenes", "--data-root", "X", "list"],
        ["vae", "--data-root", "X", "train", "--scene", "s"],
        ["vae", "train", "--scene", "s", "--data-root", "X"],
        ["leaderboard", "--data-root", "X", "add", "b", "--scene", "s"],
        ["leaderboard", "add", "b", "--scene", "s", "--data-root", "X"],
        ["run", "--data-root", "X"],
        ["submit", "RUN", "--name", "n", "--data-root", "X"],
    ],
)
def test_data_root_is_kept_before_or_after_the_action_word(argv):
    assert build_parser().parse_args(argv).data_root == "X"


def test_db_is_kept_before_or_after_leaderboard_add():
    parser = build_parser()
    assert parser.parse_args(["leaderboard", "--db", "D", "add", "b", "--scene", "s"]).db == "D"
    assert parser.parse_args(["leaderboard", "add", "b", "--scene", "s", "--db", "D"]).db == "D"
    assert parser.parse_args(["scenes", "list"]).data_root is None
