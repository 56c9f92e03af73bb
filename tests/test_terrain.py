"""Terrain generators, the Terrain profile, lab-course CSVs and steps-to-fall statistics."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from scipy import stats

from studies.planar_biped.terrain import (
    Terrain,
    seeded_terrains,
    sloped_terrain,
    step_terrain,
    steps_to_fall_statistics,
    terrain_from_csv,
)

A = 0.04  # the study's max height change, m
N = 20_000


def _check_uniform(sample: np.ndarray, low: float, high: float) -> None:
    """Mean and variance within 4 standard errors, support inside and reaching the bounds, KS test."""
    n = len(sample)
    width = high - low
    se_mean = width / math.sqrt(12.0) / math.sqrt(n)
    assert abs(sample.mean() - (low + high) / 2) < 4 * se_mean
    # Var of U(-w/2, w/2) is w^2/12; the SE of the variance estimate is sqrt(m4 - m2^2 / n).
    m2, m4 = width**2 / 12, width**4 / 80
    assert abs(sample.var() - m2) < 4 * math.sqrt((m4 - m2**2) / n)
    assert sample.min() >= low and sample.max() <= high
    # P(no sample within 0.1 % of the width of a bound) = 0.999^20000 ~ 2e-9.
    assert sample.min() < low + 1e-3 * width and sample.max() > high - 1e-3 * width
    assert stats.kstest(sample, stats.uniform(loc=low, scale=width).cdf).pvalue > 1e-3


# -- step terrain ------------------------------------------------------------------------


def test_step_terrain_is_uniform_and_independent():
    w = step_terrain(N, A, np.random.default_rng(1))
    assert w.shape == (N,) and w.dtype == float
    _check_uniform(w, -A, A)
    lag1 = np.corrcoef(w[:-1], w[1:])[0, 1]
    assert abs(lag1) < 4 / math.sqrt(N)


def test_step_terrain_prefix_and_edge_cases():
    long = step_terrain(100, A, np.random.default_rng(3))
    assert np.array_equal(step_terrain(10, A, np.random.default_rng(3)), long[:10])
    assert step_terrain(0, A, np.random.default_rng(3)).shape == (0,)
    assert np.array_equal(step_terrain(5, 0.0, np.random.default_rng(3)), np.zeros(5))
    with pytest.raises(ValueError, match="max_change"):
        step_terrain(5, -0.01, np.random.default_rng(3))
    with pytest.raises(ValueError, match="n_steps"):
        step_terrain(2.5, A, np.random.default_rng(3))
    with pytest.raises(TypeError, match="Generator"):
        step_terrain(5, A, 3)


# -- Terrain -----------------------------------------------------------------------------


def test_height_at_on_and_between_edges():
    t = Terrain(edges=np.array([1.0, 2.0, 3.0]), heights=np.array([0.1, -0.2, 0.05]))
    cases = {-5.0: 0.0, 0.0: 0.0, 0.999: 0.0, 1.0: 0.1, 1.5: 0.1, 2.0: -0.2, 2.999: -0.2, 3.0: 0.05, 100.0: 0.05}
    for x, h in cases.items():
        assert t.height_at(x) == h, x
        assert isinstance(t.height_at(x), float)
    xs = np.array([[0.5, 1.0], [2.5, 3.5]])
    np.testing.assert_array_equal(t.height_at(xs), [[0.0, 0.1], [-0.2, 0.05]])
    assert t.height_at(np.inf) == 0.05 and t.height_at(-np.inf) == 0.0
    with pytest.raises(ValueError, match="NaN"):
        t.height_at(np.nan)
    flat = Terrain(edges=np.array([]), heights=np.array([]))
    np.testing.assert_array_equal(flat.height_at(np.array([-1.0, 0.0, 7.0])), 0.0)


def test_terrain_is_immutable_and_copies_its_inputs():
    edges, heights = np.array([1.0, 2.0]), np.array([0.1, 0.2])
    t = Terrain(edges=edges, heights=heights)
    edges[0] = 1.5
    assert t.edges[0] == 1.0
    with pytest.raises(ValueError):
        t.edges[0] = 0.5
    assert t == Terrain(edges=[1.0, 2.0], heights=[0.1, 0.2])
    assert t != Terrain(edges=[1.0, 2.0], heights=[0.1, 0.3])
    assert hash(t) == hash(Terrain(edges=[1.0, 2.0], heights=[0.1, 0.2]))


@pytest.mark.parametrize(
    "edges, heights, message",
    [
        ([1.0, 2.0], [0.1], "same length.*2 edges and 1 heights"),
        ([1.0, 1.0], [0.1, 0.2], r"strictly increasing.*edges\[0\] = 1.0 and edges\[1\] = 1.0"),
        ([1.0, 3.0, 2.0], [0.1, 0.2, 0.3], r"strictly increasing.*edges\[2\] = 2.0"),
        ([0.0, 1.0], [0.1, 0.2], r"first edge must be > 0.*edges\[0\] = 0.0"),
        ([1.0, np.nan], [0.1, 0.2], r"edges must be finite.*edges\[1\]"),
        ([1.0, 2.0], [0.1, np.inf], r"heights must be finite.*heights\[1\] = inf"),
        ([[1.0, 2.0]], [[0.1, 0.2]], "edges must be a 1-D array"),
        (["a"], [0.1], "edges must be numbers"),
    ],
)
def test_terrain_validation_messages(edges, heights, message):
    with pytest.raises(ValueError, match=message):
        Terrain(edges=edges, heights=heights)


# -- sloped terrain ----------------------------------------------------------------------


def _changes(t: Terrain) -> np.ndarray:
    return np.diff(np.concatenate([[0.0], t.heights]))


def _intervals(t: Terrain) -> np.ndarray:
    return np.diff(np.concatenate([[0.0], t.edges]))


def test_sloped_terrain_intervals_and_changes_are_uniform():
    t = sloped_terrain(N * 0.5, A, 0.25, 0.75, np.random.default_rng(2))
    assert abs(len(t.edges) - N) < 4 * math.sqrt(N)  # renewal count: mean L/0.5, sd ~ sqrt(N/3)
    _check_uniform(_intervals(t), 0.25, 0.75)
    # The heights accumulate: their differences are the uniform changes (differences of
    # independent heights would spread over [-2A, 2A]) ...
    changes = _changes(t)
    assert np.abs(changes).max() <= A * (1 + 1e-9)
    _check_uniform(np.clip(changes, -A, A), -A, A)
    assert abs(np.corrcoef(changes[:-1], changes[1:])[0, 1]) < 4 / math.sqrt(len(changes))
    # ... and the heights wander like a random walk, far beyond one change.
    assert np.abs(t.heights).max() > 10 * A


def test_sloped_terrain_covers_length_minimally_and_is_a_prefix():
    for length in (0.1, 0.3, 5.0, 61.0):
        rng = np.random.default_rng(5)
        t = sloped_terrain(length, A, 0.25, 0.75, rng)
        assert t.edges[-1] >= length
        assert len(t.edges) == 1 or t.edges[-2] < length
        assert 0.25 <= t.edges[0] <= 0.75
    short = sloped_terrain(5.0, A, 0.25, 0.75, np.random.default_rng(5))
    long = sloped_terrain(61.0, A, 0.25, 0.75, np.random.default_rng(5))
    n = len(short.edges)
    assert np.array_equal(short.edges, long.edges[:n]) and np.array_equal(short.heights, long.heights[:n])
    fixed = sloped_terrain(1.0, 0.0, 0.5, 0.5, np.random.default_rng(0))
    np.testing.assert_array_equal(fixed.edges, [0.5, 1.0])
    np.testing.assert_array_equal(fixed.heights, [0.0, 0.0])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"min_interval": 0.75, "max_interval": 0.25}, "max_interval must be >= min_interval"),
        ({"min_interval": 0.0}, "min_interval must be a finite number > 0"),
        ({"length": -1.0}, "length must be a finite number > 0"),
        ({"max_change": np.nan}, "max_change"),
    ],
)
def test_sloped_terrain_argument_errors(kwargs, message):
    args = {"length": 10.0, "max_change": A, "min_interval": 0.25, "max_interval": 0.75} | kwargs
    with pytest.raises(ValueError, match=message):
        sloped_terrain(rng=np.random.default_rng(0), **args)


# -- seeding -----------------------------------------------------------------------------


def test_seeded_step_terrains_are_reproducible_and_independent_of_count():
    few = seeded_terrains("step", 3, seed=7, n_steps=200, max_change=A)
    many = seeded_terrains("step", 10, seed=7, n_steps=200, max_change=A)
    again = seeded_terrains("step", 3, seed=7, n_steps=200, max_change=A)
    assert len(few) == 3 and len(many) == 10
    for i in range(3):
        assert np.array_equal(few[i], many[i]) and np.array_equal(few[i], again[i])
    assert not np.array_equal(many[0], many[1])
    other = seeded_terrains("step", 3, seed=8, n_steps=200, max_change=A)
    assert not any(np.array_equal(few[i], other[i]) for i in range(3))
    # Terrain i is its own child of the seed sequence.
    child = np.random.SeedSequence(7).spawn(5)[4]
    assert np.array_equal(many[4], step_terrain(200, A, np.random.default_rng(child)))


def test_seeded_sloped_terrains_are_reproducible_and_independent_of_count():
    kw = {"length": 30.0, "max_change": A, "min_interval": 0.25, "max_interval": 0.75}
    few = seeded_terrains("sloped", 2, seed=11, **kw)
    many = seeded_terrains("sloped", 6, seed=11, **kw)
    assert all(isinstance(t, Terrain) for t in many)
    assert few == many[:2]
    assert few == seeded_terrains("sloped", 2, seed=11, **kw)
    assert many[0] != many[1]
    assert seeded_terrains("sloped", 2, seed=12, **kw)[0] != few[0]


def test_seeded_terrains_errors():
    with pytest.raises(ValueError, match="unknown kind 'stairs'; allowed: step, sloped"):
        seeded_terrains("stairs", 2, seed=0)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        seeded_terrains("step", 2, seed=None, n_steps=5, max_change=A)
    with pytest.raises(TypeError, match="do not pass rng"):
        seeded_terrains("step", 2, seed=0, n_steps=5, max_change=A, rng=np.random.default_rng(0))
    assert seeded_terrains("step", 0, seed=0, n_steps=5, max_change=A) == []


# -- lab-course CSVs ---------------------------------------------------------------------


def _write(path, rows):
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    return path


def test_csv_round_trip_with_x(tmp_path):
    t = sloped_terrain(20.0, A, 0.25, 0.75, np.random.default_rng(4))
    changes = _changes(t)
    path = _write(
        tmp_path / "course.csv",
        [["x", "height_change"], *zip(map(repr, t.edges.tolist()), map(repr, changes.tolist()))],
    )
    back = terrain_from_csv(path)
    np.testing.assert_array_equal(back.edges, t.edges)
    np.testing.assert_allclose(back.heights, t.heights, rtol=0, atol=1e-15)
    # Column order does not matter, and the str path works too.
    path2 = _write(
        tmp_path / "swapped.csv",
        [["height_change", "x"], *zip(map(repr, changes.tolist()), map(repr, t.edges.tolist()))],
    )
    assert terrain_from_csv(str(path2)) == back


def test_csv_hand_example_accumulates_heights(tmp_path):
    path = _write(tmp_path / "lab.csv", [["x", "height_change"], ["0.5", "0.02"], ["1.25", "-0.03"], [], ["2", "0.04"]])
    t = terrain_from_csv(path)
    np.testing.assert_array_equal(t.edges, [0.5, 1.25, 2.0])
    np.testing.assert_allclose(t.heights, [0.02, -0.01, 0.03], atol=1e-15)
    assert t.height_at(1.0) == pytest.approx(0.02) and t.height_at(2.0) == pytest.approx(0.03)


def test_csv_round_trip_changes_only(tmp_path):
    changes = step_terrain(25, A, np.random.default_rng(9))
    path = _write(tmp_path / "changes.csv", [["height_change"], *([repr(c)] for c in changes.tolist())])
    t = terrain_from_csv(path)
    np.testing.assert_allclose(t.edges, 0.61 * np.arange(1, 26), rtol=1e-15)
    np.testing.assert_array_equal(t.heights, np.cumsum(changes))
    np.testing.assert_allclose(_changes(t), changes, atol=1e-15)
    t2 = terrain_from_csv(path, spacing=0.5)
    np.testing.assert_array_equal(t2.edges, 0.5 * np.arange(1, 26))
    np.testing.assert_array_equal(t2.heights, t.heights)


def test_csv_utf8_bom_and_spaces_in_header(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_text("\ufeffx , height_change\n0.61, 0.01\n1.22 ,-0.02\n", encoding="utf-8")
    t = terrain_from_csv(path)
    np.testing.assert_array_equal(t.edges, [0.61, 1.22])
    np.testing.assert_allclose(t.heights, [0.01, -0.01])


def test_csv_missing_file(tmp_path):
    path = tmp_path / "nope.csv"
    with pytest.raises(FileNotFoundError, match="nope.csv.*no such file"):
        terrain_from_csv(path)


@pytest.mark.parametrize(
    "rows, message",
    [
        ([["x", "height"], ["1", "0.1"]], r"header \(line 1\): unexpected column 'height'"),
        ([["x"], ["1"]], r"header \(line 1\): missing column 'height_change'"),
        (
            [["x", "height_change"], ["0.6", "0.01"], ["1.2", "abc"]],
            r"line 3 \(data row 2\): height_change = 'abc' is not a number",
        ),
        ([["x", "height_change"], ["one", "0.01"]], r"line 2 \(data row 1\): x = 'one' is not a number"),
        ([["height_change"], ["0.01"], [""], ["nan"]], r"line 4 \(data row 2\): height_change = 'nan' is not finite"),
        ([["x", "height_change"], ["0.6", ""]], r"line 2 \(data row 1\): height_change is empty"),
        (
            [["x", "height_change"], ["0.6", "0.01"], ["1.2", "0.01"], ["1.2", "0.02"]],
            (
                r"line 4 \(data row 3\): x must be strictly increasing, got x = 1.2 after x = 1.2 on line 3; "
                r"x must be greater than 1.2"
            ),
        ),
        (
            [["x", "height_change"], ["0.6", "0.01"], ["0.3", "0.01"]],
            r"line 3 \(data row 2\): x must be strictly increasing, got x = 0.3 after x = 0.6",
        ),
        ([["x", "height_change"], ["0", "0.01"]], r"line 2 \(data row 1\): x must be > 0 m"),
        ([["x", "height_change"], ["0.6", "0.01", "7"]], r"line 2 \(data row 1\): expected 2 fields"),
        ([["x", "height_change", "x"], ["1", "0", "2"]], "column 'x' appears more than once"),
        ([["x", "height_change"]], "no data rows after the header"),
        ([], "the file is empty"),
    ],
)
def test_csv_error_messages(tmp_path, rows, message):
    path = _write(tmp_path / "bad.csv", rows)
    with pytest.raises(ValueError, match=message) as info:
        terrain_from_csv(path)
    assert "bad.csv" in str(info.value)


def test_csv_bad_spacing(tmp_path):
    path = _write(tmp_path / "c.csv", [["height_change"], ["0.01"]])
    with pytest.raises(ValueError, match="spacing must be a finite number > 0"):
        terrain_from_csv(path, spacing=0.0)


# -- steps-to-fall statistics ------------------------------------------------------------


def test_statistics_hand_example():
    # Trials fell after 10, 20 and 30 steps; the fourth reached the cap of 100.
    s = steps_to_fall_statistics(np.array([10, 30, 100, 20]), cap=100)
    # mean 40, deviations -30, -10, 60, -20: population variance (900+100+3600+400)/4 = 1250.
    assert s == {
        "mean": 40.0,
        "median": 25.0,
        "min": 10,
        "max": 100,
        "coefficient_of_variation": pytest.approx(math.sqrt(1250.0) / 40.0),
        "finished": 1,
        "trials": 4,
    }
    for key in ("mean", "median", "coefficient_of_variation"):
        assert type(s[key]) is float, key
    for key in ("min", "max", "finished", "trials"):
        assert type(s[key]) is int, key


def test_statistics_all_finished_zero_mean_and_errors():
    s = steps_to_fall_statistics([10_000] * 3 + [9_999], cap=10_000)
    assert s["finished"] == 3 and s["trials"] == 4 and s["median"] == 10_000.0
    z = steps_to_fall_statistics(np.zeros(3, dtype=int), cap=10)
    assert math.isnan(z["coefficient_of_variation"]) and z["mean"] == 0.0 and z["finished"] == 0
    assert steps_to_fall_statistics(np.array([5.0, 7.0]), cap=10)["max"] == 7
    with pytest.raises(ValueError, match="non-empty 1-D"):
        steps_to_fall_statistics(np.array([], dtype=int), cap=10)
    with pytest.raises(ValueError, match=r"whole numbers.*steps\[1\] = 2.5"):
        steps_to_fall_statistics(np.array([1.0, 2.5]), cap=10)
    with pytest.raises(ValueError, match=r"steps must be >= 0.*steps\[0\] = -1"):
        steps_to_fall_statistics(np.array([-1, 2]), cap=10)
    with pytest.raises(ValueError, match="cap"):
        steps_to_fall_statistics(np.array([1, 2]), cap=0)
