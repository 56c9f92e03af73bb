"""The artifact store: Parquet files keyed by a hash of exactly a stage's inputs, written atomically, verified on read.

A key hashes the stage name, its resolved config slice, its upstream keys, the stage's layout
version and the code it runs (``code_digest``: the declared modules' source with comments and
docstrings stripped, so a physics change recomputes and a comment does not). The commit and the
package versions go in the artifact's metadata, not in its key.

Every artifact ``<stage>/<key>.parquet`` has a checksum beside it (``<key>.sha256``: SHA-256 of the
file's bytes), written after it; an artifact without one, with another, that fails to parse or that
holds another stage's key is moved aside into ``<store>/quarantine/`` (logged) and recomputed.
Files are written to a temporary name in the same folder and renamed into place, so a reader never
sees a half-written file; a per-key file lock keeps two processes (a sweep's jobs) from computing the
same artifact twice.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import io
import json
import logging
import os
import platform
import subprocess
import tempfile
import time
import tokenize
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from filelock import FileLock

log = logging.getLogger("pipeline.store")

META_KEY = b"legsim"
STORE_FORMAT = 2  # the layout of keys, metadata and checksums; a store of another format is recomputed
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


def stage_key(stage: str, config: Mapping[str, Any], upstream: Mapping[str, str], version: int, code: str = "") -> str:
    """The artifact key: a hash of exactly the stage's inputs (16 hex digits); ``code`` is ``code_digest`` of the
    modules it runs."""
    payload = json.dumps(
        {
            "stage": stage,
            "config": _canonical(config),
            "upstream": _canonical(upstream),
            "version": version,
            "code": code,
            "format": STORE_FORMAT,
        },
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def _source_files(name: str) -> list[Path]:
    """The Python files of module or package ``name`` (a package: every module in its folder, recursively)."""
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError(f"code_digest: no module {name!r}")
    if spec.submodule_search_locations:
        return sorted(p for root in spec.submodule_search_locations for p in Path(root).rglob("*.py"))
    return [Path(spec.origin)]


@lru_cache(maxsize=None)
def _code_tokens(path: Path, mtime_ns: int) -> str:
    """The file's code as tokens: comments, blank lines, layout and docstrings left out."""
    text = path.read_text(encoding="utf-8")
    docstrings = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                docstrings.add((first.lineno, first.col_offset))
    skip = (tokenize.COMMENT, tokenize.NL, tokenize.ENCODING)
    return "\x1f".join(
        t.string
        for t in tokenize.generate_tokens(io.StringIO(text).readline)
        if t.type not in skip and not (t.type == tokenize.STRING and t.start in docstrings)
    )


def code_digest(modules: Iterable[str]) -> str:
    """A hash of the code of ``modules`` (module or package names): what a stage's result depends on besides its
    config. Comments, docstrings and layout do not enter it."""
    h = hashlib.sha256()
    for name in sorted(set(modules)):
        for path in _source_files(name):
            h.update(f"{name}:{path.name}\n".encode())
            h.update(_code_tokens(path, path.stat().st_mtime_ns).encode())
    return h.hexdigest()[:16]


