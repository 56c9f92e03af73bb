"""The artifact store: stable, sensitive keys (config and code); atomic, checksummed writes; metadata; locking;
corrupt files quarantined and recomputed."""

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
    assert (
        _keys(["+evaluation.initial_magnitude_by_disturbance.ground_height=0.008"])
        == _keys(["evaluation.initial_magnitude=0.008"])
        != _keys([])
    )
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
    # and the machine (its processor and the SIMD code NumPy dispatches to) and the code's commit
    assert art.versions["cpu"] and art.versions["numpy_simd"] and art.versions["commit"]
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


def _stored(tmp_path):
    store = ArtifactStore(tmp_path)
    table = pd.DataFrame({"x": [0.1, 0.2, 0.3], "name": ["a", "b", "c"]})
    store.write("s", "k", table, {"h": 0.25}, {"c": 1}, {})
    return store, table


def _recomputed(store):
    """get_or_compute of the stored artifact with a compute that records being called."""
    calls = []

    def compute():
        calls.append(1)
        return pd.DataFrame({"x": [0.1, 0.2, 0.3], "name": ["a", "b", "c"]}), {"h": 0.25}

    art = store.get_or_compute("s", "k", {"c": 1}, {}, compute)
    return art, calls


@pytest.mark.parametrize("damage", ["flip", "truncate", "zero", "garbage", "no_checksum", "other_stage"])
def test_a_damaged_artifact_is_quarantined_and_recomputed(tmp_path, damage):
    """Every kind of damage is caught (checksum, parse, key), the file moved aside and the stage computed again: the
    recomputed artifact equals the original."""
    store, table = _stored(tmp_path)
    path = store.path("s", "k")
    data = bytearray(path.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0x01
        path.write_bytes(bytes(data))
    elif damage == "truncate":
        path.write_bytes(bytes(data[: len(data) // 3]))
    elif damage == "zero":
        path.write_bytes(bytes(len(data)))
    elif damage == "garbage":
        path.write_bytes(b"not a parquet file")
    elif damage == "no_checksum":
        store.path("s", "k", ".parquet.sha256").unlink()
    else:  # another stage's whole artifact, checksum and all, put under this key
        store.write("t", "k", table, {"h": 9.0}, {}, {})
        for suffix in (".parquet", ".parquet.sha256"):
            os.replace(store.path("t", "k", suffix), store.path("s", "k", suffix))
    art, calls = _recomputed(store)
    assert calls == [1] and not art.cached
    pd.testing.assert_frame_equal(art.table, table)
    assert art.summary["h"] == 0.25
    assert len(list((tmp_path / "quarantine").iterdir())) >= 1
    again, calls = _recomputed(store)
    assert calls == [] and again.cached  # the recomputed one is whole


def test_every_single_byte_flip_of_an_artifact_is_caught(tmp_path):
    """A sample of single-byte flips across the whole file, each one caught on read."""
    from pipeline.store import CorruptArtifact

    store, _ = _stored(tmp_path)
    path = store.path("s", "k")
    good = path.read_bytes()
    for i in range(0, len(good), max(1, len(good) // 97)):
        bad = bytearray(good)
        bad[i] ^= 0xFF
        path.write_bytes(bytes(bad))
        with pytest.raises(CorruptArtifact):
            store.read("s", "k")
    path.write_bytes(good)
    assert store.read("s", "k").summary["h"] == 0.25


def test_a_sealed_checkpoint_rejects_any_change():
    from pipeline.store import CorruptArtifact, seal, unseal

    blob = seal(b"the search's state")
    assert unseal(blob) == b"the search's state"
    for i in range(len(blob)):
        bad = bytearray(blob)
        bad[i] ^= 0x20
        with pytest.raises(CorruptArtifact):
            unseal(bytes(bad))
    with pytest.raises(CorruptArtifact):
        unseal(blob[:-1])


def test_files_are_written_with_the_umask_mode(tmp_path):
    old = os.umask(0o022)
    try:
        store, _ = _stored(tmp_path)
    finally:
        os.umask(old)
    assert store.path("s", "k").stat().st_mode & 0o777 == 0o644
    assert store.path("s", "k", ".parquet.sha256").stat().st_mode & 0o777 == 0o644


def test_the_code_digest_follows_code_not_comments(tmp_path, monkeypatch):
    """A stage's key hashes the code it runs: a comment, a docstring or layout leave it, a changed line does not."""
    from pipeline.store import code_digest

    pkg = tmp_path / "somepkg"
    pkg.mkdir()
    mod = pkg / "__init__.py"
    monkeypatch.syspath_prepend(str(tmp_path))

    def digest(text):
        mod.write_text(text)
        os.utime(mod, ns=(mod.stat().st_mtime_ns + 10**9,) * 2)  # the cache reads files by mtime
        return code_digest(["somepkg"])

    base = digest('"""A module."""\ndef f(x):\n    return 2 * x\n')
    assert digest('"""Another docstring."""\n# a comment\ndef f(x):\n\n    return 2 * x  # why\n') == base
    assert digest('"""A module."""\ndef f(x):\n    return 3 * x\n') != base


def test_the_keys_follow_the_physics_not_the_docs():
    """Editing the README or a study page leaves every key; the core stages' keys hash the robot's own code."""
    from pipeline.orchestration import CORE_STAGES, model_packages

    study = validate(compose([]))
    assert "plants.compass_gait" in model_packages(study) and CORE_STAGES["limit_cycle"].model
    assert not any(m.startswith(("docs", "README")) for d in CORE_STAGES.values() for m in d.code)


def test_an_unreadable_checkpoint_is_set_aside_and_the_search_starts_again(tmp_path):
    import pickle

    from pipeline.design import _read_checkpoint
    from pipeline.store import seal

    good = tmp_path / "good.ckpt.pkl"
    good.write_bytes(seal(pickle.dumps({"es": None})))
    assert _read_checkpoint(str(good)) == {"es": None}
    for name, blob in (("truncated", seal(pickle.dumps({"es": None}))[:-3]), ("old", pickle.dumps({"es": None}))):
        path = tmp_path / f"{name}.ckpt.pkl"
        path.write_bytes(blob)
        assert _read_checkpoint(str(path)) is None
        assert not path.exists() and (tmp_path / f"{name}.ckpt.pkl.corrupt").exists()
    assert _read_checkpoint(str(tmp_path / "none.ckpt.pkl")) is None
