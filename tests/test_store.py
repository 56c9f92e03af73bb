"""The artifact store: stable, sensitive keys; atomic writes; metadata; locking."""
from __future__ import annotations

import os

import pandas as pd
import pytest

from conftest import compose
from pipeline.schema import validate
from pipeline.orchestration import CORE_STAGES, stage_configs
from pipeline.store import ArtifactStore, atomic_write_bytes, stage_key


def _keys(overrides):
    study = validate(compose(overrides))
    cfg = stage_configs(study)
    keys, up = {}, {}
    for name in ("limit_cycle", "linearize", "lqr", "cmaes", "evaluate"):
        keys[name] = stage_key(name, cfg[name], dict(up), CORE_STAGES[name].version)
        up = {"up": keys[name]}
    return keys


def test_key_is_stable_and_ignores_unrelated_fields():
    a = _keys([])
    assert a == _keys([])
    assert a == _keys(["report_name=other.html", "store=/elsewhere"])  # not inputs of any stage
    assert a == _keys(["design.lqr.Q=[1.0,1.0,1.0,1.0]"])  # the same weights written out


def test_a_disturbances_own_first_magnitude_keys_as_the_magnitude_its_search_starts_at():
    """evaluation.initial_magnitude_by_disturbance enters a key as the first magnitude of this study's search (the
    default study's disturbance is ground_height): naming another disturbance leaves the key as it was."""
    assert _keys(["+evaluation.initial_magnitude_by_disturbance.ground_height=0.008"]) == \
        _keys(["evaluation.initial_magnitude=0.008"]) != _keys([])
    assert _keys(["+evaluation.initial_magnitude_by_disturbance.lateral_impulse=0.5"]) == _keys([])


def test_key_changes_from_the_changed_stage_on():
    base = _keys([])
    lqr = _keys(["design.lqr.R=2.0"])
    assert lqr["limit_cycle"] == base["limit_cycle"] and lqr["linearize"] == base["linearize"]
    assert lqr["lqr"] != base["lqr"] and lqr["cmaes"] != base["cmaes"] and lqr["evaluate"] != base["evaluate"]
    robot = _keys(["robot.params.slope=0.05"])
    assert all(robot[k] != base[k] for k in base)
    ev = _keys(["evaluation.n_steps=50"])
    assert ev["lqr"] == base["lqr"] and ev["cmaes"] != base["cmaes"] and ev["evaluate"] != base["evaluate"]


def test_write_read_roundtrip_with_metadata(tmp_path):
    store = ArtifactStore(tmp_path)
    table = pd.DataFrame({"a": [1.0, 2.0], "b": ["x", "y"]})
    path = store.write("stage", "k1", table, {"residual": 1e-12}, {"cfg": {"x": 1}}, {"up": "k0"})
    art = store.read("stage", "k1")
    pd.testing.assert_frame_equal(art.table, table)
    assert art.summary == {"residual": 1e-12} and art.config == {"cfg": {"x": 1}} and art.upstream == {"up": "k0"}
    assert "drake" in art.versions and "numpy" in art.versions
    # and the machine: its processor and the SIMD code NumPy dispatches to (which, before design.cmaes.tie_order,
    # decided how CMA-ES ranked ties)
    assert art.versions["cpu"] and art.versions["numpy_simd"]
    assert path == tmp_path / "stage" / "k1.parquet"


def test_atomic_write_never_leaves_a_partial_file(tmp_path, monkeypatch):
    target = tmp_path / "a" / "file.bin"
    atomic_write_bytes(target, b"old")

    def broken_fsync(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", broken_fsync)
    with pytest.raises(OSError):
        atomic_write_bytes(target, b"new content")
    assert target.read_bytes() == b"old"
    assert [p.name for p in target.parent.iterdir()] == ["file.bin"]  # no temp file left


def test_get_or_compute_computes_once(tmp_path):
    store = ArtifactStore(tmp_path)
    calls = []

    def compute():
        calls.append(1)
        return pd.DataFrame({"x": [1]}), {"n": 1}

    a = store.get_or_compute("s", "k", {}, {}, compute)
    b = store.get_or_compute("s", "k", {}, {}, compute)
    assert len(calls) == 1 and not a.cached and b.cached


def test_read_rejects_a_file_under_the_wrong_key(tmp_path):
    store = ArtifactStore(tmp_path)
    store.write("s", "k1", pd.DataFrame({"x": [1]}), {}, {}, {})
    for suffix in (".parquet", ".parquet.sha256"):  # the file and its checksum, both under the other key
        os.replace(store.path("s", "k1", suffix), store.path("s", "k2", suffix))
    with pytest.raises(ValueError, match="holds s/k1, not s/k2"):
        store.read("s", "k2")
