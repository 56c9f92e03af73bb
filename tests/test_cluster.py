"""Beyond one machine: Dask executor parity, worker deaths, and a submitit sweep sharing artifacts."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pytest

from conftest import ROOT, compose
from pipeline.design import EvaluationSpec, evaluate_gain
from pipeline.executors import DaskExecutor, LocalExecutor
from pipeline.schema import validate
from pipeline.orchestration import run_study
from pipeline.store import ArtifactStore


@pytest.fixture(scope="module")
def spec_and_gains(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    s = validate(compose(["design=lqr", "evaluation=quick", "evaluation.n_steps=8", f"store={store}"]))
    run = run_study(s, ArtifactStore(store))
    lc = run.artifacts["limit_cycle"]
    K = run.artifacts["lqr"].table["value"].to_numpy()
    spec = EvaluationSpec(
        robot=s.robot.name,
        robot_params=dict(s.robot.params),
        engine=s.engine.name,
        engine_settings=dict(s.engine.settings),
        disturbance=s.disturbance.name,
        evaluation=asdict(s.evaluation),
        x_star=tuple(lc.table["x_star"]),
        u_star=(0.0,),
        input_index=(0,),
        limits=tuple(s.controller.limits),
    )
    rng = np.random.default_rng(0)
    return spec, [K * (1 + 0.3 * rng.standard_normal(K.shape)) for _ in range(4)]


def _results(evaluations):
    """The evaluations less their timing (each records the seconds it took where it ran)."""
    assert all(e["seconds"] > 0 for e in evaluations)
    return [{k: v for k, v in e.items() if k != "seconds"} for e in evaluations]


def test_dask_local_cluster_matches_the_local_executor(spec_and_gains):
    spec, gains = spec_and_gains
    with LocalExecutor(spec, workers=1, fn=evaluate_gain) as local:
        expected = local.map(gains)
    with DaskExecutor(spec, n_workers=2, fn=evaluate_gain) as dask:
        got = dask.map(gains)
    assert _results(got) == _results(expected)


@pytest.mark.parametrize(
    "make",
    [
        lambda spec, fn: LocalExecutor(spec, workers=2, fn=fn),
        lambda spec, fn: DaskExecutor(spec, n_workers=2, fn=fn),
    ],
    ids=["local", "dask"],
)
def test_a_dead_worker_costs_a_rerun_not_the_generation(spec_and_gains, tmp_path, monkeypatch, make):
    from cluster_helpers import die_once_then_evaluate

    spec, gains = spec_and_gains
    monkeypatch.setenv("LEGSIM_TEST_DIE_ONCE", str(tmp_path / "died"))
    with LocalExecutor(spec, workers=1, fn=evaluate_gain) as local:
        expected = local.map(gains)
    with make(spec, die_once_then_evaluate) as executor:
        got = executor.map(gains)
    assert (tmp_path / "died").exists() and _results(got) == _results(expected)


def test_submitit_sweep_shares_one_upstream_artifact(tmp_path):
    """Two jobs through the submitit launcher (the SLURM code path, run locally) need the same
    limit cycle, linearization and LQR gain: one job computes each, the other waits and reads it."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [
        sys.executable,
        "-m",
        "pipeline",
        "-m",
        "hydra/launcher=local_cluster",
        "+experiment=smoke",
        "design.cmaes.seed=1,2",
        f"store={tmp_path / 'store'}",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
    ]
    out = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    logs = "".join(p.read_text() for p in (tmp_path / "sweep").glob("*/legsim.log"))
    for stage in ("limit_cycle", "linearize", "lqr"):
        assert len(list((tmp_path / "store" / stage).glob("*.parquet"))) == 1
        assert logs.count(f"{stage}: computed artifact") == 1, logs
        assert logs.count(f"{stage}: cached artifact") == 1, logs
    assert len(list((tmp_path / "store" / "cmaes").glob("*.parquet"))) == 2  # different seeds


def test_dask_workers_restarted_between_generations_lose_nothing(spec_and_gains):
    """Every worker dies between two generations (as a nanny restarts one out of memory): the evaluation spec is a
    task result the scheduler can compute again, not scattered data that dies with the workers holding it."""
    spec, gains = spec_and_gains
    with LocalExecutor(spec, workers=1, fn=evaluate_gain) as local:
        expected = local.map(gains)
    with DaskExecutor(spec, n_workers=2, fn=evaluate_gain) as dask:
        first = dask.map(gains[:2])
        dask.client.restart_workers(list(dask.client.scheduler_info()["workers"]))
        second = dask.map(gains[2:])
    assert _results(first + second) == _results(expected)
