"""Rough-terrain courses for the planar-biped evaluation: step and sloped terrain, lab CSVs, statistics.

Two kinds of terrain (spec ``planar_biped.md`` section 4). *Step terrain* is one height change
per step, a plain array (m) indexed by step. *Sloped terrain* is a :class:`Terrain`, a
piecewise-constant ground profile along the walking direction whose height changes fall at
horizontal positions independent of the steps (more than one can fall inside one step).
Every generator draws from a ``np.random.Generator`` passed in; :func:`seeded_terrains`
gives terrain ``i`` its own child of ``np.random.SeedSequence(seed)``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# The study's values (spec section 4), for reference in docstrings and configs:
# max_change 0.04 m; sloped intervals in [0.25, 0.75] m; lab courses 0.61 m apart.
_CSV_COLUMNS = ("x", "height_change")


PROFILES = ("steps", "linear")


@dataclass(frozen=True)
class Terrain:
    """Ground height (m) along the walking direction x (m), through breakpoints.

    ``edges[k]`` (m, strictly increasing, ``edges[0] > 0``) is a breakpoint and ``heights[k]``
    (m) the ground height there. ``profile = "steps"``: the height changes at each edge (a
    riser) and holds until the next, 0.0 before ``edges[0]``; ``"linear"``: the ground is
    the polyline through (0, 0) and the breakpoints (a slope between them), level after the
    last. No edges is flat ground. Both arrays are stored as read-only float64 copies.
    """

    edges: np.ndarray
    heights: np.ndarray
    profile: str = "steps"

    def __post_init__(self) -> None:
        edges = _as_1d_float(self.edges, "edges")
        heights = _as_1d_float(self.heights, "heights")
        if len(edges) != len(heights):
            raise ValueError(
                f"Terrain: edges and heights must have the same length (one height after each edge), "
                f"got {len(edges)} edges and {len(heights)} heights."
            )
        for name, values in (("edges", edges), ("heights", heights)):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                i = int(bad[0])
                raise ValueError(f"Terrain: {name} must be finite, got {name}[{i}] = {float(values[i])!r}.")
        if len(edges) and edges[0] <= 0.0:
            raise ValueError(
                f"Terrain: the first edge must be > 0 m (the walker starts at x = 0 on height 0), "
                f"got edges[0] = {float(edges[0])!r}."
            )
        bad = np.flatnonzero(np.diff(edges) <= 0.0)
        if bad.size:
            i = int(bad[0]) + 1
            raise ValueError(
                f"Terrain: edges must be strictly increasing, got edges[{i - 1}] = {float(edges[i - 1])!r} "
                f"and edges[{i}] = {float(edges[i])!r}."
            )
        if self.profile not in PROFILES:
            raise ValueError(f"Terrain: profile must be one of {PROFILES}, got {self.profile!r}.")
        edges.flags.writeable = False
        heights.flags.writeable = False
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "heights", heights)

    def height_at(self, x: float | np.ndarray) -> float | np.ndarray:
        """Ground height (m) at horizontal position(s) ``x`` (m); a point on an edge takes the height after it.

        A scalar gives a float, an array an array of the same shape.
        """
        xs = np.asarray(x, dtype=float)
        if np.isnan(xs).any():
            raise ValueError("Terrain.height_at: x must not be NaN.")
        if self.profile == "linear":
            h = np.interp(xs, np.r_[0.0, self.edges], np.r_[0.0, self.heights])
            return float(h) if np.ndim(h) == 0 else h
        levels = np.concatenate([[0.0], self.heights])
        h = levels[np.searchsorted(self.edges, xs, side="right")]
        return float(h) if h.ndim == 0 else h

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Terrain):
            return NotImplemented
        return bool(
            np.array_equal(self.edges, other.edges)
            and np.array_equal(self.heights, other.heights)
            and self.profile == other.profile
        )

    def __hash__(self) -> int:
        return hash((self.edges.tobytes(), self.heights.tobytes(), self.profile))


def step_terrain(n_steps: int, max_change: float, rng: np.random.Generator) -> np.ndarray:
    """Per-step height changes (m) of step terrain: ``n_steps`` independent draws uniform in ``[-max_change,
    max_change]``.

    Change ``k`` is the height of the ground under the foot landing at the end of step ``k``,
    relative to the ground under the stance foot of step ``k`` (the study: ``max_change = 0.04``).
    The first ``n`` changes do not depend on ``n_steps >= n``.
    """
    n_steps = _count(n_steps, "n_steps")
    max_change = _nonnegative(max_change, "max_change")
    _check_rng(rng)
    return rng.uniform(-max_change, max_change, size=n_steps)


def sloped_terrain(
    length: float, max_change: float, min_interval: float, max_interval: float, rng: np.random.Generator
) -> Terrain:
    """Sloped terrain at least ``length`` m long: changes uniform in ``[-max_change, max_change]`` (m).

    Breakpoints are spaced by intervals (m) uniform in ``[min_interval, max_interval]``, the
    first one interval after x = 0; the heights accumulate the changes, and the ground slopes
    linearly between breakpoints (``profile = "linear"``: "sloped" terrain, where more than one
    change can fall inside a step; step terrain changes once per step, at a riser). The last edge is the
    first at or beyond ``length``. The study: ``max_change = 0.04``, intervals in
    ``[0.25, 0.75]``. Each edge draws its (interval, change) pair in turn, so a shorter
    terrain from the same generator state is a prefix of a longer one.
    """
    length = _positive(length, "length")
    max_change = _nonnegative(max_change, "max_change")
    min_interval = _positive(min_interval, "min_interval")
    max_interval = _positive(max_interval, "max_interval")
    if max_interval < min_interval:
        raise ValueError(
            f"sloped_terrain: max_interval must be >= min_interval, got min_interval = {min_interval!r} m "
            f"and max_interval = {max_interval!r} m."
        )
    _check_rng(rng)
    # n intervals of at least min_interval each exceed length once n > length / min_interval.
    n = math.floor(length / min_interval) + 1
    draws = rng.uniform([min_interval, -max_change], [max_interval, max_change], size=(n, 2))
    edges = np.cumsum(draws[:, 0])
    n_used = int(np.searchsorted(edges, length, side="left")) + 1
    return Terrain(edges=edges[:n_used], heights=np.cumsum(draws[:n_used, 1]), profile="linear")


def terrain_from_csv(path: str | Path, *, spacing: float = 0.61) -> Terrain:
    """A course built in the lab, from a CSV with a header row.

    Columns ``x`` (m, edge position, strictly increasing, first > 0) and ``height_change``
    (m, change at that edge), or ``height_change`` only, in which case the edges are
    ``spacing`` m apart starting at ``spacing`` (default 0.61 m). Heights accumulate the
    changes from 0.0. Other columns are refused. Blank lines are skipped; line numbers in
    error messages count the header as line 1.
    """
    path = Path(path)
    spacing = _positive(spacing, "spacing")
    if not path.is_file():
        raise FileNotFoundError(f"terrain CSV {str(path)!r}: no such file.")
    with path.open(newline="", encoding="utf-8-sig") as f:
        reader = csv.reader(f)
        header: list[str] | None = None
        for row in reader:
            if any(cell.strip() for cell in row):
                header = [cell.strip() for cell in row]
                header_line = reader.line_num
                break
        if header is None:
            raise ValueError(
                f"terrain CSV {str(path)!r}: the file is empty; expected a header row "
                f"'x,height_change' or 'height_change' and one row per height change."
            )
        where = f"terrain CSV {str(path)!r}, header (line {header_line})"
        unknown = [c for c in header if c not in _CSV_COLUMNS]
        if unknown:
            raise ValueError(
                f"{where}: unexpected column {unknown[0]!r}; allowed columns are 'x' (optional) and "
                f"'height_change', got {header}."
            )
        duplicated = [c for c in _CSV_COLUMNS if header.count(c) > 1]
        if duplicated:
            raise ValueError(f"{where}: column {duplicated[0]!r} appears more than once, got {header}.")
        if "height_change" not in header:
            raise ValueError(
                f"{where}: missing column 'height_change'; expected a header 'x,height_change' or "
                f"'height_change', got {header}."
            )
        has_x = "x" in header
        columns = {name: header.index(name) for name in header}
        values: dict[str, list[float]] = {name: [] for name in header}
        lines: list[int] = []
        data_row = 0
        for row in reader:
            if not any(cell.strip() for cell in row):
                continue
            data_row += 1
            where = f"terrain CSV {str(path)!r}, line {reader.line_num} (data row {data_row})"
            if len(row) != len(header):
                raise ValueError(f"{where}: expected {len(header)} fields ({','.join(header)}), got {len(row)}: {row}.")
            for name, j in columns.items():
                values[name].append(_parse_number(row[j], name, where))
            lines.append(reader.line_num)
    if not lines:
        raise ValueError(
            f"terrain CSV {str(path)!r}: no data rows after the header; expected one row per height change."
        )
    changes = np.array(values["height_change"])
    if has_x:
        edges = np.array(values["x"])
        if edges[0] <= 0.0:
            raise ValueError(
                f"terrain CSV {str(path)!r}, line {lines[0]} (data row 1): x must be > 0 m "
                f"(the walker starts at x = 0 on height 0), got x = {float(edges[0])!r}."
            )
        bad = np.flatnonzero(np.diff(edges) <= 0.0)
        if bad.size:
            i = int(bad[0]) + 1
            raise ValueError(
                f"terrain CSV {str(path)!r}, line {lines[i]} (data row {i + 1}): x must be strictly "
                f"increasing, got x = {float(edges[i])!r} after x = {float(edges[i - 1])!r} on line {lines[i - 1]}; "
                f"x must be greater than {float(edges[i - 1])!r}."
            )
    else:
        edges = spacing * np.arange(1, len(changes) + 1)
    return Terrain(edges=edges, heights=np.cumsum(changes))


def seeded_terrains(kind: str, n_terrains: int, seed: int, **kwargs: Any) -> list[np.ndarray] | list[Terrain]:
    """``n_terrains`` terrains of ``kind`` ``'step'`` (arrays) or ``'sloped'`` (:class:`Terrain`).

    Terrain ``i`` draws from ``np.random.default_rng(np.random.SeedSequence(seed).spawn(n)[i])``,
    so it is the same whatever ``n_terrains`` is. ``kwargs`` are those of :func:`step_terrain`
    or :func:`sloped_terrain` without ``rng``. The stream does not depend on ``kind``: step terrain ``i``
    and sloped terrain ``i`` of a seed share their draws (the sloped one's height changes are the step one's
    changes 1, 3, 5, ..., counting from 0), so the two kinds' results are paired, not independent; every stored
    figure was
    drawn so (a kind-dependent stream would change the terrains, and the ``terrain_evaluation`` version).
    """
    makers = {"step": step_terrain, "sloped": sloped_terrain}
    if kind not in makers:
        raise ValueError(f"seeded_terrains: unknown kind {kind!r}; allowed: {', '.join(makers)}.")
    n_terrains = _count(n_terrains, "n_terrains")
    if seed is None or isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seeded_terrains: seed must be a non-negative integer, got {seed!r}.")
    if "rng" in kwargs:
        raise TypeError("seeded_terrains: do not pass rng; each terrain gets its own from the seed.")
    children = np.random.SeedSequence(int(seed)).spawn(n_terrains)
    return [makers[kind](rng=np.random.default_rng(child), **kwargs) for child in children]


def steps_to_fall_statistics(steps: np.ndarray, cap: int) -> dict[str, float | int]:
    """Statistics of the steps walked per trial, each trial stopped at ``cap`` steps or a fall.

    Keys: ``mean``, ``median``, ``coefficient_of_variation`` (population std / mean, NaN if
    the mean is 0) as floats; ``min``, ``max``, ``finished`` (trials with ``steps >= cap``)
    and ``trials`` as ints.
    """
    s = np.asarray(steps)
    if s.ndim != 1 or s.size == 0:
        raise ValueError(f"steps_to_fall_statistics: steps must be a non-empty 1-D array, got shape {s.shape}.")
    if not (np.issubdtype(s.dtype, np.integer) or np.issubdtype(s.dtype, np.floating)):
        raise ValueError(f"steps_to_fall_statistics: steps must be integers, got dtype {s.dtype}.")
    if np.issubdtype(s.dtype, np.floating):
        bad = np.flatnonzero(~np.isfinite(s) | (s != np.round(s)))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"steps_to_fall_statistics: steps must be whole numbers, got steps[{i}] = {float(s[i])!r}."
            )
    s = s.astype(np.int64)
    if (s < 0).any():
        i = int(np.flatnonzero(s < 0)[0])
        raise ValueError(f"steps_to_fall_statistics: steps must be >= 0, got steps[{i}] = {int(s[i])}.")
    cap = _count(cap, "cap")
    if cap == 0:
        raise ValueError("steps_to_fall_statistics: cap must be >= 1 step, got 0.")
    mean = float(np.mean(s))
    return {
        "mean": mean,
        "median": float(np.median(s)),
        "min": int(s.min()),
        "max": int(s.max()),
        "coefficient_of_variation": float(np.std(s)) / mean if mean != 0.0 else math.nan,
        "finished": int(np.count_nonzero(s >= cap)),
        "trials": int(s.size),
    }


def _as_1d_float(values: Any, name: str) -> np.ndarray:
    try:
        a = np.array(values, dtype=float)  # a copy, so the caller's array can change freely
    except (TypeError, ValueError) as e:
        raise ValueError(f"Terrain: {name} must be numbers, got {values!r} ({e}).") from None
    if a.ndim != 1:
        raise ValueError(f"Terrain: {name} must be a 1-D array, got shape {a.shape}.")
    return a


def _parse_number(cell: str, column: str, where: str) -> float:
    text = cell.strip()
    if not text:
        raise ValueError(f"{where}: {column} is empty; expected a number in m.")
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: {column} = {text!r} is not a number; expected a number in m.") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: {column} = {text!r} is not finite; expected a finite number in m.")
    return value


def _count(n: Any, name: str) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {n!r}.")
    return int(n)


def _nonnegative(v: Any, name: str) -> float:
    if (
        isinstance(v, bool)
        or not isinstance(v, (int, float, np.integer, np.floating))
        or not (math.isfinite(v) and v >= 0)
    ):
        raise ValueError(f"{name} must be a finite number >= 0 (m), got {v!r}.")
    return float(v)


def _positive(v: Any, name: str) -> float:
    if (
        isinstance(v, bool)
        or not isinstance(v, (int, float, np.integer, np.floating))
        or not (math.isfinite(v) and v > 0)
    ):
        raise ValueError(f"{name} must be a finite number > 0 (m), got {v!r}.")
    return float(v)


def _check_rng(rng: Any) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng must be a np.random.Generator (e.g. np.random.default_rng(seed)), got {type(rng).__name__}."
        )
