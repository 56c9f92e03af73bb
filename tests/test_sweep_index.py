"""The sweep index: a real multirun leaves one summary.json per job and <sweep dir>/index.html listing them.

The sweeps run ``python -m pipeline -m ...`` in a subprocess on the smoke budgets; the
second sweep reuses the first one's artifact store, so its good job is read, not computed.
"""

from __future__ import annotations

import html.parser
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT
from pipeline.callbacks import write_summary
from pipeline.runs import SUMMARY_SCHEMA
from reports.sweep_index import read_summaries, write_index


def _cell_rows(page: str) -> list[list[str]]:
    """The text of every table row's cells in an HTML fragment, tags and entities stripped."""

    def text(c):
        return html.unescape(re.sub(r"<[^>]+>", "", c)).strip()

    return [
        [text(c) for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", r, re.S)]
        for r in re.findall(r"<tr>(.*?)</tr>", page, re.S)
    ]


def _findings(page: str) -> list[dict]:
    """The walker findings table of a sweep page, one dict per row keyed by the header."""
    rows = _cell_rows(page.split("findings, checked")[1])
    return [dict(zip(rows[0], r)) for r in rows[1:]]


def multirun(tmp: Path, sweep_dir: Path, *overrides: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "pipeline", "-m", *overrides, f"hydra.sweep.dir={sweep_dir}", f"store={tmp / 'store'}"]
    return subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=600)


class IndexPage(html.parser.HTMLParser):
    """The jobs table of an index page: header texts, and per row its cell texts and links."""

    def __init__(self, text: str):
        super().__init__()
        self.headers: list[str] = []
        self.rows: list[dict] = []
        self.scripts: list[str] = []
        self._in = None  # "th", "td" or "script"
        self._buf = ""
        self._body = False
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tbody":
            self._body = True
        elif tag == "tr" and self._body:
            self.rows.append({"cells": [], "links": [], "sort": []})
        elif tag in ("th", "td", "script"):
            self._in, self._buf = tag, ""
            if tag == "td" and self.rows:
                self.rows[-1]["sort"].append(a.get("data-v"))
        elif tag == "a" and self._in == "td" and self.rows:
            self.rows[-1]["links"].append(a["href"])
        elif tag == "br" and self._in:
            self._buf += " "

    def handle_data(self, data):
        if self._in:
            self._buf += data

    def handle_endtag(self, tag):
        if tag == "tbody":
            self._body = False
        elif tag == self._in:
            text = " ".join(self._buf.split())
            if tag == "th":
                self.headers.append(text)
            elif tag == "td" and self.rows:
                self.rows[-1]["cells"].append(text)
            elif tag == "script":
                self.scripts.append(self._buf)
            self._in = None

    def row(self, job: int) -> dict[str, str]:
        (r,) = [r for r in self.rows if r["cells"][0] == str(job)]
        return {**dict(zip(self.headers, r["cells"])), "_links": r["links"]}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    out = multirun(tmp, tmp / "sweep", "design=lqr,cmaes", "+experiment=smoke")
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    return tmp, tmp / "sweep", out


def test_index_lists_every_job_with_a_link_to_its_report(sweep):
    _, sweep_dir, out = sweep
    index = sweep_dir / "index.html"
    assert f"sweep index: {index.resolve()}" in out.stdout
    page = IndexPage(index.read_text())
    assert page.headers[:3] == ["job", "status", "overrides"]
    assert {
        "max. tolerable disturbance h",
        "gains from",
        "closed-loop max |Floquet|",
        "period (s)",
        "artifacts",
        "report / error",
    } <= set(page.headers)
    assert [r["cells"][0] for r in page.rows] == ["0", "1"]
    for job, design in [(0, "lqr"), (1, "cmaes")]:
        row = page.row(job)
        summary = json.loads((sweep_dir / str(job) / "summary.json").read_text())
        res = summary["results"]
        assert row["status"] == "completed" and row["report / error"] == f"{job}/report.html log"
        assert f"design={design}" in row["overrides"] and "+experiment=smoke" in row["overrides"]
        assert row["gains from"] == design == res["gains_from"]
        assert row["max. tolerable disturbance h"] == f"{res['h']:.6g} {res['unit']}"
        assert row["period (s)"] == f"{res['period_s']:.6g}"
        assert float(row["period (s)"]) == pytest.approx(0.734461, abs=1e-5)
        # The link is relative and leads to this job's report, which shows the same artifacts.
        link = row["_links"][0]
        assert not Path(link).is_absolute() and link == f"{job}/report.html"
        report = (sweep_dir / link).resolve()
        assert report == (sweep_dir / str(job) / "report.html").resolve() and report.is_file()
        text = report.read_text()
        for stage, key in res["artifacts"].items():
            assert f"{stage}: {key}" in row["artifacts"] and key in text
    assert list(page.row(1)["artifacts"].split()[::2]) == ["limit_cycle:", "linearize:", "lqr:", "cmaes:", "evaluate:"]
    # Sorting is a few lines of inline script; the page loads nothing.
    assert len(page.scripts) == 1 and "aria-sort" in page.scripts[0]
    assert "<script src" not in index.read_text() and "<link" not in index.read_text()


def test_each_job_leaves_a_machine_readable_summary(sweep):
    tmp, sweep_dir, _ = sweep
    for job, design in [(0, "lqr"), (1, "cmaes")]:
        s = json.loads((sweep_dir / str(job) / "summary.json").read_text())
        assert s["schema"] == SUMMARY_SCHEMA and s["status"] == "completed" and s["error"] is None
        assert s["job"]["num"] == job and f"design={design}" in s["job"]["overrides"]
        assert s["report"] == "report.html" and s["log"] == "legsim.log"
        r = s["results"]
        assert r["design"] == r["gains_from"] == design
        assert r["h"] == s["return_value"] > 0 and r["unit"] == "m"
        assert 0 < r["closed_loop_max_multiplier"] < 1
        stages = ["limit_cycle", "linearize", "lqr", *(["cmaes"] if design == "cmaes" else []), "evaluate"]
        assert list(r["artifacts"]) == stages
        for stage, key in r["artifacts"].items():
            assert (tmp / "store" / stage / f"{key}.parquet").is_file()
    assert not list(sweep_dir.rglob("*.tmp"))  # written atomically


