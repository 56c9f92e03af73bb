"""The artifact store: Parquet files keyed by a hash of exactly a stage's inputs, written atomically.

A key hashes the stage name, its resolved config slice, its upstream keys and the
stage's code/schema version. Files are written to a temporary name in the same folder and
renamed into place, so a reader never sees a half-written artifact; a per-key file lock
keeps two processes (a sweep's jobs) from computing the same artifact twice.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from filelock import FileLock

META_KEY = b"legsim"
_PACKAGES = ("drake", "numpy", "scipy", "cma", "pandas", "pyarrow", "hydra-core", "numba")


def _canonical(obj: Any) -> Any:
    """JSON-ready form with sorted keys; floats kept exact (repr) so keys are stable."""
    if isinstance(obj, Mapping):
        return {str(k): _canonical(obj[k]) for k in sorted(obj)}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _canonical(obj.tolist())
    if isinstance(obj, float):
        return float(repr(obj))
    return obj


def stage_key(stage: str, config: Mapping[str, Any], upstream: Mapping[str, str], version: int) -> str:
    """The artifact key: a hash of exactly the stage's inputs (16 hex digits)."""
    payload = json.dumps(
        {"stage": stage, "config": _canonical(config), "upstream": _canonical(upstream), "version": version},
        sort_keys=True, separators=(",", ":"),
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def package_versions() -> dict[str, str]:
    """The packages' versions, and the machine's processor with the SIMD code NumPy dispatches to on it: where two
    machines differ in these, the same command may round (and, before design.cmaes.tie_order, sort ties) otherwise."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    out["cpu"] = _cpu_name()
    try:  # NumPy's own record of what it found (np.show_runtime prints it)
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

        out["numpy_simd"] = " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f)) or "baseline"
    except ImportError:
        pass
    return out


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return f"{platform.machine()}, {line.split(':', 1)[1].strip()}"
    except OSError:
        pass
    return platform.machine() or platform.processor() or "unknown"


@dataclass
class Artifact:
    """A stored stage result: its table, its summary numbers and where it came from."""

    stage: str
    key: str
    table: pd.DataFrame
    summary: dict[str, Any]
    config: dict[str, Any]
    upstream: dict[str, str]
    versions: dict[str, str]
    path: Path
    cached: bool = False  # True when read from the store rather than computed by this run
    wall_time: float = float("nan")  # s, when computed (stored in the summary too)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class ArtifactStore:
    """Artifacts under ``root/<stage>/<key>.parquet``."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)

    def path(self, stage: str, key: str, suffix: str = ".parquet") -> Path:
        return self.root / stage / f"{key}{suffix}"

    def exists(self, stage: str, key: str) -> bool:
        return self.path(stage, key).is_file()

    def write(self, stage: str, key: str, table: pd.DataFrame, summary: Mapping[str, Any],
              config: Mapping[str, Any], upstream: Mapping[str, str]) -> Path:
        meta = {"stage": stage, "key": key, "summary": _canonical(summary), "config": _canonical(config),
                "upstream": dict(upstream), "versions": package_versions()}
        arrow = pa.Table.from_pandas(table, preserve_index=False)
        arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), META_KEY: json.dumps(meta).encode()})
        sink = pa.BufferOutputStream()
        pq.write_table(arrow, sink)
        path = self.path(stage, key)
        atomic_write_bytes(path, sink.getvalue().to_pybytes())
        return path

    def read(self, stage: str, key: str) -> Artifact:
        path = self.path(stage, key)
        arrow = pq.read_table(path)
        meta = json.loads(arrow.schema.metadata[META_KEY])
        if meta["key"] != key or meta["stage"] != stage:
            raise ValueError(f"{path} holds {meta['stage']}/{meta['key']}, not {stage}/{key}")
        return Artifact(stage, key, arrow.to_pandas(), meta["summary"], meta["config"], meta["upstream"],
                        meta["versions"], path, cached=True, wall_time=meta["summary"].get("wall_time_s", float("nan")))

    def lock(self, stage: str, key: str) -> FileLock:
        path = self.path(stage, key, ".lock")
        path.parent.mkdir(parents=True, exist_ok=True)
        return FileLock(str(path))

    def get_or_compute(self, stage: str, key: str, config: Mapping[str, Any], upstream: Mapping[str, str],
                       compute: Callable[[], tuple[pd.DataFrame, dict[str, Any]]]) -> Artifact:
        """The stored artifact, or ``compute()`` it under the key's lock and store it."""
        if self.exists(stage, key):
            return self.read(stage, key)
        with self.lock(stage, key):
            if self.exists(stage, key):  # another process computed it while we waited
                return self.read(stage, key)
            table, summary = compute()
            self.write(stage, key, table, summary, config, upstream)
        art = self.read(stage, key)
        art.cached = False
        return art
