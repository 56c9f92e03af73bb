"""A run folder's records: each job's ``summary.json`` (its status, results and error) and, in a sweep folder, the
configs its jobs were checked with. Written by ``pipeline.callbacks``, read by ``reports.sweep_index``."""

from __future__ import annotations

import json
import math
import traceback
from pathlib import Path
from typing import Any

from .store import atomic_write_bytes

SUMMARY_NAME = "summary.json"
SUMMARY_SCHEMA = "legsim.job-summary/1"
CHECKED_DIR = Path(".legsim") / "jobs"  # under the sweep folder: each job's config as ValidateSweep checked it


def _json_ready(obj: Any) -> Any:
    """Plain JSON: non-finite floats become null, NumPy scalars and arrays plain numbers and lists."""
    if isinstance(obj, dict):
        return {str(k): _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_ready(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _json_ready(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return str(obj)


def write_summary(run_dir: str | Path, summary: dict[str, Any]) -> Path:
    """Write ``run_dir/summary.json`` atomically (a reader never sees half of it)."""
    path = Path(run_dir) / SUMMARY_NAME
    data = {"schema": SUMMARY_SCHEMA, **summary}
    atomic_write_bytes(path, (json.dumps(_json_ready(data), indent=1, allow_nan=False) + "\n").encode("utf-8"))
    return path


def error_record(err: BaseException) -> dict[str, str]:
    """An exception as the summary stores it: type, message and the traceback's last lines."""
    tb = "".join(traceback.format_exception(type(err), err, err.__traceback__))
    return {"type": type(err).__name__, "message": str(err), "traceback": tb[-6000:]}
