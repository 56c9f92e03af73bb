"""The pipeline end to end on tiny budgets: stages, caching, resumption, report, CLI, DVC."""

from __future__ import annotations

import html.parser
import os
import pickle
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, compose
from pipeline import design as design_module
from pipeline.evaluation import Policy, max_tolerable_disturbance, tolerance
from pipeline.registry import DISTURBANCES
from pipeline.schema import validate
from plants import ConfigError
from pipeline.orchestration import run_study
from pipeline.store import ArtifactStore, unseal
from reports import write_report

TINY = ["evaluation=quick", "evaluation.n_steps=8"]
TINY_CMAES = ["design.cmaes.population=4", "design.cmaes.max_generations=2", "executor.workers=1"]


def study(overrides, store):
    extra = TINY_CMAES if "design=cmaes" in overrides else []
    return validate(compose([*TINY, *extra, f"store={store}", *overrides]))


@pytest.fixture(scope="module")
def cmaes_run(tmp_path_factory):
    store = tmp_path_factory.mktemp("artifacts")
    s = study(["design=cmaes"], store)
    return s, run_study(s, ArtifactStore(store)), store


def test_all_stages_run_and_agree(cmaes_run):
    s, run, _ = cmaes_run
    arts = run.artifacts
    assert list(arts) == ["limit_cycle", "linearize", "lqr", "cmaes", "evaluate"]
    assert arts["limit_cycle"].summary["residual"] <= s.limit_cycle.tolerance
    assert arts["limit_cycle"].summary["period_s"] == pytest.approx(0.73446, abs=1e-4)
    A, B = arts["linearize"].matrix("A"), arts["linearize"].matrix("B")
    K = arts["lqr"].matrix("K")
    assert A.shape == (4, 4) and B.shape == (4, 1) and K.shape == (1, 4)
    assert arts["linearize"].summary["halving_change"] < s.linearize.halving_tolerance
    # The LQR gain stabilizes the linear map (and the passive gait is already stable).
    assert arts["lqr"].summary["closed_loop_max_multiplier"] < 1.0
    assert arts["linearize"].summary["open_loop_max_multiplier"] < 1.0
    hist = arts["cmaes"].table
    assert list(hist["generation"]) == [0, 1, 2]
    assert np.all(np.diff(hist["h_best_so_far"]) >= 0)  # best so far never gets worse
    ev = arts["evaluate"].summary
    assert ev["gains_from"] == "cmaes" and ev["h_mean"] == pytest.approx(arts["cmaes"].summary["h_best"])
    assert ev["h_mean"] > 0 and ev["closed_loop_max_multiplier"] > 0


