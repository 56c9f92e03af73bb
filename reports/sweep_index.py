"""The sweep index: one self-contained HTML page listing every job of a Hydra multirun.

Each job leaves ``summary.json`` in its run folder (written by ``pipeline.callbacks``); the
index reads them all, plus the sweep's ``multirun.yaml`` for the command-line sweep, and
writes ``<sweep dir>/index.html``: one row per job with its number, status, overrides, key
results, the artifact keys behind them and a relative link to the job's ``report.html``.
Failed jobs appear with their error. The page has the report's look (its CSS) and a few
lines of inline JavaScript that sort the table by a clicked header; nothing is fetched.
"""

from __future__ import annotations

import html
import json
import math
import os
import time
from pathlib import Path
from typing import Any

from pipeline.evaluation import how_it_ended
from pipeline.registry import STUDIES
from pipeline.runs import CHECKED_DIR, SUMMARY_NAME, SUMMARY_SCHEMA
from pipeline.store import atomic_write_bytes

from .elements import CSS

INDEX_NAME = "index.html"

# Sortable headers: an arrow on the sorted column, a pointer on the others.
_SORT_CSS = """
th[data-sort]{cursor:pointer;user-select:none}th[aria-sort=ascending]::after{content:" \\25B2"}
th[aria-sort=descending]::after{content:" \\25BC"}td.ok{color:#1a7f37}td.bad{color:#b3261e}
.ov{font-family:monospace;font-size:.85em}.nw{white-space:nowrap}.wide{overflow-x:auto}.ov .common{color:#888}
body{max-width:96em}.err{color:#b3261e;min-width:12em;max-width:22em}
details pre{max-width:40em;white-space:pre-wrap;text-align:left}
"""

# Sort the rows of each table.sortable by the clicked header's column: numbers numerically,
# text alphabetically, empty cells last; a second click reverses. Each cell's sort value is
# its data-v attribute.
_SORT_JS = """
document.querySelectorAll("table.sortable").forEach(function (t) {
  var heads = t.tHead.rows[0].cells;
  Array.prototype.forEach.call(heads, function (th, i) {
    function sort() {
      var asc = th.getAttribute("aria-sort") !== "ascending";
      Array.prototype.forEach.call(heads, function (h) { h.removeAttribute("aria-sort"); });
      th.setAttribute("aria-sort", asc ? "ascending" : "descending");
      var body = t.tBodies[0], rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var x = a.cells[i].getAttribute("data-v"), y = b.cells[i].getAttribute("data-v");
        if (x === "" || y === "") return (x === "") - (y === "");
        var nx = Number(x), ny = Number(y);
        var c = isNaN(nx) || isNaN(ny) ? x.localeCompare(y) : nx - ny;
        return asc ? c : -c;
      });
      rows.forEach(function (r) { body.appendChild(r); });
    }
    th.addEventListener("click", sort);
    th.addEventListener("keydown", function (e) {
      if (e.key === "Enter" || e.key === " ") { e.preventDefault(); sort(); }
    });
  });
});
"""


def run_results(run) -> dict[str, Any]:
    """The key results of a ``StudyRun`` (what a sweep index shows), JSON-ready: the tolerance of its gains where
    it has an evaluate stage, with what its study adds (``Study.results``)."""
    arts = run.artifacts
    out: dict[str, Any] = {
        "robot": run.study.robot.name,
        "design": run.study.design.name,
        "engine": run.study.engine.name,
        "artifacts": {name: art.key for name, art in arts.items()},
    }
    if "evaluate" in arts:
        ev, lc = arts["evaluate"].summary, arts["limit_cycle"].summary
        out.update(
            {
                "disturbance": run.study.disturbance.name,
                "h": ev["h_mean"],
                "h_std": ev["h_std"],
                "h_per_pattern": list(ev["h_per_pattern"]),
                "unit": ev["unit"],
                "gains_from": ev["gains_from"],
                "closed_loop_max_multiplier": ev["closed_loop_max_multiplier"],
                "period_s": lc["period_s"],
                "speed_mps": lc["speed_mps"],
                "n_steps": ev["n_steps"],
            }
        )
    if run.plugin is not None and run.plugin.results is not None:
        out.update(run.plugin.results(run))
    return out


def held_out_figures(h: dict | None) -> dict | None:
    """The evaluate summary's held-out figures as the index keeps them: mean, spread, count, how many searches met
    no fall up to evaluation.max_magnitude (``capped``: their figure a lower bound), and the tolerance per pattern
    (with the patterns' indices), which the walker findings pair between a CMA-ES gain and its seed."""
    if not h:
        return None
    out = {"mean": h["h_mean"], "std": h["h_std"], "n": len(h["patterns"]), "capped": int(sum(h.get("capped", [])))}
    if "h_per_pattern" in h:
        out.update(patterns=[int(k) for k in h["patterns"]], per_pattern=[float(x) for x in h["h_per_pattern"]])
    return out