def code_revision() -> dict[str, Any]:
    """The git commit of the code that ran (and whether its tree had changes), where it runs from a checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = (
            subprocess.run(
                ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                capture_output=True,
                text=True,
                timeout=10,
                check=True,
            ).stdout.strip()
            != ""
        )
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}


@lru_cache(maxsize=1)
def _revision() -> dict[str, Any]:
    return code_revision()


def package_versions() -> dict[str, str]:
    """The packages' versions, and the machine's processor with the SIMD code NumPy dispatches to on it: where two
    machines differ in these, the same command may round otherwise."""
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    out["cpu"] = _cpu_name()
    rev = _revision()
    out["commit"] = rev["commit"] or "unknown"
    out["tree"] = "unknown" if rev["dirty"] is None else ("with changes" if rev["dirty"] else "clean")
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

    def matrix(self, name: str):
        """A matrix stored in long form (matrix, row, col, value), rows and columns in stored order."""
        import numpy as np

        t = self.table[self.table["matrix"] == name]
        rows, cols = list(dict.fromkeys(t["row"])), list(dict.fromkeys(t["col"]))
        M = np.zeros((len(rows), len(cols)))
        for r, c, v in zip(t["row"], t["col"], t["value"]):
            M[rows.index(r), cols.index(c)] = v
        return M


def matrix_table(name: str, M, rows, cols) -> pd.DataFrame:
    """Matrix ``M`` in the long form artifacts store it in (``Artifact.matrix`` reads it back)."""
    return pd.DataFrame(
        [
            {"matrix": name, "row": r, "col": c, "value": float(M[i, j])}
            for i, r in enumerate(rows)
            for j, c in enumerate(cols)
        ]
    )


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename; the file gets the mode
    a new file gets under the umask (``mkstemp``'s temporary is private to its user)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class CorruptArtifact(ValueError):
    """A stored file that fails its checksum, does not parse or belongs elsewhere."""


def write_checked(path: Path, data: bytes) -> None:
    """``data`` to ``path`` and its checksum to ``path.sha256``, each atomically, the checksum last: a file
    without its checksum is one whose write did not finish."""
    atomic_write_bytes(path, data)
    atomic_write_bytes(_checksum_path(path), f"{_digest(data)}  {len(data)}\n".encode())


def read_checked(path: Path) -> bytes:
    """The bytes of ``path`` if they match the checksum beside them, else ``CorruptArtifact``."""
    check = _checksum_path(path)
    if not check.is_file():
        raise CorruptArtifact(f"{path} has no checksum ({check.name}): its write did not finish")
    data = path.read_bytes()
    expected = check.read_text().split()
    if not expected or expected[0] != _digest(data):
        raise CorruptArtifact(f"{path} does not match its checksum: it changed after it was written")
    return data


_SEALED = b"legsim-sealed sha256 "


def seal(data: bytes) -> bytes:
    """``data`` with its checksum in front, for a file only we read (a checkpoint): one write, no window."""
    return _SEALED + _digest(data).encode() + b"\n" + data


def unseal(blob: bytes, where: str = "data") -> bytes:
    """The data ``seal`` wrapped, or ``CorruptArtifact`` if it does not match its checksum."""
    head, sep, data = blob.partition(b"\n")
    if not sep or not head.startswith(_SEALED) or head[len(_SEALED) :].decode(errors="replace") != _digest(data):
        raise CorruptArtifact(f"{where} does not match its checksum (truncated or changed after it was written)")
    return data


def _checksum_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


class ArtifactStore:
    """Artifacts under ``root/<stage>/<key>.parquet``, each with its checksum beside it."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)

    def path(self, stage: str, key: str, suffix: str = ".parquet") -> Path:
        return self.root / stage / f"{key}{suffix}"

    def exists(self, stage: str, key: str) -> bool:
        """Whether the artifact and its checksum are both there (its write finished; not yet verified)."""
        path = self.path(stage, key)
        return path.is_file() and _checksum_path(path).is_file()

    def quarantine(self, path: Path, why: str) -> Path:
        """Move ``path`` (and its checksum) aside into ``<store>/quarantine/`` and log it; returns where it went."""
        dest_dir = self.root / "quarantine"
        dest_dir.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S")
        dest = dest_dir / f"{path.parent.name}.{path.name}.{stamp}.{os.getpid()}"
        for src, dst in ((path, dest), (_checksum_path(path), dest.with_name(dest.name + ".sha256"))):
            if src.exists():
                os.replace(src, dst)
        log.warning("%s; moved it to %s and computing it again", why, dest)
        return dest

    def write(
        self,
        stage: str,
        key: str,
        table: pd.DataFrame,
        summary: Mapping[str, Any],
        config: Mapping[str, Any],
        upstream: Mapping[str, str],
    ) -> Path:
        meta = {
            "stage": stage,
            "key": key,
            "summary": _canonical(summary),
            "config": _canonical(config),
            "upstream": dict(upstream),
            "versions": package_versions(),
        }
        arrow = pa.Table.from_pandas(table, preserve_index=False)
        arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), META_KEY: json.dumps(meta).encode()})
        sink = pa.BufferOutputStream()
        pq.write_table(arrow, sink)
        path = self.path(stage, key)
        write_checked(path, sink.getvalue().to_pybytes())
        return path

    def read(self, stage: str, key: str) -> Artifact:
        """The artifact, verified: ``CorruptArtifact`` if it fails its checksum, does not parse or holds another
        stage's key."""
        path = self.path(stage, key)
        data = read_checked(path)
        try:
            arrow = pq.read_table(pa.BufferReader(data))
            meta = json.loads(arrow.schema.metadata[META_KEY])
        except Exception as err:  # a checksum over a file that was never a whole artifact
            raise CorruptArtifact(f"{path} does not parse as an artifact ({type(err).__name__}: {err})") from err
        if meta["key"] != key or meta["stage"] != stage:
            raise CorruptArtifact(f"{path} holds {meta['stage']}/{meta['key']}, not {stage}/{key}")
        return Artifact(
            stage,
            key,
            arrow.to_pandas(),
            meta["summary"],
            meta["config"],
            meta["upstream"],
            meta["versions"],
            path,
            cached=True,
            wall_time=meta["summary"].get("wall_time_s", float("nan")),
        )

    def _read_or_quarantine(self, stage: str, key: str) -> Artifact | None:
        """Under the key's lock: the verified artifact, or None (nothing there, or quarantined just now)."""
        if not self.path(stage, key).is_file():
            return None
        try:
            return self.read(stage, key)
        except CorruptArtifact as err:
            self.quarantine(self.path(stage, key), str(err))
            return None

    def lock(self, stage: str, key: str) -> FileLock:
        path = self.path(stage, key, ".lock")
        path.parent.mkdir(parents=True, exist_ok=True)
        return FileLock(str(path))

    def get_or_compute(
        self,
        stage: str,
        key: str,
        config: Mapping[str, Any],
        upstream: Mapping[str, str],
        compute: Callable[[], tuple[pd.DataFrame, dict[str, Any]]],
    ) -> Artifact:
        """The stored artifact, or ``compute()`` it under the key's lock and store it (a stored one that fails its
        check is quarantined and computed again)."""
        if self.exists(stage, key):
            try:
                return self.read(stage, key)
            except CorruptArtifact:
                pass  # decided under the lock, where no other process is writing it
        with self.lock(stage, key):
            art = self._read_or_quarantine(stage, key)  # another process computed it while we waited
            if art is not None:
                return art
            table, summary = compute()
            self.write(stage, key, table, summary, config, upstream)
        art = self.read(stage, key)
        art.cached = False
        return art