def test_inert_states_are_those_nothing_moves():
    """A state no input, disturbance or moving state feeds stays on the cycle; one fed only by such a state too;
    one an input feeds moves, and so does every state it feeds."""
    from pipeline.evaluation import inert_states

    A = np.array([[0.5, 0.0, 0.0, 0.3], [0.1, 0.2, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    B, W = np.array([[0.0], [1.0], [0.0], [0.0]]), np.array([[1.0], [0.0], [0.0], [0.0]])
    assert inert_states(A, B, W).tolist() == [False, False, True, True]  # x3 is fed only by x2, which nothing moves
    B[2, 0] = 1.0
    assert not inert_states(A, B, W).any()
    A[3, 2], B[2, 0] = 1e-14, 0.0  # finite-difference round-off counts as zero
    assert inert_states(A, B, W).tolist() == [False, False, True, True]


def test_second_identical_run_recomputes_nothing(cmaes_run, caplog):
    s, _, store = cmaes_run
    with caplog.at_level("INFO", logger="pipeline"):
        again = run_study(s, ArtifactStore(store))
    assert all(a.cached for a in again.artifacts.values())
    assert "computed artifact" not in caplog.text and caplog.text.count("cached artifact") == 5


def test_changing_one_stage_recomputes_it_and_later_ones_only(cmaes_run):
    s, first, store = cmaes_run
    s2 = study(["design=cmaes", "design.lqr.R=3.0"], store)
    run = run_study(s2, ArtifactStore(store))
    cached = {k: a.cached for k, a in run.artifacts.items()}
    assert cached == {"limit_cycle": True, "linearize": True, "lqr": False, "cmaes": False, "evaluate": False}


def test_tolerance_search_brackets_a_fall(cmaes_run):
    s, run, _ = cmaes_run
    ev = run.artifacts["evaluate"]
    t = ev.table
    h, fail = ev.summary["h_per_pattern"][0], ev.summary["first_failure"][0]
    assert h < fail
    assert bool(t[t["magnitude"] == h]["survived"].iloc[0]) and not bool(t[t["magnitude"] == fail]["survived"].iloc[0])
    assert (fail - h) <= s.evaluation.bisection_tolerance * fail
    assert set(t[~t["survived"]]["outcome"]) <= {"fall", "solver_failure"}


def test_graded_tolerance_lies_in_the_bracket_and_follows_the_falling_bout(cmaes_run):
    """ToleranceResult.graded (design.cmaes.cost=graded_h): h plus the bracket's width times the share of the bout
    the first failing magnitude lasted, so it lies in [h, first failure); h itself when nothing failed or the
    undisturbed bout did."""
    from conftest import step_map as cached_step_map
    from pipeline.evaluation import BoutResult, ToleranceResult
    from plants import Outcome

    s, run, _ = cmaes_run
    lc, K = run.artifacts["limit_cycle"], run.artifacts["lqr"].matrix("K")
    sm = cached_step_map("compiled", **s.engine.settings)
    policy = Policy(lc.table["x_star"].to_numpy(), np.zeros(1), K, tuple(s.controller.limits), np.array([0]))
    n = s.evaluation.n_steps
    r = max_tolerable_disturbance(sm, policy, DISTURBANCES["ground_height"], s.evaluation, 0)
    fall = [b for m, b in r.trials if m == r.first_failure]
    assert len(fall) == 1 and not fall[0].survived and 0 <= fall[0].steps < n
    g = r.graded(n)
    assert g == pytest.approx(r.magnitude + (r.first_failure - r.magnitude) * fall[0].steps / n, rel=1e-15)
    assert r.magnitude <= g < r.first_failure
    # the same bracket, the falling bout ending at its first step or its last: h, and up to the bracket's 1 - 1/n

    def ending_in(steps):
        trials = [(m, BoutResult(steps, Outcome.FALL) if m == r.first_failure else b) for m, b in r.trials]
        return ToleranceResult(0, r.magnitude, r.first_failure, False, trials).graded(n)

    assert ending_in(0) == r.magnitude <= g <= ending_in(n - 1) < r.first_failure
    assert ending_in(n - 1) == pytest.approx(r.first_failure - (r.first_failure - r.magnitude) / n, rel=1e-15)
    assert ToleranceResult(0, 0.5, np.inf, True, [(0.5, BoutResult(n, Outcome.STEP))]).graded(n) == 0.5
    assert ToleranceResult(0, 0.0, 0.0, False, [(0.0, BoutResult(3, Outcome.FALL))]).graded(n) == 0.0


def test_common_random_numbers_give_the_same_tolerance(cmaes_run):
    from conftest import step_map as cached_step_map

    s, run, _ = cmaes_run
    lc, K = run.artifacts["limit_cycle"], run.artifacts["lqr"].matrix("K")
    sm = cached_step_map("compiled", **s.engine.settings)
    policy = Policy(lc.table["x_star"].to_numpy(), np.zeros(1), K, tuple(s.controller.limits), np.array([0]))
    a = max_tolerable_disturbance(sm, policy, DISTURBANCES["ground_height"], s.evaluation, 0)
    b = max_tolerable_disturbance(sm, policy, DISTURBANCES["ground_height"], s.evaluation, 0)
    assert a.magnitude == b.magnitude and [m for m, _ in a.trials] == [m for m, _ in b.trials]


def test_held_out_patterns_are_new_draws_evaluated_beside_the_tuned_one(cmaes_run):
    """evaluation.holdout_patterns: the evaluate stage alone reruns (CMA-ES never sees those patterns, so its
    artifact keeps its key) and reports h of the CMA-ES and the LQR gains on patterns after the evaluation's own."""
    from conftest import step_map as cached_step_map

    s, first, store = cmaes_run
    s2 = study(["design=cmaes", "evaluation.holdout_patterns=3"], store)
    run = run_study(s2, ArtifactStore(store))
    assert {k: a.cached for k, a in run.artifacts.items()} == {
        "limit_cycle": True,
        "linearize": True,
        "lqr": True,
        "cmaes": True,
        "evaluate": False,
    }
    ev = run.artifacts["evaluate"].summary
    assert ev["h_per_pattern"] == first.artifacts["evaluate"].summary["h_per_pattern"]  # the tuned pattern: as before
    held, seed = ev["held_out"], ev["held_out_seed"]
    assert held["patterns"] == seed["patterns"] == [1, 2, 3] and seed["gains_from"] == "lqr"  # quick: patterns = 1
    dist = DISTURBANCES["ground_height"]
    units = [dist.unit_pattern(s2.evaluation.seed, k, s2.evaluation.n_steps) for k in range(4)]
    assert all(not np.allclose(units[0], u) for u in units[1:])
    sm = cached_step_map("compiled", **s2.engine.settings)
    lc = run.artifacts["limit_cycle"]
    for gains, summary in ((run.artifacts["cmaes"].summary["K"], held), (run.artifacts["lqr"].matrix("K"), seed)):
        law = Policy(
            lc.table["x_star"].to_numpy(), np.zeros(1), np.asarray(gains), tuple(s2.controller.limits), np.array([0])
        )
        alone = [max_tolerable_disturbance(sm, law, dist, s2.evaluation, k).magnitude for k in (1, 2, 3)]
        assert summary["h_per_pattern"] == pytest.approx(alone, rel=1e-12)
        assert summary["h_mean"] == pytest.approx(np.mean(alone)) and len(summary["fall_beyond"]) == 3
        # those searches, together, walk the undisturbed bout once: its result is every pattern's first trial
        together = tolerance(sm, law, dist, s2.evaluation, [1, 2, 3])
        assert [r.magnitude for r in together] == alone and all(r.trials[0][0] == 0.0 for r in together)
        assert together[1].trials[0][1] is together[0].trials[0][1] is together[2].trials[0][1]
    # a deterministic probe has no other patterns to hold out
    probe = run_study(
        study(["design=lqr", "disturbance=step_down", "evaluation.holdout_patterns=3"], store), ArtifactStore(store)
    )
    assert "held_out" not in probe.artifacts["evaluate"].summary


def test_cmaes_on_a_new_draw_each_generation(cmaes_run, monkeypatch):
    """design.cmaes.patterns=per_generation: each generation's candidates share one new draw, never the evaluation's
    pattern nor a held-out one; the result is the search's mean, scored on the evaluation's pattern like any gain."""
    from pipeline.evaluation import GENERATION_PATTERN_BASE

    s, first, store = cmaes_run
    seen = []
    real = design_module.evaluate_gain_on
    monkeypatch.setattr(design_module, "evaluate_gain_on", lambda spec, task: seen.append(task[1]) or real(spec, task))
    over = ["design=cmaes", "design.cmaes.patterns=per_generation", "evaluation.holdout_patterns=2"]
    run = run_study(study(over, store), ArtifactStore(store))
    cmaes = run.artifacts["cmaes"]
    assert not cmaes.cached and cmaes.key != first.artifacts["cmaes"].key
    pop = s.design.cmaes.population
    assert seen[0] == (0,) and seen[-1] == (0,)  # the seed and the result: on the evaluation's pattern
    by_generation = [set(seen[1 + g * pop : 1 + (g + 1) * pop]) for g in range(2)]
    assert by_generation == [{(GENERATION_PATTERN_BASE + 1,)}, {(GENERATION_PATTERN_BASE + 2,)}]  # generations 1, 2
    assert len(seen) == 2 + 2 * pop
    hist = cmaes.table
    assert list(hist["generation"]) == [0, 1, 2] and hist["h_best_so_far"].iloc[1:].isna().all()
    ev = run.artifacts["evaluate"].summary
    assert ev["h_mean"] == pytest.approx(cmaes.summary["h_best"]) and cmaes.summary["best_generation"] == 2
    assert ev["held_out"]["patterns"] == [1, 2]
    from reports.html import build_html

    page = build_html(run, [])
    assert "new draw of patterns" in page and "held-out patterns" in page
    with pytest.raises(ConfigError, match="must stay below 1000000"):
        study(["evaluation.holdout_patterns=999999"], store)


def test_cmaes_stable_only_refuses_gains_that_destabilize_the_gait_unsimulated(cmaes_run, monkeypatch):
    """design.cmaes.stable_only: a candidate under which the linearized closed loop has a Floquet multiplier of modulus
    1 or more scores as a fall (h = 0) and is never simulated; every simulated candidate is linearly stable. Off (the
    default), the key is the one artifacts were stored under before the field existed."""
    from pipeline.orchestration import stage_configs
    from pipeline.stages import closed_loop_eigenvalues

    s, first, store = cmaes_run
    simulated = []
    real = design_module.evaluate_gain
    monkeypatch.setattr(design_module, "evaluate_gain", lambda spec, k: simulated.append(np.array(k)) or real(spec, k))
    # a wide first step, so that some candidates leave the stable region
    over = ["design=cmaes", "design.cmaes.stable_only=true", "design.cmaes.sigma0=3.0", "design.cmaes.population=8"]
    s2 = study(over, store)
    run = run_study(s2, ArtifactStore(store))
    hist, lin = run.artifacts["cmaes"].table, run.artifacts["linearize"]
    assert run.artifacts["lqr"].cached  # the same LQR seed, and so the same linearization
    radius = [float(np.max(np.abs(closed_loop_eigenvalues(s2, lin, np.reshape(k, (1, -1)))))) for k in simulated]
    assert all(r < 1.0 for r in radius)
    refused = int(hist["refused"].sum())
    assert refused > 0, "the test needs a search that proposed an unstable gain"
    assert len(simulated) == 1 + int(hist["evaluations"].iloc[1:].sum())  # the seed, then the admitted candidates
    assert int(hist["evaluations"].iloc[1:].sum()) + refused == s2.design.cmaes.population * (len(hist) - 1)
    assert stage_configs(study([over[0], *over[2:]], store))["cmaes"]["cmaes"]["stable_only"] is False
    assert stage_configs(s2)["cmaes"]["cmaes"]["stable_only"] is True


class _ScoredExecutor:
    """A stand-in for the workers: the seed (every gain 1) tolerates 1.0, a gain with first entry above 1.5 tolerates
    0.7, any other 0.5; it records every gain it was asked to simulate."""

    def __init__(self):
        self.simulated = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map(self, tasks):
        out = []
        for t in tasks:
            K = np.asarray(t[0] if isinstance(t, tuple) else t)
            self.simulated.append(K.copy())
            h = 1.0 if np.allclose(K, 1.0) else 0.7 if K[0] > 1.5 else 0.5
            out.append({"h": h, "steps": 1, "seconds": 0.0})
        return out


@pytest.mark.parametrize("patterns", ["fixed", "per_generation"])
def test_cmaes_stable_only_holds_for_the_seed_and_the_result(tmp_path, monkeypatch, patterns):
    """design.cmaes.stable_only refuses the seed too (a regression seed need not be stable): it is never simulated
    and cannot be the result, though it scores best; under per-generation draws a refused search mean gives way to
    the last generation's best admissible candidate; when nothing admissible is found the run says so."""
    from types import SimpleNamespace

    ex = _ScoredExecutor()
    monkeypatch.setattr(design_module, "make_executor", lambda *a, **k: ex)
    cfg = SimpleNamespace(
        population=6,
        sigma0=0.5,
        scale=None,
        scale_floor="mean",
        max_generations=4,
        seed=1,
        tolfun=0.0,
        tolflatfitness=10,
        tolfunhist=0.0,
        patterns=patterns,
        stable_only=True,
        cost="h",
    )
    spec = SimpleNamespace(evaluation={"patterns": 1})

    def run(name, admissible):
        ex.simulated.clear()
        return design_module.run_cmaes(
            spec, np.ones((1, 2)), cfg, tmp_path / name, None, lambda m: None, admissible=admissible
        )

    r = run("a.pkl", lambda K: not np.allclose(K, 1.0))  # the seed is "unstable"
    assert not any(np.allclose(K, 1.0) for K in ex.simulated)
    assert not np.allclose(r["best"]["K"], 1.0) and r["best"]["h"] in (0.5, 0.7)
    assert r["history"][0]["refused"] == 1 and r["history"][0]["evaluations"] == 0
    if patterns == "per_generation":
        # refuse that run's result too, the search's mean (never a candidate, so the search itself runs the same)
        mean = r["best"]["K"]
        r2 = run("b.pkl", lambda K: not (np.allclose(K, 1.0) or np.allclose(K, mean)))
        last = ex.simulated[-1 - cfg.population : -1]  # the last generation's candidates, then the result's rescoring
        assert np.array_equal(ex.simulated[-1], r2["best"]["K"]) and not np.allclose(r2["best"]["K"], mean)
        assert any(np.array_equal(K, r2["best"]["K"]) for K in last)
        assert r2["best"]["K"][0] > 1.5 or all(K[0] <= 1.5 for K in last)  # the best of them (0.7 over 0.5)
    # nothing admissible at all: an error naming the option, not an unstable gain
    with pytest.raises(design_module.CMAESError, match="design.cmaes.stable_only: no gain"):
        run("c.pkl", lambda K: False)


class _TiedExecutor(_ScoredExecutor):
    """Every gain tolerates 0.5, a tie the study's cost cannot break; the graded figure rises with the first gain."""

    def map(self, tasks):
        out = []
        for t in tasks:
            K = np.asarray(t[0] if isinstance(t, tuple) else t)
            self.simulated.append(K.copy())
            out.append({"h": 0.5, "h_graded": 0.5 + 0.02 * np.tanh(K[0] - 1.0), "steps": 1, "seconds": 0.0})
        return out


def test_cmaes_graded_cost_ranks_what_the_study_cost_ties(tmp_path, monkeypatch):
    """design.cmaes.cost=graded_h: CMA-ES is told 1/h_graded, so among candidates of equal h it climbs towards those
    whose falling bouts got further; the history and the result still report h. The default, the study's 1/h, sees
    only the tie."""
    from types import SimpleNamespace

    from pipeline.orchestration import stage_configs

    ex = _TiedExecutor()
    monkeypatch.setattr(design_module, "make_executor", lambda *a, **k: ex)
    spec = SimpleNamespace(evaluation={"patterns": 1})

    def run(name, cost):
        cfg = SimpleNamespace(
            population=8,
            sigma0=0.5,
            scale=None,
            scale_floor="mean",
            max_generations=8,
            seed=1,
            tolfun=0.0,
            tolflatfitness=20,
            tolfunhist=0.0,
            patterns="fixed",
            stable_only=False,
            cost=cost,
        )
        return design_module.run_cmaes(spec, np.ones((1, 2)), cfg, tmp_path / name, None, lambda m: None)

    graded, plain = run("g.pkl", "graded_h"), run("h.pkl", "h")
    assert all(g["h_best"] == 0.5 for g in graded["history"]) and graded["best"]["h"] == 0.5
    assert all(g["f_best"] == 2.0 for g in plain["history"])  # 1/h: every candidate the same
    assert graded["history"][0]["f_best"] == 2.0  # the seed: its graded figure is its h (tanh(0) = 0)
    assert graded["history"][-1]["f_best"] < 2.0  # a later generation's best: above the tie, by its graded figure
    assert graded["best"]["K"][0] > 1.3  # the search climbed the graded figure (the seed's first gain is 1)
    with pytest.raises(ValueError, match="design.cmaes.cost must be 'h' or 'graded_h'"):
        design_module.scored({"h": 0.5}, "steps")
    over = ["design=cmaes", "design.cmaes.cost=graded_h"]
    assert stage_configs(study(over, tmp_path))["cmaes"]["cmaes"]["cost"] == "graded_h"
    assert stage_configs(study(over[:1], tmp_path))["cmaes"]["cmaes"]["cost"] == "h"
    with pytest.raises(ConfigError, match="design.cmaes.cost"):
        study(["design=cmaes", "design.cmaes.cost=steps"], tmp_path)


def test_cmaes_graded_cost_end_to_end(cmaes_run):
    """design.cmaes.cost=graded_h through the pipeline: a cmaes artifact of its own from the same LQR seed, whose
    costs are 1/h_graded of gains whose reported h is the evaluation's own."""
    s, first, store = cmaes_run
    run = run_study(study(["design=cmaes", "design.cmaes.cost=graded_h"], store), ArtifactStore(store))
    arts = run.artifacts
    assert arts["lqr"].cached and not arts["cmaes"].cached and arts["cmaes"].key != first.artifacts["cmaes"].key
    hist = arts["cmaes"].table
    assert np.all(1.0 / hist["f_best"] >= hist["h_best"] - 1e-12)  # graded >= h, candidate by candidate
    assert arts["evaluate"].summary["h_mean"] == pytest.approx(arts["cmaes"].summary["h_best"])
    from reports.html import build_html

    assert "design.cmaes.cost=graded_h" in build_html(run, []) and "graded_h" not in build_html(first, [])


def test_engine_build_time_is_counted_whichever_step_map_is_built_first(tmp_path, monkeypatch):
    """A stage's wall time leaves out building the engine (ctx.build_seconds): with the bouts' own engine settings,
    building the bouts' step map first and then the study's must count both builds, not only the last."""
    import time as time_module

    from pipeline import orchestration

    monkeypatch.setattr(orchestration, "make_step_map", lambda *a, **k: time_module.sleep(0.2) or object())
    ctx = orchestration.StageContext(study(["+evaluation.engine_settings.compiled.tolerance=1e-8"], tmp_path), None)
    ctx.eval_step_map
    ctx.step_map
    assert ctx.build_seconds >= 0.4


def test_killed_cmaes_run_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    s = study(["design=cmaes", "design.cmaes.max_generations=3"], tmp_path / "a")
    full = run_study(s, ArtifactStore(tmp_path / "a")).artifacts["cmaes"].table

    s2 = study(["design=cmaes", "design.cmaes.max_generations=3"], tmp_path / "b")
    real = design_module.atomic_write_bytes
    writes = []

    def killed_after_first_generation(path, data):
        real(path, data)
        writes.append(path)
        if len(writes) == 1:
            raise KeyboardInterrupt("killed")

    monkeypatch.setattr(design_module, "atomic_write_bytes", killed_after_first_generation)
    with pytest.raises(KeyboardInterrupt):
        run_study(s2, ArtifactStore(tmp_path / "b"))
    assert not list((tmp_path / "b" / "cmaes").glob("*.parquet"))  # no half-made artifact
    ckpts = list((tmp_path / "b" / "cmaes").glob("*.ckpt.pkl"))
    assert len(ckpts) == 1
    evaluations = []
    real_eval = design_module.evaluate_gain
    monkeypatch.setattr(design_module, "evaluate_gain", lambda spec, k: evaluations.append(1) or real_eval(spec, k))
    resumed = run_study(s2, ArtifactStore(tmp_path / "b")).artifacts["cmaes"].table
    # Generation 0 (the seed) and 1 were not evaluated again; the history equals an unbroken run.
    assert len(full) >= 3
    assert len(evaluations) == (len(full) - 2) * s2.design.cmaes.population
    np.testing.assert_array_equal(resumed["f_best"].to_numpy(), full["f_best"].to_numpy())
    np.testing.assert_array_equal(resumed["sigma"].to_numpy(), full["sigma"].to_numpy())
    np.testing.assert_array_equal(resumed["spread_max"].to_numpy(), full["spread_max"].to_numpy())
    # The per-gain spread is each gain's standard deviation in the search distribution, sigma sqrt(diag C), not sigma.
    with open(next((tmp_path / "a" / "cmaes").glob("*.ckpt.pkl")), "rb") as fh:
        es = pickle.loads(unseal(fh.read()))["es"]
    stds = es.sigma * np.sqrt(np.diag(es.C))
    assert full["spread_max"].iloc[-1] == pytest.approx(stds.max(), rel=1e-9)
    assert full["spread_min"].iloc[-1] == pytest.approx(stds.min(), rel=1e-9)
    assert full["spread_min"].iloc[0] == full["spread_max"].iloc[0] == full["sigma"].iloc[0]  # the seed: sigma0
    # in process (one worker) the evaluations' own time is measured, once, within each generation's wall time (a
    # share of it, 0.83-0.88 here on generations of 8 ms, would be a timing test on a busy machine)
    assert ((full["evaluation_s"] > 0) & (full["evaluation_s"] <= full["wall_time_s"])).all()


class _Parser(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.stack = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag not in ("meta", "br", "img", "link", "input", "hr", "col"):
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.tags.append(tag)

    def handle_endtag(self, tag):
        if self.stack and self.stack[-1] == tag:
            self.stack.pop()


def test_report_is_self_contained_and_complete(cmaes_run, tmp_path):
    s, run, _ = cmaes_run
    path = write_report(run, tmp_path / "report.html", overrides=["design=cmaes"])
    text = path.read_text()
    p = _Parser()
    p.feed(text)
    assert p.stack == [], f"unclosed tags: {p.stack}"
    assert p.tags.count("svg") == 2  # CMA-ES convergence and the tolerance search
    assert p.tags.count("table") >= 10
    for section in ("Limit cycle", "Floquet", "Gains", "CMA-ES", "Tolerance per controller", "Provenance"):
        assert section in text
    for art in run.artifacts.values():
        assert art.key in text  # every artifact key is shown beside its numbers
    import re

    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)  # nothing fetched over the network
    assert "<script src" not in text and "<link" not in text


def test_cli_runs_in_a_subprocess_and_reruns_from_cache(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [
        sys.executable,
        "-m",
        "pipeline",
        *TINY,
        "design=lqr",
        f"store={tmp_path / 'store'}",
        f"hydra.run.dir={tmp_path / 'run'}",
    ]
    out = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert f"report: {tmp_path / 'run' / 'report.html'}" in out.stdout
    assert (tmp_path / "run" / "report.html").is_file()
    again = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "computed artifact" not in again.stderr + again.stdout
    assert (again.stderr + again.stdout).count("cached artifact") == 4


def _loky_workers(proc, n: int, timeout: float) -> list:
    """The ``n`` loky worker processes ``proc`` starts (waits up to ``timeout`` s for them; fewer if it exits first)."""
    import time

    import psutil

    main, workers, deadline = psutil.Process(proc.pid), [], time.time() + timeout
    while len(workers) < n and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
        workers = [c for c in main.children(recursive=True) if "LokyProcess" in " ".join(c.cmdline())]
    return workers


@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT", "SIGKILL"])
def test_a_killed_run_takes_its_worker_processes_with_it(tmp_path, how):
    """SIGTERM (a scheduler's kill) ends a run like Ctrl-C (SIGINT): the CMA-ES worker pool shuts down with it, and
    Ctrl-C says how to resume. SIGKILL (the out-of-memory killer, kill -9) runs no clean-up: the workers see their
    parent gone and exit (``exit_with_parent``) instead of waiting for work forever."""
    import signal
    import time

    import psutil

    sig = getattr(signal, how)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [
        sys.executable,
        "-m",
        "pipeline",
        *TINY,
        "design=cmaes",
        "executor.workers=2",
        "design.cmaes.population=4",
        "design.cmaes.max_generations=100000",
        "design.cmaes.tolflatfitness=100000",
        "design.cmaes.tolfunhist=0",
        f"store={tmp_path / 'store'}",
        f"hydra.run.dir={tmp_path / 'run'}",
    ]
    # SIGINT at its default (a shell's background job would start with it ignored); stderr to a file, not a pipe a
    # long log could fill
    with open(tmp_path / "stderr", "w") as err:
        proc = subprocess.Popen(
            cmd,
            cwd=tmp_path,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=err,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
    try:
        workers = _loky_workers(proc, 2, timeout=300)
        assert len(workers) == 2, "the run did not start its two CMA-ES workers"
        time.sleep(2.0)  # within a generation
        proc.send_signal(sig)
        assert proc.wait(timeout=120) == {"SIGTERM": 128 + sig, "SIGINT": 130, "SIGKILL": -sig}[how]
        stderr = (tmp_path / "stderr").read_text()
        if how == "SIGINT":
            assert "interrupted: the stages finished so far are in the store" in stderr
            assert "Traceback" not in stderr
        gone, alive = psutil.wait_procs(workers, timeout=30)
        assert not alive, f"workers outlived the run: {[p.pid for p in alive]}"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_generation_interrupted_while_it_waits_on_its_workers_exits_at_once(tmp_path):
    """SIGTERM's SystemExit (or Ctrl-C) while a generation waits on its workers, with work still queued: the process
    exits within seconds and its workers with it. With Executor.map the queued futures were cancelled, loky's
    shutdown(kill_workers=True) died setting an exception on one (InvalidStateError) before killing the workers, and
    the exiting process could hang joining them (5 of 5 runs of a version of this script that signalled itself after
    2.5 s); before the fix this test fails on that error, or on the timeout when the process hangs."""
    import signal
    import textwrap
    import time

    import psutil

    script = tmp_path / "interrupted.py"
    script.write_text(
        textwrap.dedent("""
        import signal, time
        from pipeline.executors import LocalExecutor

        def slow(spec, candidate):
            time.sleep(1.0)
            return {"h": float(candidate)}

        def terminated(signum, frame):
            raise SystemExit(128 + signum)

        if __name__ == "__main__":
            signal.signal(signal.SIGTERM, terminated)
            with LocalExecutor(None, workers=2, fn=slow) as executor:
                executor.map(list(range(30)))  # 15 s of work on two workers
    """)
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with open(tmp_path / "stderr", "w") as err:
        proc = subprocess.Popen(
            [sys.executable, str(script)], cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=err
        )
    try:
        workers = _loky_workers(proc, 2, timeout=60)
        assert len(workers) == 2, "the script did not start its two workers"
        time.sleep(1.5)  # a generation under way, most of its work queued
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 143  # before the fix: still joining its workers here
        assert "InvalidStateError" not in (tmp_path / "stderr").read_text()
        gone, alive = psutil.wait_procs(workers, timeout=10)
        assert not alive, f"workers outlived the process: {[p.pid for p in alive]}"
    finally:
        if proc.poll() is None:
            proc.kill()


_DIES_WHILE_ITS_WORKER_STARTS = """
import os, sys, time
import psutil
from joblib.externals.loky import ProcessPoolExecutor

def slow_start():  # the pool's initializer, reached only after the parent has gone
    time.sleep(2.0)
    from pipeline.executors import exit_with_parent
    exit_with_parent(0.1)

pool = ProcessPoolExecutor(max_workers=1, initializer=slow_start)
pool.submit(int, 0)
me, workers = psutil.Process(), []
while not workers:
    time.sleep(0.05)
    workers = [c for c in me.children() if "LokyProcess" in " ".join(c.cmdline())]
print(workers[0].pid, flush=True)
os._exit(0)  # the parent gone at once, as under SIGKILL: no clean-up
"""


def test_a_worker_whose_parent_dies_while_it_starts_exits_too(tmp_path):
    """A parent killed while its pool's worker is still starting up (before the initializer that starts the watch
    runs): the worker, left to another parent by then, still sees its own parent gone. It used to watch
    ``os.getppid()`` as it found it then, its new parent, and waited for work forever (seen in the SIGKILL test on a
    loaded machine)."""
    import psutil

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # to files, not pipes: the worker inherits them, and a pipe would stay open as long as the worker lives
    with open(tmp_path / "stdout", "w") as out, open(tmp_path / "stderr", "w") as err:
        rc = subprocess.run(
            [sys.executable, "-c", _DIES_WHILE_ITS_WORKER_STARTS], env=env, stdout=out, stderr=err, timeout=120
        ).returncode
    assert rc == 0, (tmp_path / "stderr").read_text()
    worker = psutil.Process(int((tmp_path / "stdout").read_text().split()[0]))
    try:
        worker.wait(timeout=30)
    except psutil.TimeoutExpired:
        pytest.fail(f"worker {worker.pid} outlived its parent by 30 s")
    finally:
        if worker.is_running():
            worker.kill()


def test_an_interrupted_shutdown_keeps_lokys_manager_thread_quiet():
    """On Ctrl-C, loky's manager thread can race the pool's kill and end on a KeyError (seen once in CI, as
    a traceback after the resume message). During an interrupted close its exception goes to the debug log;
    another thread's still reaches the hook, and the hook in place before is restored."""
    import threading

    from pipeline.executors import LocalExecutor, _quiet_loky_manager

    seen = []
    quiet = _quiet_loky_manager(lambda args: seen.append(args.thread.name))
    for name in ("ExecutorManagerThread", "another"):
        hook = threading.excepthook
        threading.excepthook = quiet
        try:
            t = threading.Thread(target=lambda: {}[77], name=name)
            t.start()
            t.join()
        finally:
            threading.excepthook = hook
    assert seen == ["another"]

    class RacingPool:  # its shutdown ends a thread named as loky's manager on a KeyError, as the race does
        def shutdown(self, wait, kill_workers):
            t = threading.Thread(target=lambda: {}[77], name="ExecutorManagerThread")
            t.start()
            t.join()

    before, reached = threading.excepthook, []
    threading.excepthook = lambda args: reached.append(args.exc_type)
    try:
        recording = threading.excepthook
        for interrupt, expected in ((KeyboardInterrupt, []), (SystemExit, []), (None, [KeyError])):
            reached.clear()
            executor = LocalExecutor(None, workers=2)
            executor._pool = RacingPool()
            if interrupt is None:
                with executor:
                    pass  # a normal close: loky's thread's errors still show
            else:
                with pytest.raises(interrupt), executor:
                    raise interrupt
            assert reached == expected, interrupt
            assert executor._pool is None and threading.excepthook is recording
    finally:
        threading.excepthook = before


def test_cli_bad_config_fails_before_simulating(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for bad, says in [
        ("robot=compas_gait", "Did you mean 'compass_gait'"),
        ("evaluation.n_stepz=5", "Did you mean 'evaluation.n_steps'"),
        ("robot.params.slope=2.0", "'robot.params.slope' must be a number in [-0.5, 0.5] rad, got 2.0"),
    ]:
        out = subprocess.run(
            [sys.executable, "-m", "pipeline", bad, f"store={tmp_path}", f"hydra.run.dir={tmp_path / 'run'}"],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode == 2, (bad, out.stdout, out.stderr[-2000:])
        assert says in out.stderr
        assert not (tmp_path / "limit_cycle").exists()  # nothing was simulated


def test_dvc_repro_runs_then_does_nothing(tmp_path):
    dvc = shutil.which("dvc") or os.path.join(os.path.dirname(sys.executable), "dvc")
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    work = tmp_path / "repo"
    for f in files:
        (work / f).parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / f).is_file():
            shutil.copy2(ROOT / f, work / f)
    subprocess.run(["git", "init", "-q"], cwd=work, check=True)
    # dvc.yaml's commands call `python`: this interpreter.
    env = {**os.environ, "PYTHONPATH": str(work), "PATH": f"{os.path.dirname(sys.executable)}:{os.environ['PATH']}"}
    first = subprocess.run([dvc, "repro", "smoke"], cwd=work, env=env, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    assert (work / "results" / "smoke" / "report.html").is_file()
    second = subprocess.run([dvc, "repro", "smoke"], cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0
    assert "didn't change, skipping" in second.stdout and "Running stage" not in second.stdout


def test_cmaes_gain_scale_floors():
    """mean: one floor, 0.1 mean |K| over the searched gains (the scale every stored run used); row_column: each
    gain's floor from its row's and its column's mean, so gains of small units get small floors."""
    from pipeline.design import gain_floor

    K = np.array([[0.2, 0.1, 0.0], [20.0, 10.0, 30.0]])
    where = np.array([[True, True, False], [True, True, True]]).ravel()
    assert gain_floor(K, where, "mean") == pytest.approx(0.1 * np.mean([0.2, 0.1, 20.0, 10.0, 30.0]))
    f = gain_floor(K, where, "row_column")
    row, col = np.array([0.15, 20.0]), np.array([10.1, 5.05, 30.0])
    assert f == pytest.approx(0.1 * np.sqrt(np.outer(row, col)).ravel()[where])
    assert f[0] < 0.2 * gain_floor(K, where, "mean") and f[0] < f[2]  # the small row's gains: a floor of their size
    assert np.all(gain_floor(np.zeros((1, 2)), np.ones(2, bool), "row_column") == 1e-4)


def test_a_search_without_a_fall_up_to_the_cap_is_a_lower_bound_and_says_so(tmp_path, caplog):
    """evaluation.max_magnitude at the search's first magnitude, which the compass gait survives: every search
    stops at the cap without a fall. The evaluate summary flags each (own and held-out patterns), a warning names
    the cap and how many, and the report calls the figure a lower bound."""
    s = study(["design=lqr", "evaluation.max_magnitude=0.002", "evaluation.holdout_patterns=2"], tmp_path)
    with caplog.at_level("WARNING", logger="pipeline"):
        run = run_study(s, ArtifactStore(tmp_path))
    ev = run.artifacts["evaluate"].summary
    assert ev["capped"] == [True] and ev["held_out"]["capped"] == [True, True]
    assert ev["h_per_pattern"] == [0.002] and ev["held_out"]["h_per_pattern"] == [0.002, 0.002]
    # the figure of a search that met no fall is the largest magnitude the growth reaches, to the bit (the sweep index
    # marks a CMA-ES seed so from its history alone)
    from pipeline.evaluation import largest_magnitude_tried
    from pipeline.registry import DISTURBANCES

    assert largest_magnitude_tried(s.evaluation, DISTURBANCES[s.disturbance.name]) == ev["h_per_pattern"][0]
    assert (
        "no fall at any magnitude tried up to evaluation.max_magnitude = 0.002 m on the evaluation's patterns: "
        "1 of 1; held-out patterns: 2 of 2"
    ) in caplog.text
    assert run.artifacts["evaluate"].table["survived"].all()  # capped: no bout fell
    page = write_report(run, tmp_path / "report.html").read_text()
    assert (
        "<b>Lower bounds, not tolerances:</b> the search met no fall at any magnitude it tried up to "
        "evaluation.max_magnitude (0.002 m) on the evaluation's patterns: 1 of 1; held-out patterns: 2 of 2"
    ) in page