def test_a_failed_job_is_listed_with_its_error(sweep):
    tmp, _, _ = sweep
    sweep_dir = tmp / "failing"
    # Job 0 cannot converge its limit cycle in one Newton iteration; job 1 is the first sweep's LQR job.
    out = multirun(tmp, sweep_dir, "design=lqr", "+experiment=smoke", "limit_cycle.max_iterations=1,20")
    assert out.returncode != 0 and "LimitCycleError" in out.stderr
    page = IndexPage((sweep_dir / "index.html").read_text())
    assert [r["cells"][0] for r in page.rows] == ["0", "1"]
    bad, good = page.row(0), page.row(1)
    assert bad["status"] == "failed" and bad["max. tolerable disturbance h"] == "-"
    # No report: the error instead (its traceback folded), and the log.
    assert bad["report / error"].startswith("LimitCycleError: Newton did not reach")
    assert "Traceback (most recent call last):" in bad["report / error"] and "limit_cycle.py" in bad["report / error"]
    assert bad["_links"] == ["0/legsim.log"] and (sweep_dir / bad["_links"][0]).is_file()
    assert good["status"] == "completed" and good["_links"][0] == "1/report.html"
    # the good job is the first sweep's LQR job (max_iterations=20 is the default): read from the store, not recomputed
    log = (sweep_dir / "1" / "legsim.log").read_text()
    assert "computed artifact" not in log and log.count("cached artifact") == 4  # limit_cycle, linearize, lqr, evaluate
    s = json.loads((sweep_dir / "0" / "summary.json").read_text())
    assert (
        s["status"] == "failed" and s["error"]["type"] == "LimitCycleError" and "Traceback" in s["error"]["traceback"]
    )
    assert s["results"] is None and s["report"] is None


def test_a_sweep_with_one_bad_job_fails_before_any_job_runs(tmp_path):
    """Every job's config is validated before the first job starts: job 0 is good, job 2 is not (the last value
    the sweep gives a key), and nothing is simulated, stored or left in the sweep folder; the message names the
    job, its overrides and the key."""
    out = multirun(tmp_path, tmp_path / "sweep", "design=lqr", "+experiment=smoke", "evaluation.n_steps=5,4,0")
    assert out.returncode == 2, out.stdout[-2000:] + out.stderr[-3000:]
    assert "config error in sweep job 2 (design=lqr +experiment=smoke evaluation.n_steps=0 " in out.stderr
    assert "'evaluation.n_steps' must be a number in [1, inf) steps, got 0" in out.stderr
    assert "no job was run (the 3 jobs' configs are checked" in out.stderr
    assert not (tmp_path / "store").exists() and not (tmp_path / "sweep").exists()
    # a preset's sweep params are expanded as Hydra's sweeper expands them (walker3d/lqr: 20 jobs), the command
    # line's value of a key replacing the preset's
    out = multirun(
        tmp_path, tmp_path / "sweep", "+experiment=walker3d/lqr", "controller=pushoff", "robot.params.gait=fast"
    )
    assert out.returncode == 2 and "config error in sweep job 0 (controller=pushoff" in out.stderr
    assert (
        "'robot.params.gait' must be one of 'slow', 'normal', got 'fast'" in out.stderr and "the 2 jobs'" in out.stderr
    )


EDIT_CONF = """
import shutil
from hydra.experimental.callback import Callback

class EditConfAfterJob0(Callback):  # what a user does when editing conf/ while a sweep runs
    def __init__(self, src, dst):
        self.src, self.dst = src, dst

    def on_job_end(self, config, job_return, **kwargs):
        if config.hydra.job.num == 0:
            shutil.copyfile(self.src, self.dst)
"""


def test_a_sweep_runs_the_configs_it_checked_when_conf_changes_under_it(tmp_path):
    """A config group file edited after job 0 (to a value the schema refuses) does not reach job 1: it runs the
    config checked at the sweep's start, the same study as job 0 (same artifact keys), and its log names the keys
    that changed. Jobs run one after another (Hydra's basic launcher), so the edit lands between them."""
    probe = tmp_path / "extra" / "probe"
    probe.mkdir(parents=True)
    (probe / "tol.yaml").write_text("# @package _global_\nevaluation:\n  bisection_tolerance: 0.3\n")
    (tmp_path / "edited.yaml").write_text("# @package _global_\nevaluation:\n  growth: 1.0\n")
    (tmp_path / "edit_conf.py").write_text(EDIT_CONF)
    sweep_dir = tmp_path / "sweep"
    out = multirun(
        tmp_path,
        sweep_dir,
        "design=lqr",
        "+experiment=smoke",
        "+probe=tol",
        "report_name=a.html,b.html",
        "hydra/launcher=basic",
        f"hydra.searchpath=[file://{tmp_path / 'extra'}]",
        "+hydra.callbacks.edit._target_=edit_conf.EditConfAfterJob0",
        f"+hydra.callbacks.edit.src={tmp_path / 'edited.yaml'}",
        f"+hydra.callbacks.edit.dst={probe / 'tol.yaml'}",
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    assert "growth: 1.0" in (probe / "tol.yaml").read_text()  # the edit did land between the jobs
    s0, s1 = (json.loads((sweep_dir / str(j) / "summary.json").read_text()) for j in (0, 1))
    assert s0["status"] == s1["status"] == "completed"
    assert s0["results"]["artifacts"] == s1["results"]["artifacts"]
    ran = (sweep_dir / "1" / ".hydra" / "config.yaml").read_text()
    assert "bisection_tolerance: 0.3" in ran and "growth: 3.0" in ran
    log1 = (sweep_dir / "1" / "legsim.log").read_text()
    assert (
        "job 1: conf/ has changed since the sweep started (evaluation.bisection_tolerance, evaluation.growth); "
        "this job runs the config checked then"
    ) in log1
    assert "conf/ has changed" not in (sweep_dir / "0" / "legsim.log").read_text()
    # Without the checked configs, job 1 composes from conf/ as edited, and its own check refuses it.
    out = multirun(
        tmp_path,
        tmp_path / "again",
        "design=lqr",
        "+experiment=smoke",
        "+probe=tol",
        "hydra/launcher=basic",
        f"hydra.searchpath=[file://{tmp_path / 'extra'}]",
    )
    assert out.returncode == 2 and "'evaluation.growth' must be" in out.stderr


def test_index_escapes_text_and_shows_unfinished_jobs(tmp_path):
    """No simulation: summaries written by hand, as a job still running and a job with hostile text."""
    job = {"num": 0, "overrides": ["design=lqr", "robot.params.slope=<b>0.05</b>"]}
    write_summary(tmp_path / "0", {"status": "running", "job": job, "results": None, "error": None, "report": None})
    write_summary(
        tmp_path / "a" / "b",
        {
            "status": "failed",
            "job": {**job, "num": 1},
            "results": None,
            "report": None,
            "error": {"type": "RuntimeError", "message": "x < y & <script>alert(1)</script>", "traceback": ""},
        },
    )
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "summary.json").write_text('{"something": "else"}')  # not ours: ignored
    assert [s["job"]["num"] for _, s in read_summaries(tmp_path)] == [0, 1]
    text = write_index(tmp_path).read_text()
    assert "<script>alert" not in text and "&lt;script&gt;alert(1)&lt;/script&gt;" in text and "&lt;b&gt;0.05" in text
    page = IndexPage(text)
    assert page.row(0)["status"] == "running" and page.row(1)["status"] == "failed"
    assert page.row(0)["report / error"] == "(no report)"
    assert page.row(1)["report / error"] == "RuntimeError: x < y & <script>alert(1)</script>"
    assert "(multirun.yaml not found)" in text and "2 job(s): 1 failed, 1 running" in text