def fall_beyond_tolerance(bouts) -> list[str]:
    """Per pattern, how the bout at the smallest magnitude found to fail ended ("reason, step n"): what
    limits the tolerance (e.g. the centre of pressure leaving the foot, or a swing foot that did not clear)."""
    failed = bouts[~bouts["survived"].astype(bool)]
    out = []
    for pattern, g in failed.groupby("pattern", sort=True):
        r = g.sort_values("magnitude").iloc[0]
        out.append(how_it_ended(r["reason"], r["outcome"], r["steps"]))
    return out


def checked_jobs(sweep_dir: str | os.PathLike) -> dict[int, list[str]] | None:
    """The sweep's jobs as its check at the start saw them (``pipeline.callbacks.ValidateSweep``): job number ->
    overrides; None for a sweep without that record (another sweeper, or one from before it)."""
    from omegaconf import OmegaConf

    folder = Path(sweep_dir) / CHECKED_DIR
    if not folder.is_dir():
        return None
    jobs = {}
    for path in folder.glob("*.yaml"):
        try:
            jobs[int(path.stem)] = [str(o) for o in OmegaConf.load(path).overrides]
        except Exception:  # an unreadable record must not cost the index
            continue
    return jobs


def read_summaries(sweep_dir: str | os.PathLike) -> list[tuple[Path, dict]]:
    """Every job summary under ``sweep_dir`` as (run folder, summary), in job order. In a sweep folder given again
    to a later sweep, the earlier sweep's summaries of jobs the later one does not have (or has with other
    overrides) are not its jobs and are left out."""
    found = []
    current = checked_jobs(sweep_dir)
    for path in Path(sweep_dir).rglob(SUMMARY_NAME):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            data = {
                "schema": SUMMARY_SCHEMA,
                "status": "unreadable",
                "job": {"num": None, "overrides": []},
                "error": {"type": type(err).__name__, "message": f"{path}: {err}", "traceback": ""},
            }
        if not (isinstance(data, dict) and data.get("schema") == SUMMARY_SCHEMA):
            continue
        job = data.get("job") or {}
        if (
            current is not None
            and job.get("num") is not None
            and (current.get(job["num"]) != [str(o) for o in job.get("overrides") or []])
        ):
            continue
        found.append((path.parent, data))

    def order(item):
        num = (item[1].get("job") or {}).get("num")
        return (num is None, num if isinstance(num, int) else 0, str(item[0]))

    return sorted(found, key=order)


def sweep_overrides(sweep_dir: str | os.PathLike) -> list[str] | None:
    """The command-line overrides of the sweep, from Hydra's ``multirun.yaml`` (None if absent)."""
    path = Path(sweep_dir) / "multirun.yaml"
    if not path.is_file():
        return None
    from omegaconf import OmegaConf

    try:
        return [str(o) for o in OmegaConf.select(OmegaConf.load(path), "hydra.overrides.task", default=[]) or []]
    except Exception:  # an unreadable multirun.yaml must not cost the index
        return None


