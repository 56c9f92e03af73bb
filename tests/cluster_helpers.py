"""Module-level functions that worker processes can import by name (for tests/test_cluster.py)."""

from __future__ import annotations

import os

from pipeline.design import evaluate_gain


def die_once_then_evaluate(spec, gain):
    """Kill this worker process the first time any worker runs it (marker file), then evaluate."""
    marker = os.environ["LEGSIM_TEST_DIE_ONCE"]
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL)
    except FileExistsError:
        return evaluate_gain(spec, gain)
    os.close(fd)
    os._exit(17)