def test_a_sweep_folder_given_again_indexes_the_later_sweep_only(tmp_path):
    """A later sweep into the same folder (hydra.sweep.dir given again) lists its own jobs, not the earlier sweep's
    summaries its jobs have not yet replaced, nor those of job numbers it does not have. No simulation: the
    summaries and the check's record written by hand."""
    from omegaconf import OmegaConf

    for num, seed in enumerate((0, 1)):  # the earlier sweep: two completed jobs
        write_summary(
            tmp_path / str(num),
            {
                "status": "completed",
                "job": {"num": num, "overrides": [f"evaluation.seed={seed}"]},
                "results": None,
                "error": None,
                "report": None,
            },
        )
    assert [s["job"]["num"] for _, s in read_summaries(tmp_path)] == [0, 1]  # no record of the check: all listed
    checked = tmp_path / ".legsim" / "jobs"
    checked.mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({"overrides": ["evaluation.seed=5"], "config": {}}), checked / "0.yaml")
    assert read_summaries(tmp_path) == []  # the later sweep's job 0 has not started: neither old job is its
    write_summary(
        tmp_path / "0",
        {
            "status": "running",
            "job": {"num": 0, "overrides": ["evaluation.seed=5"]},
            "results": None,
            "error": None,
            "report": None,
        },
    )
    assert [(s["job"]["num"], s["job"]["overrides"]) for _, s in read_summaries(tmp_path)] == [
        (0, ["evaluation.seed=5"])
    ]
    assert "1 job(s): 1 running" in write_index(tmp_path).read_text()


def test_the_gait_sweep_checks_the_study_finding_from_its_own_tables():
    """No simulation: three gait jobs by hand (measured figures, rounded). The ratios come from the rows,
    S_4cm's 10x is judged per terrain type, the flat-ground ranking from the efficiency table; a sweep that holds
    a gait twice (e.g. over friction) gets no check, since which rows to compare is not given."""
    import re

    from studies.planar_biped.report import sweep_tables

    def job(robust, step, sloped, flat):
        stats = {
            k: {
                "mean": m,
                "median": m,
                "min": 1,
                "max": m,
                "coefficient_of_variation": 1.0,
                "finished": 0,
                "trials": 50,
            }
            for k, m in (("step", step), ("sloped", sloped))
        }
        return {
            "design": robust,
            "gait": {
                "robust": robust,
                "statistics": stats,
                "efficiency": [{"step_change_m": 0.0, "J0_J_per_m": flat, "stable": True}],
            },
        }

    def check_row(page, terrain, quantity):
        """The cells of the check table's row (terrain, quantity): ours, study, holds?"""
        rows = re.findall(r"<tr>(.*?)</tr>", page.split("finding, checked")[1], re.S)
        cells = [re.findall(r"<td[^>]*>(.*?)</td>", r, re.S) for r in rows]
        return next(c[2:] for c in cells if c[:2] == [terrain, quantity])

    jobs = [job("none", 2.8, 3.1, 28.4), job("unscaled", 5.4, 8.0, 52.2), job("scaled", 53.2, 4.9, 92.9)]
    page = sweep_tables(jobs)
    assert check_row(page, "step", "mean steps, S_4cm / Nominal")[::2] == [f"{53.2 / 2.8:g}", "yes (at least 10x)"]
    assert check_row(page, "sloped", "mean steps, S_4cm / Nominal")[::2] == [f"{4.9 / 3.1:g}", "no (below 10x)"]
    # NS_4cm outlasts Nominal here, where the study's falls sooner
    assert check_row(page, "step", "mean steps, NS_4cm / Nominal")[2] == "no: the other side of 1"
    assert check_row(page, "flat", "most efficient gait (least J0 at 0 cm per step)") == ["Nominal", "Nominal", "yes"]
    # a Nominal that never took a step has no ratio (not a failed 10x)
    page = sweep_tables([job("none", 0.0, 3.1, 28.4), *jobs[1:]])
    assert check_row(page, "step", "mean steps, S_4cm / Nominal")[::2] == ["-", "- (Nominal took no step)"]
    assert "finding, checked" not in sweep_tables([*jobs, job("none", 2.0, 2.0, 30.0)])
    # two Nominal jobs (a sweep over friction) keep a column each in the efficiency table, named by the override
    # they differ in, both beside the study's Nominal
    a, b = job("none", 2.8, 3.1, 28.4), job("none", 2.0, 2.0, 99.0)
    a["job_overrides"] = ["+experiment=planar_biped/gaits", "robot.params.ground_friction=0"]
    b["job_overrides"] = ["+experiment=planar_biped/gaits", "robot.params.ground_friction=0.8"]
    page = sweep_tables([a, b])
    eff = page.split("periodic efficiency")[1]
    assert (
        "Nominal (robot.params.ground_friction=0) (ours)" in eff
        and "Nominal (robot.params.ground_friction=0.8) (ours)" in eff
    )
    assert ">28.4<" in eff and ">99<" in eff
    # a replayed lab course has no study figures: the check leaves it out instead of failing on it
    replayed = [
        dict(
            j, gait={**j["gait"], "statistics": {**j["gait"]["statistics"], "replay": j["gait"]["statistics"]["step"]}}
        )
        for j in jobs
    ]
    page = sweep_tables(replayed)
    assert check_row(page, "step", "mean steps, S_4cm / Nominal")[2] == "yes (at least 10x)"
    assert "replay" not in page.split("finding, checked")[1] and "replay" in page.split("finding, checked")[0]
    # each design within its constraints or not: these jobs were indexed before the index kept it
    feasible = "every gait designed within its constraints (design.gait.constraint_tolerance)"
    assert check_row(sweep_tables(jobs), "-", feasible)[2] == "not recorded"
    for j, unmet in zip(jobs, ("", "", "friction_use@tau=0.988 = 1.206 (at most 0.6, off by 0.61)")):
        j["gait"]["unmet"] = unmet
    ours, _, holds = check_row(sweep_tables(jobs), "-", feasible)
    assert ours == "Nominal: yes; NS_4cm: yes; S_4cm: no: friction_use@tau=0.988 = 1.206 (at most 0.6, off by 0.61)"
    assert holds == "no: S_4cm outside, so the figures above are of that design as it stopped"
    assert check_row(sweep_tables(jobs), "step", "mean steps, S_4cm / Nominal")[2] == (
        "yes (at least 10x), of S_4cm designed outside its constraints"
    )
    jobs[1]["gait"]["unmet"] = "periodic_phase_rate = 0.07 (= 0, off by 0.07)"
    assert check_row(sweep_tables(jobs), "-", feasible)[2] == (
        "no: NS_4cm, S_4cm outside, so the figures above are of those designs as they stopped"
    )
    jobs[1]["gait"]["unmet"] = jobs[2]["gait"]["unmet"] = ""
    assert check_row(sweep_tables(jobs), "-", feasible)[2] == "yes"


