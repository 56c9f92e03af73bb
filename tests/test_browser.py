"""The HTML report and the sweep index in a real browser: headless Chromium driven by Playwright.

Playwright's Python package drives Debian's ``/usr/bin/chromium`` (no browser download).
Each page is opened from a ``file://`` URL with every other request blocked and recorded;
the tests check that none was attempted, that there are no console or page errors, that
every inline SVG figure renders with a non-zero size and actually paints, that the tables
are there, and that the index table sorts when a header is clicked.

The report and the index come from real runs on tiny budgets (in this process: three
studies, one study that fails, their reports and summaries, and the index over them; the
Hydra path that writes them in a multirun is tested in test_sweep_index.py).

Screenshots of each page's first screen are saved as ``browser_report.png`` and
``browser_sweep_index.png`` in ``$PYTEST_ARTIFACTS`` if set, else in ``.cache/test-artifacts/``
of the repository (git-ignored).

Skipped, with the reason, when ``/usr/bin/chromium`` or the playwright package is missing,
unless the environment variable ``CI`` is set (non-empty): then missing ones fail the test.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import pytest

from conftest import ROOT, compose
from pipeline.callbacks import error_record, write_summary
from pipeline.schema import validate
from pipeline.orchestration import run_study
from pipeline.store import ArtifactStore
from reports import write_report
from reports.sweep_index import run_results, write_index

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
TINY = ["evaluation=quick", "evaluation.n_steps=8"]
TINY_CMAES = ["design.cmaes.population=4", "design.cmaes.max_generations=2", "executor.workers=1"]


def artifacts_dir() -> Path:
    d = Path(os.environ.get("PYTEST_ARTIFACTS") or ROOT / ".cache" / "test-artifacts")
    d.mkdir(parents=True, exist_ok=True)
    return d


@pytest.fixture(scope="module")
def browser():
    missing = []
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        missing.append(f"{CHROMIUM} not found (Debian: apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing.append("the playwright Python package is not installed (pip install -e '.[dev]')")
    if missing:
        if os.environ.get("CI"):
            pytest.fail("CI is set, so the browser test must run, but " + "; ".join(missing))
        pytest.skip("browser test needs headless Chromium: " + "; ".join(missing))
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        yield b
        b.close()


@pytest.fixture(scope="module")
def site(browser, tmp_path_factory):
    """A sweep folder as a multirun leaves it: jobs 0, 1, 10 completed, job 2 failed, and index.html."""
    root = tmp_path_factory.mktemp("site")
    store, sweep = root / "store", root / "sweep"
    jobs = {0: ["design=lqr"], 1: ["design=cmaes", *TINY_CMAES], 10: ["design=lqr", "design.lqr.R=10.0"]}
    for num, overrides in jobs.items():
        run = run_study(validate(compose([*TINY, f"store={store}", *overrides])), ArtifactStore(store))
        write_report(run, sweep / str(num) / "report.html", overrides=overrides)
        res = run_results(run)
        write_summary(
            sweep / str(num),
            {
                "status": "completed",
                "job": {"num": num, "overrides": overrides},
                "return_value": res["h"],
                "results": res,
                "error": None,
                "report": "report.html",
            },
        )
    failing = ["design=lqr", "limit_cycle.max_iterations=1"]
    with pytest.raises(Exception) as err:
        run_study(validate(compose([*TINY, f"store={store}", *failing])), ArtifactStore(store))
    write_summary(
        sweep / "2",
        {
            "status": "failed",
            "job": {"num": 2, "overrides": failing},
            "results": None,
            "error": error_record(err.value),
            "report": None,
        },
    )
    return write_index(sweep), sweep


class Visit:
    """A page opened from a file:// URL with every non-file request blocked and recorded."""

    def __init__(self, browser, url: str):
        self.context = browser.new_context(viewport={"width": 1280, "height": 800})
        self.blocked: list[str] = []
        self.errors: list[str] = []
        self.context.route("**/*", self._route)
        self.page = self.context.new_page()
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(f"console: {m.text}"))
        self.page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        self.page.goto(url, wait_until="load")

    def _route(self, route):
        url = route.request.url
        if url.startswith("file://"):
            route.continue_()
        else:
            self.blocked.append(url)
            route.abort()

    def check_clean(self):
        assert self.blocked == [], f"the page tried to reach the network: {self.blocked}"
        assert self.errors == []

    def close(self):
        self.context.close()


def _paints(png: bytes) -> bool:
    """True if an element's screenshot is not one flat colour."""
    from PIL import Image

    lo, hi = Image.open(io.BytesIO(png)).convert("L").getextrema()
    return hi - lo > 64


def _check_figures(page, n: int) -> None:
    """The page has n inline SVG figures, each of a real size and not blank."""
    svgs = page.locator("svg")
    assert svgs.count() == n
    for i in range(n):
        svg = svgs.nth(i)
        svg.scroll_into_view_if_needed()
        box = svg.bounding_box()
        assert box and box["width"] > 100 and box["height"] > 50, (i, box)
        assert _paints(svg.screenshot()), f"figure {i} renders blank"


def test_report_renders_offline_with_its_figures_and_tables(browser, site):
    _, sweep = site
    report = sweep / "1" / "report.html"  # the CMA-ES job: both figures
    v = Visit(browser, report.as_uri())
    try:
        page = v.page
        assert page.locator("h1").inner_text().startswith("Walking-controller study")
        _check_figures(page, 2)  # CMA-ES convergence and the tolerance search
        assert page.locator("table").count() >= 10
        assert page.locator("#provenance").count() == 1
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=str(artifacts_dir() / "browser_report.png"))
        v.check_clean()
    finally:
        v.close()


