"""``benchmark.study.prepare_ahead``: the next home set is prepared on the core a set's last run leaves idle."""

from __future__ import annotations

import sys

import pytest

from benchmark.study import runner
from benchmark.study.prepare_ahead import PrepareAhead, main
from benchmark.study.runner import RunCell, execute_cells
from benchmark.study.spec import resolve_spec, save_spec


def smoke_spec(root):
    return resolve_spec("ahead", root, curricula="pointnav", seeds="3", preset="smoke")


def test_the_idle_callback_comes_once_the_queue_is_empty_and_a_slot_is_free(tmp_path, monkeypatch):
    spec = smoke_spec(tmp_path)
    cells = [RunCell(c, spec.run_name(c), "new") for c in spec.cells()]
    seconds = {c.name: s for c, s in zip(cells, (0.2, 0.8, 1.2), strict=True)}
    monkeypatch.setattr(runner, "POLL_S", 0.05)
    monkeypatch.setattr(
        runner,
        "run_argv",
        lambda spec, rc, root, device: [sys.executable, "-c", f"import time; time.sleep({seconds[rc.name]})"],
    )
    started, calls = [], []
    real_popen = runner.subprocess.Popen
    monkeypatch.setattr(runner.subprocess, "Popen", lambda argv, **kw: started.append(argv) or real_popen(argv, **kw))
    failures = execute_cells(spec, cells, tmp_path, jobs=2, progress=False, on_idle=lambda: calls.append(len(started)))
    assert failures == [] and len(started) == 3
    assert calls and set(calls) == {3}  # only after the last cell started, while the last run goes alone


@pytest.mark.slow
def test_a_home_prepared_ahead_is_what_the_study_then_finds_made(tmp_path, capsys):
    from benchmark.run_inputs import prepare_inputs
    from benchmark.study.runner import cell_config

    spec = smoke_spec(tmp_path)
    save_spec(spec, tmp_path)
    ahead = PrepareAhead(spec, tmp_path, spec.cells()[0])
    ahead.start()
    ahead.start()  # once only
    ahead.wait()
    assert "preparing quantico-0 ahead on an idle core" in capsys.readouterr().out
    made = {p: p.stat().st_mtime_ns for p in (tmp_path / "scenes" / "quantico-0").rglob("*") if p.is_file()}
    _cfg, inputs = prepare_inputs(cell_config(spec, spec.cells()[0]), tmp_path)
    assert inputs.vae_file in made and made[inputs.vae_file] == inputs.vae_file.stat().st_mtime_ns  # not rebuilt
    assert "preparing quantico-0" in ahead.log.read_text()
    with pytest.raises(SystemExit):
        main(["--data-root", str(tmp_path), "--study", "ahead", "--cell", "nonesuch x9"])
    assert "has no cell 'nonesuch x9'" in capsys.readouterr().err