def test_walker_table_sets_the_held_out_figures_beside_the_tuned_ones(tmp_path):
    """The 3-D walker's sweep table: LQR and CMA-ES on the evaluation's pattern, then both on the held-out patterns
    (mean ± sd, n), in % of the leg for ground height; '-' where none were run."""
    from studies.walker3d.report import sweep_tables

    def job(family, held):
        return {
            "walker_control": {
                "family": family,
                "variant": "normal",
                "section": "midstance",
                "gait": "normal",
                "disturbance": "ground_height",
                "h": 0.068,
                "unit": "m",
                "gains_from": "cmaes",
                "max_floquet": 1.19,
                "gsn": 6.7,
                "h_lqr": 0.02,
                "generations": 80,
                "wall_s": {"linearize": 9.4, "lqr": 0.0, "cmaes": 653.9, "evaluate": 0.4},
                "fall_beyond": ["centre of pressure left the foot, in step 10"],
                **(
                    {
                        "undisturbed": {
                            "steps": 100,
                            "n_steps": 100,
                            "max_period_change_s": 0.0234,
                            "alternation_s": 0.0043,
                            "left_gait": True,
                        }
                    }
                    if held
                    else {}
                ),
                **(
                    {
                        "held_out": {"mean": 0.04315, "std": 0.0096, "n": 20},
                        "held_out_lqr": {"mean": 0.0203, "std": 0.002, "n": 20},
                    }
                    if held
                    else {}
                ),
            },
            "artifacts": {"evaluate": "k"},
        }

    page = sweep_tables([job("foot_placement", True), job("step_width", False)])
    rows = _cell_rows(page)
    head = rows[0]
    fp, sw = (dict(zip(head, next(r for r in rows[1:] if r[0] == f))) for f in ("foot_placement", "step_width"))
    assert fp["CMA-ES held-out"] == "3.96 ± 0.88 (20)" and fp["LQR held-out"] == "1.86 ± 0.18 (20)"
    assert sw["CMA-ES held-out"] == sw["LQR held-out"] == "-"
    # foot placement's gain walks a period-2 gait undisturbed; step width's artifact predates the check
    assert fp["undisturbed"] == "leaves the gait (period-2)" and sw["undisturbed"] == "-"
    assert "regression ours" not in head  # no reduced-order law among these jobs
    assert fp["job"] == "-"  # a job by hand has no number; an index names each row's job (build_index: job_num)
    numbered = job("pushoff", True)
    numbered["job_num"] = 7
    rows = _cell_rows(sweep_tables([numbered]))
    assert dict(zip(rows[0], rows[1]))["job"] == "7"
    # the index hands each completed job's number (its summary's job.num) to the walker table
    from reports.sweep_index import build_index

    summary = {
        "status": "completed",
        "job": {"num": 3, "overrides": ["controller=pushoff"]},
        "results": job("pushoff", True),
    }
    page = build_index(tmp_path, [(tmp_path / "3", summary)])
    rows = _cell_rows(page.split("maximum tolerable disturbance per controller family")[1])
    assert dict(zip(rows[0], rows[1]))["job"] == "3"
    # a reduced-order law (design=regression_cmaes): CMA-ES's seed is the regression's gain, not LQR's, in the
    # table and in the findings
    reduced = job("pushoff_reduced", True)
    reduced["walker_control"]["seed_from"] = "regression"
    page = sweep_tables([job("foot_placement", True), reduced])
    rows = _cell_rows(page)
    head = rows[0]
    fp, red = (dict(zip(head, next(r for r in rows[1:] if r[0] == f))) for f in ("foot_placement", "pushoff_reduced"))
    assert red["LQR ours"] == red["LQR held-out"] == "-" and red["regression held-out"] == "1.86 ± 0.18 (20)"
    assert red["regression ours"] == fp["LQR ours"] != "-" and fp["regression ours"] == "-"
    checks = rows[1:]
    assert any("CMA-ES / regression" in r and "pushoff_reduced" in r for r in checks)
    assert not any("CMA-ES / LQR" in r and "pushoff_reduced" in r for r in checks)