def test_walker3d_report_renders_offline_with_its_figures(browser, tmp_path):
    store = tmp_path / "store"
    overrides = ["robot=walker3d", "design=lqr", "evaluation.n_steps=5", "~evaluation.engine_settings.compiled"]
    run = run_study(validate(compose([*overrides, f"store={store}"])), ArtifactStore(store))
    report = write_report(run, tmp_path / "walker3d" / "report.html", overrides=overrides)
    v = Visit(browser, report.as_uri())
    try:
        page = v.page
        assert page.locator("h1").inner_text().startswith("3-D walker")
        _check_figures(
            page, 4
        )  # the phase timeline, one step's angles, torques and forces, the tolerance search, energy
        assert page.locator("#study").count() == 1 and page.locator("#tolerance").count() == 1
        assert page.locator("#energy").count() == 1 and page.locator("#linear").count() == 1
        assert "ours / target" in page.locator("h2#gait + table").inner_text()
        assert "ours / study" in page.locator("h2#study + table").inner_text()
        assert "ours, held-out patterns" in page.locator("h2#study + table").inner_text()
        assert "(20)" in page.locator("h2#study + table").inner_text()  # conf/evaluation/walker3d.yaml's 20 patterns
        assert (
            "decides its inputs at heel strike" in page.content()
        )  # the push-off family's section, said beside the study
        assert page.locator("#provenance").count() == 1
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=str(artifacts_dir() / "browser_walker3d_report.png"))
        v.check_clean()
    finally:
        v.close()


def _order(page, col: int, attr: str | None = None) -> list[str]:
    """Column ``col`` of the index table, top to bottom: cell texts, or an attribute of the cells."""
    get = f"r.cells[{col}].getAttribute('{attr}')" if attr else f"r.cells[{col}].textContent.trim()"
    return page.eval_on_selector_all("#jobs tbody tr", f"rows => rows.map(r => {get})")


def test_sweep_index_renders_offline_links_reports_and_sorts(browser, site):
    index, sweep = site
    v = Visit(browser, index.as_uri())
    try:
        page = v.page
        page.screenshot(path=str(artifacts_dir() / "browser_sweep_index.png"))
        heads = page.eval_on_selector_all("#jobs thead th", "hs => hs.map(h => h.textContent.trim())")
        job, status, floquet = heads.index("job"), heads.index("status"), heads.index("closed-loop max |Floquet|")
        assert _order(page, job) == ["0", "1", "2", "10"]  # job order, numerically
        assert page.locator("svg").count() == 0 and page.locator("table#jobs").count() == 1

        # Every report link is relative and leads to an existing report.
        hrefs = page.eval_on_selector_all("#jobs a", "as => as.map(a => [a.getAttribute('href'), a.href])")
        reports = [(rel, url) for rel, url in hrefs if rel.endswith("report.html")]
        assert sorted(rel for rel, _ in reports) == ["0/report.html", "1/report.html", "10/report.html"]
        for _, url in reports:
            assert url.startswith("file://") and Path(url[len("file://") :]).is_file()

        th = page.locator("#jobs thead th")
        th.nth(job).click()  # already in that order: ascending
        assert _order(page, job) == ["0", "1", "2", "10"]
        assert th.nth(job).get_attribute("aria-sort") == "ascending"
        th.nth(job).click()  # numeric, not text, order ("2" > "10" as text)
        assert _order(page, job) == ["10", "2", "1", "0"]
        assert th.nth(job).get_attribute("aria-sort") == "descending"

        # Sorting by value is stable: ties keep the order they had; the failed job (no value) goes last.
        before = _order(page, job)
        values = {r: float(v) for r, v in zip(before, _order(page, floquet, "data-v")) if v}
        th.nth(floquet).click()
        assert _order(page, job) == [*sorted(values, key=values.get), "2"]
        th.nth(floquet).click()
        assert _order(page, job) == [*sorted(values, key=lambda r: -values[r]), "2"]
        assert len(set(values.values())) >= 2  # R = 10 gives another gain: the sort is not vacuous

        th.nth(status).press("Enter")  # keyboard works too
        assert _order(page, status) == ["completed", "completed", "completed", "failed"]
        failed = page.locator("#jobs tbody tr", has_text="failed")
        assert "LimitCycleError" in failed.inner_text()

        # Following a link opens the job's report (still offline).
        page.locator("#jobs a", has_text="10/report.html").click()
        page.wait_for_load_state("load")
        assert page.url.endswith("/10/report.html")
        assert page.locator("h1").inner_text().startswith("Walking-controller study")
        assert page.locator("svg").count() >= 1
        v.check_clean()
    finally:
        v.close()


def test_the_browser_blocks_and_records_network_requests(browser, tmp_path):
    """The harness itself: a page that reaches out is caught (so an empty list above means something)."""
    page = tmp_path / "leaky.html"
    page.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>x</title></head><body>"
        "<img src='http://example.invalid/x.png' alt=''></body></html>"
    )
    v = Visit(browser, page.as_uri())
    try:
        v.page.wait_for_timeout(200)
        assert any(u.startswith("http://example.invalid/") for u in v.blocked)
    finally:
        v.close()
