"""CMA-ES ranks candidates of equal cost the same way on every machine (``pipeline.design.stable_ranking``).

pycma ranks a generation with ``np.argsort`` and orders its first principal axes with ``ndarray.argsort``; NumPy's
default sort orders equal values by the CPU's instruction set (its AVX2 / AVX-512 sorts, or an introsort). These
tests check the stable ranking against a reference that needs no sort of ties, and run one tie-ridden search in two
processes, one with NumPy's AVX2 code disabled (``NPY_DISABLE_CPU_FEATURES=X86_V3``), as two machines would.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from pipeline import design as design_module


def _es(n=20, popsize=30, seed=1):
    import cma

    return cma.CMAEvolutionStrategy(np.zeros(n), 0.5, {"popsize": popsize, "seed": seed, "verbose": -9})


def test_stable_ranking_ranks_equal_costs_in_the_order_asked():
    """Under ``stable_ranking`` a tell with tied costs updates the search exactly as a tell whose costs rank the
    candidates by (cost, order asked) with no ties at all: the same mean and covariance, bit for bit. pycma's own
    module is left as it was, after an error too."""
    import cma.evolution_strategy as module

    a = _es()  # pycma draws from NumPy's global generator, which each new search seeds: one at a time
    design_module.coordinate_axes(a)
    X = a.ask()
    b = _es()
    design_module.coordinate_axes(b)
    np.testing.assert_array_equal(np.asarray(X), np.asarray(b.ask()))  # the same seed, the same candidates
    f = [float(k % 3) for k in range(len(X))]  # ten candidates tie at each of three costs
    untied = np.empty(len(f))
    untied[np.lexsort((np.arange(len(f)), f))] = np.arange(len(f))  # each candidate's rank, ties by order asked
    with design_module.stable_ranking():
        a.tell(X, f)
    b.tell(X, list(untied))
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.sm.C, b.sm.C)
    assert module.np is np
    with pytest.raises(ZeroDivisionError), design_module.stable_ranking():
        1 / 0
    assert module.np is np


def test_coordinate_axes_start_the_search_in_coordinate_order():
    """A new search's axes (C = I, every length 1) in coordinate order: B the identity, whatever order the sampler's
    sort left them in; on a search already updated the helper refuses (C is no longer diagonal)."""
    es = _es()
    es.sm.B = es.sm.B[:, ::-1].copy()  # as a sort that reverses 20 equal lengths would leave them
    design_module.coordinate_axes(es)
    np.testing.assert_array_equal(es.sm.B, np.eye(20))
    np.testing.assert_array_equal(es.B, np.eye(20))
    es.tell(es.ask(), list(range(30)))
    with pytest.raises(RuntimeError, match="new CMA-ES"):
        design_module.coordinate_axes(es)


_SEARCH = r"""
import json, sys
from types import SimpleNamespace
import numpy as np
from pipeline import design

class Tied:  # every gain's h on a coarse grid of its sum: most candidates of a generation tie
    def __enter__(self): return self
    def __exit__(self, *exc): return False
    def map(self, tasks):
        return [{"h": 0.25 + 0.25 * float(np.floor(2 + np.tanh(np.sum(t) / 8))), "steps": 1, "seconds": 0.0} for t in
        tasks]

design.make_executor = lambda *a, **k: Tied()
if sys.argv[1] == "plain":  # pycma as it ranks on its own: NumPy's default sort of ties, and of the first axes
    import contextlib
    design.stable_ranking = contextlib.nullcontext
    design.coordinate_axes = lambda es: None
cfg = SimpleNamespace(population=30, sigma0=0.5, scale=None, scale_floor="mean", max_generations=8, seed=1, tolfun=0.0,
                      tolflatfitness=50, tolfunhist=0.0, patterns="fixed", stable_only=False, cost="h")
design.run_cmaes(SimpleNamespace(evaluation={"patterns": 1}), np.ones((1, 20)), cfg, sys.argv[2], None, lambda m: None)
import pickle
from pipeline.store import unseal
es = pickle.loads(unseal(open(sys.argv[2], "rb").read()))["es"]
print(json.dumps({"mean": es.mean.tobytes().hex(), "sort": np.argsort(np.array([2.0, 1.0, 3.0] * 10)).tolist()}))
"""


def _search(tmp_path, ranking, env_extra):
    env = {**os.environ, "PYTHONPATH": str(ROOT), **env_extra}
    ckpt = tmp_path / f"{ranking}-{len(env_extra)}.pkl"
    out = subprocess.run(
        [sys.executable, "-c", _SEARCH, ranking, str(ckpt)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_tied_search_takes_the_same_path_with_numpys_simd_sorts_on_and_off(tmp_path):
    """The same 8-generation search of 20 gains, population 30, costs that tie, in two processes: one as NumPy runs
    here, one with NumPy's AVX2 code disabled, as on a CPU without it. With the stable ranking the final search
    distributions' means are the same bit for bit. Where disabling the code changes how NumPy orders equal values
    (it does on a CPU with AVX2), pycma's own ranking's two searches part: the check has something to catch."""
    off = {"NPY_DISABLE_CPU_FEATURES": "X86_V3"}
    stable_here, stable_off = _search(tmp_path, "stable", {}), _search(tmp_path, "stable", off)
    assert stable_here["mean"] == stable_off["mean"]
    plain_here, plain_off = _search(tmp_path, "plain", {}), _search(tmp_path, "plain", off)
    if plain_here["sort"] != plain_off["sort"]:  # the two processes sort ties differently, as two machines would
        assert plain_here["mean"] != plain_off["mean"]