def test_walker_findings_check_the_ranking_per_setting_and_average_cmaes_seeds():
    """No simulation: walker jobs by hand. Push-off's lead over foot placement is judged against 2x per figure (LQR,
    CMA-ES; held-out only where run), jobs differing in the CMA-ES seed alone count by their mean with their range, a
    family whose CMA-ES falls below its LQR is a 'no', and a sweep over another setting (the speed, the bout length) is
    checked apart."""
    from studies.walker3d.report import sweep_tables

    def job(family, h_lqr, h=None, seed=1, extra=()):
        return {
            "walker_control": {
                "family": family,
                "variant": "slow" if "robot.params.gait=slow" in extra else "normal",
                "section": "midstance",
                "gait": "normal",
                "disturbance": "ground_height",
                "h": h_lqr if h is None else h,
                "unit": "m",
                "gains_from": "lqr" if h is None else "cmaes",
                "max_floquet": 0.5,
                "gsn": 0.1,
                "h_lqr": h_lqr,
                "generations": 0 if h is None else 80,
                "cmaes_seed": None if h is None else seed,
                "wall_s": {},
                "fall_beyond": [],
            },
            "artifacts": {"evaluate": "k"},
            "job_overrides": [f"controller={family}", "+experiment=walker3d/table2", *extra]
            + ([] if h is None else [f"design.cmaes.seed={seed}"]),
        }

    jobs = [
        job("pushoff", 0.05, 0.06, seed=1),
        job("pushoff", 0.05, 0.08, seed=2),
        job("foot_placement", 0.02, 0.05),
        job("step_width", 0.025, 0.01),
        job("pushoff", 0.03, extra=("robot.params.gait=slow",)),
        job("foot_placement", 0.04, extra=("robot.params.gait=slow",)),
        job("pushoff", 0.09, extra=("evaluation.n_steps=50",)),
        job("foot_placement", 0.03, extra=("evaluation.n_steps=50",)),
    ]
    page = sweep_tables(jobs)
    rows = _cell_rows(page.split("findings, checked")[1])
    head, body = rows[0], [dict(zip(rows[0], r)) for r in rows[1:]]
    assert head == [
        "model",
        "disturbance",
        "setting",
        "gains",
        "scored on",
        "quantity",
        "ours",
        "study",
        "holds?",
        "runs",
    ]

    def check(setting, gains, quantity, model="normal"):
        return next(
            r
            for r in body
            if (r["model"], r["setting"], r["gains"], r["quantity"]) == (model, setting, gains, quantity)
        )

    po_fp = check("-", "CMA-ES", "push-off / foot placement")
    assert po_fp["ours"] == "1.40" and po_fp["study"] == "5.20" and po_fp["holds?"] == "push-off first, below 2x"
    assert po_fp["runs"] == f"pushoff: 2 ({0.06 * 100 / 1.09:.3g}-{0.08 * 100 / 1.09:.3g})"
    assert check("-", "CMA-ES / LQR", "pushoff")["runs"] == (
        f"LQR: 2 ({0.05 * 100 / 1.09:.3g}-{0.05 * 100 / 1.09:.3g}); "
        f"CMA-ES: 2 ({0.06 * 100 / 1.09:.3g}-{0.08 * 100 / 1.09:.3g})"
    )
    assert check("-", "LQR", "push-off / foot placement")["holds?"] == "yes (at least 2x)"
    assert check("-", "LQR", "best single family (of 3)")["ours"] == "pushoff"
    # with LQR step width comes second (0.025 against foot placement's 0.02): push-off's lead over it, too
    assert check("-", "LQR", "push-off / the next best (step_width)")["ours"] == "2.00"
    assert not any(r["quantity"].startswith("push-off / the next") for r in body if r["gains"] == "CMA-ES")
    assert check("-", "CMA-ES / LQR", "step_width")["holds?"] == "no"
    assert check("-", "CMA-ES / LQR", "pushoff")["ours"] == "1.40"
    # the speed is the model column's (not repeated as a setting); the bout length is a setting of its own
    slow = check("-", "LQR", "best single family (of 2)", "slow")
    assert (slow["ours"], slow["holds?"]) == ("foot_placement", "no")
    assert check("-", "LQR", "push-off / foot placement", "slow")["holds?"] == "no: foot_placement ahead"
    assert check("evaluation.n_steps=50", "LQR", "push-off / foot placement")["ours"] == "3.00"
    assert not any(r["scored on"] == "held-out patterns" for r in body)  # none were run
    # the walker table tells the replicate jobs apart by their seed
    assert "CMA-ES seed" in page.split("findings, checked")[0]


