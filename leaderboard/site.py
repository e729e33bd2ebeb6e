"""Static leaderboard site: ``index.html`` (ranked table per benchmark) and one page per entry.

An entry page shows its manifest, metrics with 95% CIs, its training curve (copied from the run
folder at submission time when present) and a top-down plot of its benchmark trajectories drawn on the
scene's navmap from the stored paths (else the run folder's own trajectories picture).
"""

from __future__ import annotations

import html
import shutil
from pathlib import Path

import numpy as np

from astarnav_core.atomic import atomic_dir
from astarnav_core.metric_spec import spec_of
from astarnav_core.paths import data_root

from .benchmarks import get_benchmark, where_played
from .errors import LeaderboardError
from .headroom import headroom
from .ranking import COLUMNS, LEFT_COLUMNS, Entry, Estimate, entry_groups, leaderboard, ranking_rule, table_rows
from .store import Store
from .submit import artifacts_dir

CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 14px; }
th, td { border-bottom: 1px solid #ddd; padding: 4px 10px; text-align: right; }
th { background: #f0f3f7; } td.l, th.l { text-align: left; }
tr.entry:nth-child(even) { background: #fafafa; } .muted { color: #777; font-size: 13px; }
img { max-width: 520px; border: 1px solid #ddd; margin: 6px; }
"""


def html_page(title: str, body: str) -> str:
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{CSS}</style></head><body>\n{body}\n</body></html>\n"
    )


def _entry_slug(e: Entry) -> str:
    return f"entry-{e.submission_id}"


def _table(entries: list[Entry]) -> str:
    head = "".join(f'<th class="{"l" if c in LEFT_COLUMNS else ""}">{html.escape(c)}</th>' for c in COLUMNS)
    rows = []
    for e, cells in zip(entries, table_rows(entries), strict=False):
        tds = []
        for col, cell in zip(COLUMNS, cells, strict=False):
            text = html.escape(cell)
            if col == "name":
                text = f'<a href="entries/{_entry_slug(e)}.html">{text}</a>'
            tds.append(f'<td class="{"l" if col in LEFT_COLUMNS else ""}">{text}</td>')
        rows.append(f'<tr class="entry" id="{_entry_slug(e)}" data-name="{html.escape(e.name)}">{"".join(tds)}</tr>')
    return f"<table><thead><tr>{head}</tr></thead><tbody>\n" + "\n".join(rows) + "\n</tbody></table>"


STUDY_FILES = ("index.html", "curves.png", "paths.png", "table.md", "results.csv")


def study_pages(root: str | Path | None) -> list[Path]:
    """Study folders of the data root that have a page (``benchmark study`` writes them)."""
    return sorted(p.parent for p in (data_root(root) / "studies").glob("*/index.html"))


def _index(store: Store, entries: list[Entry], benchmarks: list[str], studies: list[str] = ()) -> str:
    parts = [
        "<h1>astar-nav-bench leaderboard</h1>",
        '<p class="muted">RGB-D PointNav. Greedy actions, 500 steps, success within 0.2 m, metrics averaged '
        f"over held-out test episodes; ranked by {ranking_rule()}; ± is the 95% confidence interval.</p>",
    ]
    if studies:
        links = "".join(f'<li><a href="studies/{html.escape(n)}/index.html">{html.escape(n)}</a></li>' for n in studies)
        parts.append(f"<h2>Studies (curricula compared across seeds)</h2><ul>{links}</ul>")
    for bench in benchmarks:
        rec = store.benchmark(bench) or {}
        rows = [e for e in entries if e.benchmark == bench]
        parts.append(f'<h2 id="{html.escape(bench)}">{html.escape(bench)}</h2>')
        if rec:
            parts.append(
                f'<p class="muted">{html.escape(where_played(rec))}, {rec["n_episodes"]} test episodes, '
                f"episode file sha256 <code>{rec['episodes_sha256'][:16]}</code></p>"
            )
        parts.append(f'<p class="muted">{html.escape(headroom(entries, bench).line())}</p>')
        for title, group in entry_groups(rows):
            if title != bench:
                parts.append(f'<h3 class="partial">{html.escape(title)}</h3>')
            parts.append(_table(group))
        if not rows:
            parts.append("<p>No entries yet.</p>")
    failures = store.failures()
    if failures:
        items = "".join(
            f'<tr><td class="l">{html.escape(f["name"])}</td><td class="l">{html.escape(f["benchmark"])}'
            f'</td><td class="l">{html.escape(f["reason"])}</td><td>{html.escape(f["created"])}</td></tr>'
            for f in failures[-20:]
        )
        parts.append(
            '<h2>Failed evaluations</h2><table><thead><tr><th class="l">name</th><th class="l">benchmark'
            f'</th><th class="l">reason</th><th>when</th></tr></thead><tbody>{items}</tbody></table>'
        )
    return html_page("astar-nav-bench leaderboard", "\n".join(parts))


def trajectories_png(store: Store, e: Entry, out: Path, root: str | Path | None) -> bool:
    """Draw an entry's stored test trajectories on its scene's navmap; False if there is nothing to draw."""
    stored = [t for t in store.trajectories(e.submission_id) if len(t["xy"]) > 1]
    trajs = [np.asarray(t["xy"], dtype=np.float64) for t in stored]
    if not trajs:
        return False
    from scene_import.bundle import SceneBundle
    from scene_import.errors import SceneError
    from scene_import.topdown import save_topdown

    try:
        bundle = SceneBundle.load(get_benchmark(e.benchmark, root).scene, data_root=root)
    except (SceneError, LeaderboardError):
        return False
    points = {"start": np.array([t[0] for t in trajs]), "end": np.array([t[-1] for t in trajs])}
    goals = [t["goal"] for t in stored if t.get("goal") is not None]
    if goals:
        points["goal"] = np.array(goals)
    save_topdown(
        bundle.navmap,
        out,
        title=f"{e.name} on {e.benchmark}: {len(trajs)} test episodes",
        paths=trajs,
        points=points,
    )
    return True


def _videos_html(videos: list[str]) -> str:
    """The entry's episode videos (MP4, H.264), or a note that it has none."""
    if not videos:
        return '<p class="muted">none for this entry (submit with --videos K)</p>'
    tags = "".join(
        f'<video src="{html.escape(v)}" controls muted loop playsinline preload="metadata" width="480"></video>'
        for v in videos
    )
    return f'<p class="muted">RGB | depth | top-down map with the path so far and the goal</p>{tags}'


def _metrics_table(estimates: dict[str, Estimate], labels: bool = False) -> str:
    """Mean, CI and count per metric; named by key, or by declared label (``labels``: plugin metrics)."""
    rows: list[str] = []
    for key, est in estimates.items():
        spec = spec_of(key)
        low, mean, high = (spec.format(v) for v in (est.low, est.mean, est.high))
        name = html.escape(spec.label if labels else key)
        rows.append(f'<tr><th class="l">{name}</th><td>{mean}</td><td>[{low}, {high}]</td><td>{est.n}</td></tr>')
    return (
        '<table><thead><tr><th class="l">metric</th><th>mean</th><th>95% CI</th><th>episodes</th></tr>'
        f"</thead><tbody>{''.join(rows)}</tbody></table>"
    )


def _entry_page(store: Store, e: Entry, images: dict[str, str], videos: list[str] | None = None) -> str:
    m = e.manifest
    facts = [
        ("benchmark", e.benchmark),
        ("agent kind", e.kind),
        ("checkpoint sha256", e.checkpoint_sha256),
        ("preset", m.get("preset")),
        ("VAE", m.get("vae")),
        ("curriculum", e.curriculum),
        ("agent inputs", e.inputs),
        ("trained on", ", ".join(e.homes) or "-"),
        ("training steps", m.get("training_steps")),
        ("wall time (s)", m.get("wall_time_s")),
        ("seed", m.get("seed")),
        ("code version", m.get("code_version")),
        ("observation", f"{m.get('sensor_width')}x{m.get('sensor_height')}"),
        ("submitted", e.created),
    ]
    rows = "".join(
        f'<tr><th class="l">{html.escape(k)}</th><td class="l">{html.escape(str(v))}</td></tr>' for k, v in facts
    )
    body = [
        f'<p><a href="../index.html">&larr; leaderboard</a></p><h1>#{e.rank} {html.escape(e.name)}</h1>',
        f"<table>{rows}</table>",
        "<h2>Metrics</h2>" + _metrics_table(e.estimates),
    ]
    if e.plugin_estimates:
        body.append("<h2>Plugin metrics (not ranked)</h2>" + _metrics_table(e.plugin_estimates, labels=True))
    for key, label in (
        ("training_curve", "Training curve"),
        ("trajectories", "Test trajectories (top-down)"),
    ):
        body.append(f"<h2>{label}</h2>")
        body.append(
            f'<img src="{images[key]}" alt="{label}">'
            if key in images
            else '<p class="muted">not available for this entry</p>'
        )
    body.append("<h2>Episode videos</h2>" + _videos_html(videos or []))
    return html_page(f"{e.name} - astar-nav-bench", "\n".join(body))


def build_site(store: Store, out: str | Path, benchmark: str | None = None, root: str | Path | None = None) -> Path:
    """Write the static site into ``out``; returns the index.html path.

    ``out`` must be new, an empty folder or an earlier site (``astarnav_core.atomic.check_output_dir``): never a
    file, the data root, the database's folder or a folder someone else filled. It is replaced atomically.
    """
    out = Path(out).expanduser()
    protected = (data_root(root), store.path.parent)
    entries = leaderboard(store, benchmark)
    benchmarks = (
        [benchmark]
        if benchmark
        else sorted({e.benchmark for e in entries} | {s["benchmark"] for s in store.failures()})
    )
    studies = study_pages(root)
    with atomic_dir(out, "site", overwrite=True, protected=protected) as tmp:
        (tmp / "entries").mkdir()
        (tmp / "img").mkdir()
        (tmp / "index.html").write_text(_index(store, entries, benchmarks, [p.name for p in studies]), encoding="utf-8")
        for folder in studies:
            (tmp / "studies" / folder.name).mkdir(parents=True)
            for name in STUDY_FILES:
                if (folder / name).is_file():
                    shutil.copyfile(folder / name, tmp / "studies" / folder.name / name)
        for e in entries:
            images: dict[str, str] = {}
            dest = tmp / "img" / f"{_entry_slug(e)}-trajectories.png"
            if trajectories_png(store, e, dest, root):
                images["trajectories"] = f"../img/{dest.name}"
            copied = artifacts_dir(store, e.checkpoint_sha256, e.benchmark)
            for key in ("training_curve", "trajectories"):
                src = next(iter(sorted(copied.glob(f"{key}.*"))), None) if copied.is_dir() else None
                if src is not None and key not in images:
                    dest = tmp / "img" / f"{_entry_slug(e)}-{key}{src.suffix}"
                    shutil.copyfile(src, dest)
                    images[key] = f"../img/{dest.name}"
            videos = []
            for src in sorted(copied.glob("videos/*.mp4")) if copied.is_dir() else []:
                dest = tmp / "img" / f"{_entry_slug(e)}-{src.name}"
                shutil.copyfile(src, dest)
                videos.append(f"../img/{dest.name}")
            page = _entry_page(store, e, images, videos)
            (tmp / "entries" / f"{_entry_slug(e)}.html").write_text(page, encoding="utf-8")
    return out.resolve() / "index.html"