def _num(v: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return ""
    return repr(float(v)) if math.isfinite(v) else ""


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "-" if v is None else html.escape(str(v))


def _cell(text: str, sort: str = "", cls: str = "") -> str:
    c = f" class='{cls}'" if cls else ""
    return f"<td{c} data-v='{html.escape(sort, quote=True)}'>{text}</td>"


def _row(run_dir: Path, s: dict, sweep_dir: Path, common: set[str]) -> str:
    job = s.get("job") or {}
    num = job.get("num")
    status = str(s.get("status", "unknown"))
    res = s.get("results") or {}
    overrides = [str(o) for o in job.get("overrides") or []]
    ov = " ".join(f"<span class='common'>{html.escape(o)}</span>" if o in common else html.escape(o) for o in overrides)
    h, unit = res.get("h"), res.get("unit")
    # The report link, or for a failed job its error (first line shown, traceback folded); and its log.
    parts, sort = [], ""
    report = run_dir / s["report"] if s.get("report") else None
    if report is not None and report.is_file():
        sort = Path(os.path.relpath(report, sweep_dir)).as_posix()
        parts.append(f"<a href='{html.escape(sort, quote=True)}'>{html.escape(sort)}</a>")
    err = s.get("error")
    if err:
        first = f"{err.get('type', 'Error')}: {err.get('message', '')}".strip()
        sort = sort or first
        parts.append(f"<div class='err'>{html.escape(first if len(first) <= 300 else first[:297] + '...')}</div>")
        if err.get("traceback"):
            parts.append(
                f"<details><summary class='key'>traceback</summary><pre>{html.escape(err['traceback'])}</pre></details>"
            )
    if not parts:
        parts.append("(no report)")
    log = run_dir / s["log"] if s.get("log") else None
    if log is not None and log.is_file():
        rel_log = Path(os.path.relpath(log, sweep_dir)).as_posix()
        parts.append(f"<a class='key' href='{html.escape(rel_log, quote=True)}'>log</a>")
    arts = res.get("artifacts") or {}
    art_text = (
        "<br>".join(f"<span class='nw'>{html.escape(k)}: {html.escape(str(v))}</span>" for k, v in arts.items()) or "-"
    )
    cls = {"completed": "ok", "failed": "bad", "unreadable": "bad"}.get(status, "")
    return (
        "<tr>"
        + _cell(_fmt(num), _num(num), "l")
        + _cell(html.escape(status), status, f"l {cls}".strip())
        + f"<td class='l ov' data-v='{html.escape(' '.join(overrides), quote=True)}'>{ov or '(none)'}</td>"
        + _cell(f"{_fmt(h)} {html.escape(str(unit))}" if h is not None and unit else _fmt(h), _num(h))
        + _cell(_fmt(res.get("gains_from")), str(res.get("gains_from") or ""))
        + _cell(_fmt(res.get("closed_loop_max_multiplier")), _num(res.get("closed_loop_max_multiplier")))
        + _cell(_fmt(res.get("period_s")), _num(res.get("period_s")))
        + f"<td class='l key' data-v='{html.escape(' '.join(map(str, arts.values())), quote=True)}'>{art_text}</td>"
        + f"<td class='l' data-v='{html.escape(sort, quote=True)}'>{' '.join(parts)}</td>"
        + "</tr>"
    )


_HEADERS = [
    ("job", "l", "job number (hydra.job.num)"),
    ("status", "l", "completed, failed, or running (not ended: still running or killed)"),
    ("overrides", "l", "the job's command-line overrides; grey: common to every job"),
    (
        "max. tolerable disturbance h",
        "",
        "mean over patterns of the largest disturbance magnitude survived for n_steps",
    ),
    ("gains from", "", "stage whose gains were evaluated"),
    ("closed-loop max |Floquet|", "", "largest closed-loop Floquet multiplier of the linearized step map"),
    ("period (s)", "", "limit-cycle period"),
    ("artifacts", "l", "stage: artifact key"),
    ("report / error", "l", "the job's report (relative link), or why the job failed; its log"),
]


def build_index(sweep_dir: str | os.PathLike, jobs: list[tuple[Path, dict]], overrides: list[str] | None = None) -> str:
    """The index page for ``jobs`` (as from ``read_summaries``) of the sweep in ``sweep_dir``."""
    sweep_dir = Path(sweep_dir).resolve()
    all_ov = [set(map(str, (s.get("job") or {}).get("overrides") or [])) for _, s in jobs]
    common = set.intersection(*all_ov) if len(all_ov) > 1 else set()
    counts: dict[str, int] = {}
    for _, s in jobs:
        counts[str(s.get("status", "unknown"))] = counts.get(str(s.get("status", "unknown")), 0) + 1
    head = "".join(
        f"<th{' class=' + repr(c) if c else ''} data-sort tabindex='0' title='{html.escape(t, quote=True)}'>"
        f"{html.escape(n)}</th>"
        for n, c, t in _HEADERS
    )
    body = "".join(_row(Path(d).resolve(), s, sweep_dir, common) for d, s in jobs)
    sweep = " ".join(overrides) if overrides is not None else "(multirun.yaml not found)"
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>Sweep index: "
        f"{html.escape(sweep_dir.name)}</title>"
        f"<style>{CSS}{_SORT_CSS}</style></head><body>",
        f"<h1>Sweep index: {html.escape(sweep_dir.name)}</h1>",
        f"<p class='note'>Sweep <code>{html.escape(sweep)}</code> in <code>{html.escape(str(sweep_dir))}</code>; "
        f"{len(jobs)} job(s): {html.escape(', '.join(f'{n} {k}' for k, n in sorted(counts.items())) or 'none yet')}. "
        f"Generated {time.strftime('%Y-%m-%d %H:%M:%S')}. Click a column header to sort by it.</p>",
    ]
    if jobs:
        parts.append(
            f"<div class='wide'><table class='sortable' id='jobs'><thead><tr>{head}</tr></thead>"
            f"<tbody>{body}</tbody></table></div>"
        )
        # each job's overrides go with its results: a study's findings compare jobs that differ in these alone
        done = [
            {
                **(s.get("results") or {}),
                "job_overrides": [str(o) for o in (s.get("job") or {}).get("overrides") or []],
                "job_num": (s.get("job") or {}).get("num"),
            }
            for _, s in jobs
            if s.get("status") == "completed"
        ]
        for study in STUDIES.values():  # each study's tables of its own jobs (none where the sweep has none)
            if study.sweep_tables is not None:
                parts.append(study.sweep_tables(done))
    else:
        parts.append("<p class='note'>(no job has written a summary yet)</p>")
    parts.append(
        "<p class='note'>Each row is read from the job's <code>summary.json</code>; every number is from the "
        "artifacts listed beside it, shown in full with their provenance in the job's report.</p>"
    )
    parts.append(f"<script>{_SORT_JS}</script></body></html>")
    return "\n".join(parts)


def write_index(sweep_dir: str | os.PathLike) -> Path:
    """Write ``<sweep_dir>/index.html`` from the job summaries found there (atomically) and return its path."""
    sweep_dir = Path(sweep_dir)
    path = sweep_dir / INDEX_NAME
    atomic_write_bytes(
        path, build_index(sweep_dir, read_summaries(sweep_dir), sweep_overrides(sweep_dir)).encode("utf-8")
    )
    return path