def test_walker_findings_judge_cmaes_over_lqr_pattern_by_pattern_on_the_held_out_patterns():
    """No simulation: walker jobs by hand. On the held-out patterns CMA-ES improves on its seed only where its
    tolerance less the seed's, pattern by pattern, averages more than twice its standard error: a gain on every
    pattern is a 'yes', a mean gain smaller than the patterns' scatter is 'within 2 standard errors' though the mean
    is higher, a loss a 'no'. Replicates (CMA-ES seeds) average their differences per pattern first; a summary without
    per-pattern figures (an older index entry) is judged by the means, as before."""
    import numpy as np

    from studies.walker3d.report import sweep_tables

    rng = np.random.default_rng(0)
    patterns = list(range(1, 21))
    seed_h = 0.02 + 0.002 * rng.standard_normal(20)

    def job(family, cma_h, seed=1, per_pattern=True):
        def held(h):
            out = {"mean": float(np.mean(h)), "std": float(np.std(h)), "n": 20}
            return {**out, "patterns": patterns, "per_pattern": [float(x) for x in h]} if per_pattern else out

        return {
            "walker_control": {
                "family": family,
                "variant": "normal",
                "section": "midstance",
                "gait": "normal",
                "disturbance": "ground_height",
                "h": 0.03,
                "unit": "m",
                "gains_from": "cmaes",
                "max_floquet": 0.5,
                "gsn": 0.1,
                "h_lqr": 0.02,
                "generations": 80,
                "cmaes_seed": seed,
                "wall_s": {},
                "fall_beyond": [],
                "held_out": held(cma_h),
                "held_out_lqr": held(seed_h),
            },
            "artifacts": {"evaluate": "k"},
            "job_overrides": [f"controller={family}", "+experiment=walker3d/table2", f"design.cmaes.seed={seed}"],
        }

    # push-off: 1 mm better on every pattern; foot placement: the mean 0.1 mm higher, the patterns scattered by 2 mm
    # either way; step width: lower on every pattern; ankle roll: two CMA-ES seeds, +3 mm and -1 mm on each pattern
    # (together +1 mm: a 'yes' by their average); all inputs: higher on average but no per-pattern figures
    scatter = 0.002 * np.where(np.arange(20) % 2 == 0, 1.0, -1.0)
    jobs = [
        job("pushoff", seed_h + 0.001),
        job("foot_placement", seed_h + 0.0001 + scatter),
        job("step_width", seed_h - 0.0005),
        job("ankle_roll", seed_h + 0.003, seed=1),
        job("ankle_roll", seed_h - 0.001, seed=2),
        job("all_inputs", seed_h + 0.0001 + scatter, per_pattern=False),
    ]
    page = sweep_tables(jobs)
    body = _findings(page)

    def verdict(family, scored="held-out patterns"):
        return next(
            r["holds?"] for r in body if (r["gains"], r["quantity"], r["scored on"]) == ("CMA-ES / LQR", family, scored)
        )

    assert verdict("pushoff") == "yes (+0.0917 ± 0.0000 % of the leg paired, higher on 20 of 20)"  # 1 mm of 1.09 m
    fp = verdict("foot_placement")
    # the mean gain, 0.0092 % of the leg, is under a quarter of its standard error, 0.0421
    assert fp == "within 2 standard errors (+0.0092 ± 0.0421 % of the leg paired, higher on 10 of 20)"
    assert verdict("step_width").startswith("no (-") and verdict("step_width").endswith("higher on 0 of 20)")
    assert verdict("ankle_roll") == "yes (+0.0917 ± 0.0000 % of the leg paired, higher on 20 of 20)"
    assert verdict("all_inputs") == "yes"  # the means alone: higher
    # on the design's own pattern there is no scatter to judge by: higher is a 'yes'
    assert verdict("foot_placement", "the design's pattern") == "yes"


def test_walker_figures_without_a_fall_up_to_the_cap_are_lower_bounds_that_rank_nothing():
    """No simulation: walker jobs by hand, as a lateral impulse at the strike on the hinge-toe walker gives them
    (double support takes it: every search stops at evaluation.max_magnitude). The sweep table says 'at least' and
    that no bout fell; the findings call every comparison of such a figure undecided instead of a yes or a no;
    an uncensored setting beside it is judged as before."""
    from studies.walker3d.report import sweep_tables

    def job(family, h, capped, extra=()):
        held = {"mean": h, "std": 0.0 if capped else 0.1 * h, "n": 20, "capped": 20 if capped else 0}
        return {
            "walker_control": {
                "family": family,
                "variant": "normal",
                "section": "midstance",
                "gait": "normal",
                "disturbance": "lateral_impulse",
                "h": h,
                "unit": "N s",
                "gains_from": "lqr",
                "max_floquet": 0.8,
                "gsn": 0.1,
                "h_lqr": h,
                "generations": 0,
                "wall_s": {},
                "fall_beyond": [] if capped else ["clearance, in step 5"],
                "capped": 1 if capped else 0,
                "held_out": held,
                "held_out_lqr": held,
            },
            "artifacts": {"evaluate": "k"},
            "job_overrides": [f"controller={family}", *extra],
        }

    at = "robot.params.lateral_impulse_at="
    jobs = [
        job("pushoff", 65.536, True, (at + "before_strike",)),
        job("foot_placement", 65.536, True, (at + "before_strike",)),
        job("pushoff", 15.5, False, (at + "toe_off",)),
        job("foot_placement", 9.3, False, (at + "toe_off",)),
    ]
    page = sweep_tables(jobs)
    table = page.split("findings, checked")[0]
    rows = _cell_rows(table)
    head = rows[0]
    capped_row = next(dict(zip(head, r)) for r in rows[1:] if r[0] == "pushoff" and "no fall" in " ".join(r))
    assert capped_row["LQR held-out"] == "at least 65.54 ± 0.00 (20; no fall up to the cap on 20)"
    assert capped_row["fall just beyond ours"] == "no fall up to evaluation.max_magnitude on 1 pattern(s)"
    body = _findings(page)

    def verdict(setting, quantity, scored):
        return next(
            r["holds?"] for r in body if (r["setting"], r["quantity"], r["scored on"]) == (setting, quantity, scored)
        )

    for scored in ("the design's pattern", "held-out patterns"):
        assert verdict(at + "before_strike", "best single family (of 2)", scored) == (
            "undecided: no fall up to evaluation.max_magnitude for foot_placement, pushoff (a lower bound, not a "
            "tolerance)"
        )
        assert verdict(at + "before_strike", "push-off / foot placement", scored).startswith("undecided")
        assert (
            next(
                r["ours"]
                for r in body
                if (r["setting"], r["quantity"], r["scored on"])
                == (at + "before_strike", "push-off / foot placement", scored)
            )
            == "1.00 (of lower bounds)"
        )
        assert verdict(at + "toe_off", "best single family (of 2)", scored) == "yes"
        assert verdict(at + "toe_off", "push-off / foot placement", scored) == "push-off first, below 2x"


def test_a_lower_bound_decides_a_comparison_wherever_every_value_it_allows_gives_the_same_verdict():
    """No simulation: a lower bound (no fall up to the cap) still ranks where its range settles it. Push-off's
    bound far above foot placement's tolerance: push-off first and at least 2x, decided. Foot placement's bound above
    push-off's tolerance: push-off not first, decided. Push-off's bound a little above: first, but whether by 2x is
    open. CMA-ES's bound above LQR's tolerance on its own pattern: an improvement there; held out, where the verdict
    is a paired test that needs every pattern's figure, undecided. CMA-ES and its seed both bounds: undecided."""
    from studies.walker3d.report import sweep_tables

    def job(family, h, capped, case, cmaes=None):
        held = {"mean": h, "std": 0.0 if capped else 0.1 * h, "n": 20, "capped": 20 if capped else 0}
        w = {
            "family": family,
            "variant": "normal",
            "section": "midstance",
            "gait": "normal",
            "disturbance": "lateral_impulse",
            "h": h,
            "unit": "N s",
            "gains_from": "lqr",
            "max_floquet": 0.8,
            "gsn": 0.1,
            "h_lqr": h,
            "generations": 0,
            "wall_s": {},
            "fall_beyond": [] if capped else ["clearance, in step 5"],
            "capped": 1 if capped else 0,
            "held_out": held,
            "held_out_lqr": held,
        }
        if cmaes is not None:  # CMA-ES from this LQR gain: its figure, capped on every pattern
            w.update(
                gains_from="cmaes",
                h=cmaes,
                capped=1,
                generations=3,
                held_out={"mean": cmaes, "std": 0.0, "n": 20, "capped": 20},
            )
        return {
            "walker_control": w,
            "artifacts": {"evaluate": "k"},
            "job_overrides": [f"controller={family}", f"case={case}"],
        }

    seed_capped = job("ankle_roll", 65.536, True, "e", cmaes=65.536)
    seed_capped["walker_control"].update(capped_seed=True, held_out_lqr=seed_capped["walker_control"]["held_out"])
    jobs = [
        seed_capped,
        job("pushoff", 65.536, True, "a"),
        job("foot_placement", 9.3, False, "a"),
        job("pushoff", 15.5, False, "b"),
        job("foot_placement", 65.536, True, "b"),
        job("pushoff", 12.0, True, "c"),
        job("foot_placement", 9.3, False, "c"),
        job("ankle_roll", 4.0, False, "d", cmaes=65.536),
        job("pushoff", 5.0, False, "d"),
    ]
    body = _findings(sweep_tables(jobs))

    def row(case, quantity, scored="held-out patterns", gains="LQR"):
        return next(
            r
            for r in body
            if (r["setting"], r["quantity"], r["scored on"], r["gains"]) == (f"case={case}", quantity, scored, gains)
        )

    for scored in ("the design's pattern", "held-out patterns"):
        assert row("a", "best single family (of 2)", scored)["holds?"] == "yes, with pushoff a lower bound"
        r = row("a", "push-off / foot placement", scored)
        assert (r["ours"], r["holds?"]) == ("at least 7.05", "yes (at least 2x), with pushoff a lower bound")
        assert row("b", "best single family (of 2)", scored)["holds?"] == "no, with foot_placement a lower bound"
        r = row("b", "push-off / foot placement", scored)
        assert (r["ours"], r["holds?"]) == (
            "at most 0.24",
            "no: foot_placement ahead, with foot_placement a lower bound",
        )
        assert row("c", "best single family (of 2)", scored)["holds?"] == "yes, with pushoff a lower bound"
        r = row("c", "push-off / foot placement", scored)
        assert r["ours"] == "at least 1.29" and r["holds?"].startswith(
            "undecided: no fall up to evaluation.max_magnitude for pushoff"
        )
    assert (
        row("d", "ankle_roll", "the design's pattern", "CMA-ES / LQR")["holds?"] == "yes, with CMA-ES's a lower bound"
    )
    assert row("d", "ankle_roll", "the design's pattern", "CMA-ES / LQR")["ours"] == "at least 16.38"
    assert row("d", "ankle_roll", "held-out patterns", "CMA-ES / LQR")["holds?"].startswith("undecided")
    # CMA-ES's LQR seed met no fall on its own pattern either (capped_seed: generation 0's figure is the largest
    # magnitude tried): two lower bounds of the same figure decide nothing, and neither bounds the ratio (it read
    # "at least 1.00" before, as if the seed's figure were exact)
    r = row("e", "ankle_roll", "the design's pattern", "CMA-ES / LQR")
    assert r["holds?"].startswith("undecided") and r["ours"] == "1.00 (of lower bounds)", r


def test_tolerances_of_zero_rank_nothing_and_a_refused_seed_is_no_measured_figure():
    """Two families that both fall undisturbed (h = 0) have no ratio: 0 / 0, not inf, and push-off does not lead
    (it read "inf, yes (at least 2x)" before). A seed design.cmaes.stable_only refused unsimulated has generation 0's
    h of 0 as a score, not a tolerance: the table says so, and CMA-ES over it is judged on the held-out patterns
    (where the seed was walked) only."""
    import pandas as pd

    from reports.html import seed_tolerance
    from studies.walker3d.report import sweep_tables

    def job(family, h, case, extra=None):
        held = {"mean": h, "std": 0.0, "n": 20, "capped": 0}
        w = {
            "family": family,
            "variant": "normal",
            "section": "midstance",
            "gait": "normal",
            "disturbance": "ground_height",
            "h": h,
            "unit": "m",
            "gains_from": "lqr",
            "max_floquet": 0.8,
            "gsn": 0.1,
            "h_lqr": h,
            "generations": 0,
            "wall_s": {},
            "fall_beyond": [],
            "capped": 0,
            "held_out": held,
            "held_out_lqr": held,
            **(extra or {}),
        }
        return {
            "walker_control": w,
            "artifacts": {"evaluate": "k"},
            "job_overrides": [f"controller={family}", f"case={case}"],
        }

    refused = {
        "seed_from": "regression",
        "gains_from": "cmaes",
        "h": 0.012,
        "h_lqr": None,
        "generations": 5,
        "held_out": {"mean": 0.011, "std": 0.001, "n": 20, "capped": 0},
        "held_out_lqr": {"mean": 0.002, "std": 0.001, "n": 20, "capped": 0},
    }
    jobs = [
        job("pushoff", 0.0, "a"),
        job("foot_placement", 0.0, "a"),
        job("step_width", 0.0, "a"),
        job("pushoff", 0.012, "b", refused),
    ]
    page = sweep_tables(jobs)
    body = _findings(page)

    def row(case, quantity, scored="the design's pattern", gains="LQR"):
        return next(
            r
            for r in body
            if (r["setting"], r["quantity"], r["scored on"], r["gains"]) == (f"case={case}", quantity, scored, gains)
        )

    assert row("a", "best single family (of 3)")["holds?"] == "no"
    r = row("a", "push-off / foot placement")
    assert (r["ours"], r["holds?"]) == (
        "0 / 0",
        "no: neither push-off nor foot_placement tolerates any disturbance (0 / 0)",
    )
    assert not any(
        r["setting"] == "case=b" and r["scored on"] == "the design's pattern" and r["gains"].startswith("CMA-ES /")
        for r in body
    )  # no figure of the refused seed on its own pattern to set CMA-ES beside
    held = row("b", "pushoff", "held-out patterns", "CMA-ES / regression")
    assert held["ours"] == "5.50"
    assert "refused: not linearly stable (stable_only)" in page
    # the seed's h as the sweep index reads it from CMA-ES's history
    assert seed_tolerance(pd.DataFrame({"h_best": [0.0, 0.01], "refused": [1, 0]})) is None
    assert seed_tolerance(pd.DataFrame({"h_best": [0.004, 0.01], "refused": [0, 0]})) == 0.004
    assert seed_tolerance(pd.DataFrame({"h_best": [0.004, 0.01]})) == 0.004  # a history from before the column


def test_the_findings_test_whether_floquet_multipliers_or_the_gait_sensitivity_norm_rank_the_tolerances():
    """No simulation: five LQR jobs by hand whose gait sensitivity norms fall as their tolerances rise (a rank
    correlation of -1: p = 2/120 over the 120 orderings) and whose multipliers are unrelated to them. The findings say
    the norm ranks them (where the study's +0.60 did not) and the multiplier does not; the study's figures are its
    published LQR ones. With four families the exact test cannot reach 0.05, and says so."""
    from studies.walker3d.findings import spearman
    from studies.walker3d.report import sweep_tables

    assert spearman([1, 2, 3], [3, 2, 1]) == (-1.0, 1 / 3)
    assert spearman([1, 2, 3, 4, 5], [1, 2, 3, 4, 5])[1] == 2 / 120
    h = {"step_width": 0.011, "foot_placement": 0.016, "ankle_roll": 0.009, "pushoff": 0.031, "all_inputs": 0.033}
    gsn = {"step_width": 3.0, "foot_placement": 2.7, "ankle_roll": 6.3, "pushoff": 1.3, "all_inputs": 0.57}
    floquet = {"step_width": 0.80, "foot_placement": 0.79, "ankle_roll": 0.83, "pushoff": 0.89, "all_inputs": 0.76}

    def job(family, gait="normal"):
        held = {"mean": h[family], "std": 0.1 * h[family], "n": 20, "capped": 0}
        return {
            "walker_control": {
                "family": family,
                "variant": gait,
                "section": "midstance",
                "gait": gait,
                "disturbance": "ground_height",
                "h": h[family],
                "unit": "m",
                "gains_from": "lqr",
                "max_floquet": floquet[family],
                "gsn": gsn[family],
                "h_lqr": h[family],
                "generations": 0,
                "wall_s": {},
                "fall_beyond": [],
                "capped": 0,
                "held_out": held,
                "held_out_lqr": held,
            },
            "artifacts": {"evaluate": "k"},
            "job_overrides": [f"controller={family}", f"robot.params.gait={gait}"],
        }

    jobs = [job(f) for f in h] + [job(f, "slow") for f in h if f != "all_inputs"]
    body = _findings(sweep_tables(jobs))

    def row(model, what):
        return next(
            r
            for r in body
            if r["model"] == model and r["quantity"].startswith(f"rank correlation of the tolerance with the {what}")
        )

    r = row("normal", "gait sensitivity norm")
    assert (r["ours"], r["study"], r["holds?"], r["scored on"]) == (
        "-1.00 (p = 0.017)",
        "+0.60",
        "no: they rank together (p = 0.017)",
        "held-out patterns",
    )
    assert "over 5 families" in r["quantity"]
    r = row("normal", "largest closed-loop multiplier")
    assert r["ours"] == "-0.40 (p = 0.517)" and r["holds?"] == "yes (p = 0.52)" and r["study"] == "-0.05"
    r = row("slow", "gait sensitivity norm")
    assert r["holds?"] == "untested: 4 families (p < 0.05 needs 5)" and r["study"] == "-"
    # the tolerance table sets the study's LQR multiplier and norm beside ours, with the ratio, at the normal speed
    # only (the study's are of that gait); a sweep of CMA-ES jobs alone has no such columns
    rows = _cell_rows(sweep_tables(jobs).split("findings, checked")[0])
    table = [dict(zip(rows[0], r)) for r in rows[1:] if len(r) == len(rows[0])]
    pushoff = {t["model"]: t for t in table if t["family"] == "pushoff"}
    assert (pushoff["normal"]["max |Floquet| study (LQR)"], pushoff["normal"]["max |Floquet| ours / study"]) == (
        "0.533",
        f"{0.89 / 0.533:.2f}",
    )
    assert (pushoff["normal"]["GSN study (LQR)"], pushoff["normal"]["GSN ours / study"]) == (
        "0.235",
        f"{1.3 / 0.235:.2f}",
    )
    assert pushoff["slow"]["GSN study (LQR)"] == pushoff["slow"]["GSN ours / study"] == "-"
    cmaes = [{**j, "walker_control": {**j["walker_control"], "gains_from": "cmaes"}} for j in jobs]
    assert "GSN study (LQR)" not in sweep_tables(cmaes)
