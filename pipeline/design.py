"""Design methods: discrete LQR on the step-to-step linearization, and CMA-ES over the gains.

CMA-ES is driven by ask/tell: each generation's candidates go to an executor
(``pipeline.executors``: parallel worker processes, each holding one step map), the strategy and
its history are checkpointed after every generation, and a killed run resumes from the checkpoint.
"""

from __future__ import annotations

import logging
import os
import pickle
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .evaluation import Policy, generation_patterns, tolerance
from .executors import make_executor, worker_step_map
from .registry import DISTURBANCES
from .store import CorruptArtifact, atomic_write_bytes, seal, unseal

log = logging.getLogger(__name__)


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """K for u = -K x minimizing sum x'Qx + u'Ru on x+ = A x + B u (Drake's DARE solver)."""
    from pydrake.systems.controllers import DiscreteTimeLinearQuadraticRegulator

    K, _ = DiscreteTimeLinearQuadraticRegulator(A, B, Q, R)
    return np.asarray(K)


@dataclass(frozen=True)
class EvaluationSpec:
    """Everything a worker needs to evaluate a gain: picklable, built once per process."""

    robot: str
    robot_params: dict
    engine: str
    engine_settings: dict
    disturbance: str
    evaluation: dict
    x_star: tuple[float, ...]
    u_star: tuple[float, ...]
    input_index: tuple[int, ...]
    limits: tuple  # one (low, high) per controlled input
    u_base: tuple[float, ...] | None = None  # the robot's whole input vector on the limit cycle


def evaluate_gain(spec: EvaluationSpec, K_flat: np.ndarray, patterns: list[int] | None = None) -> dict:
    """Maximum tolerable disturbance (mean over the patterns) of the closed loop with gain K: on the
    evaluation's own patterns, or on ``patterns`` (indices) when given."""
    from types import SimpleNamespace

    t0 = time.perf_counter()
    step_map = worker_step_map(spec)
    nu = len(spec.u_star)
    policy = Policy(
        np.array(spec.x_star),
        np.array(spec.u_star),
        np.asarray(K_flat, float).reshape(nu, -1),
        spec.limits,
        np.array(spec.input_index),
        None if spec.u_base is None else np.array(spec.u_base),
    )
    results = tolerance(step_map, policy, DISTURBANCES[spec.disturbance], SimpleNamespace(**spec.evaluation), patterns)
    h = float(np.mean([r.magnitude for r in results]))
    h_graded = float(np.mean([r.graded(spec.evaluation["n_steps"]) for r in results]))
    return {
        "h": h,
        "h_graded": h_graded,
        "per_pattern": [r.magnitude for r in results],
        "bouts": sum(len(r.trials) for r in results),
        "steps": sum(t.steps for r in results for _, t in r.trials),
        "seconds": time.perf_counter() - t0,
    }  # the evaluation's own time, where it ran (a worker's step map built once)


def evaluate_gain_on(spec: EvaluationSpec, task: tuple) -> dict:
    """``evaluate_gain`` of a (K_flat, pattern indices) task: an executor's function for CMA-ES's per-generation "
    "draws."""
    K_flat, patterns = task
    return evaluate_gain(spec, K_flat, list(patterns))


class CMAESError(RuntimeError):
    """CMA-ES cannot return a gain that meets its config (design.cmaes.stable_only and no stable gain found)."""


def cost(h: float) -> float:
    """The study's cost 1/h; h = 0 (falls undisturbed) costs 1e9 rather than inf, which CMA-ES cannot rank."""
    return 1.0 / h if h > 0 else 1e9


def scored(evaluation: dict, kind: str = "h") -> float:
    """The cost of one evaluation (``evaluate_gain``'s dict) under design.cmaes.cost: 1/h (``h``, the study's) or
    1/h graded by how far each pattern's first failing bout got (``graded_h``, ``ToleranceResult.graded``)."""
    if kind == "h":
        return cost(evaluation["h"])
    if kind == "graded_h":
        return cost(evaluation.get("h_graded", evaluation["h"]))
    raise ValueError(f"design.cmaes.cost must be 'h' or 'graded_h', got {kind!r}")


class _StableArgsort:
    """NumPy as pycma's ``evolution_strategy`` module sees it inside ``stable_ranking``: the same, but for ``argsort``,
    which sorts stably (equal values keep their order)."""

    def __init__(self, numpy):
        self._numpy = numpy

    def __getattr__(self, name):
        return getattr(self._numpy, name)

    def argsort(self, a, axis=-1, kind=None, order=None, **kwargs):
        return self._numpy.argsort(a, axis=axis, kind="stable", order=order, **kwargs)


@contextmanager
def stable_ranking():
    """Within it, pycma ranks candidates of equal cost in the order they were asked.

    pycma ranks a generation with ``np.argsort`` (``CMAEvolutionStrategy.tell``), and NumPy's default sort orders equal
    values as the CPU's instruction set has it: NumPy 2 sorts with AVX2 or AVX-512 code where the CPU has them and
    with an introsort where not, and each puts ties in an order of its own (measured on one machine, 30 costs with
    ties: the AVX2 order and the order with NumPy's AVX2 code disabled, ``NPY_DISABLE_CPU_FEATURES=X86_V3``, differ).
    Under 1/h ties are common (the bisection's resolution), so the same command can take other CMA-ES paths on
    other machines (on that machine: ankle roll's search, 6 generations, held out 0.008975 m with the AVX2 code and
    0.009013 m without). A stable sort has one answer everywhere."""
    import cma.evolution_strategy as module

    if module.np is not np:
        raise RuntimeError(
            "pycma's evolution_strategy module no longer holds numpy as `np`: "
            "pipeline.design.stable_ranking needs updating for this pycma"
        )
    module.np = _StableArgsort(np)
    try:
        yield
    finally:
        module.np = np


def coordinate_axes(es) -> None:
    """Put a new CMA-ES's principal axes in coordinate order where their lengths tie (pycma's sampler sorts them with
    ``ndarray.argsort``, and at the start, C = I, every length is 1: measured, NumPy's introsort permutes 17 or more
    equal values, its AVX2 sort does not; the permutation decides which of the generator's normal draws goes to which
    gain). The covariance is diagonal until the first update, so sorting its diagonal stably is the sampler's own
    start, made the same on every machine."""
    sm = es.sm
    if es.countiter != 0 or not all(hasattr(sm, a) for a in ("C", "B", "D")):
        raise RuntimeError("pipeline.design.coordinate_axes needs a new CMA-ES with pycma's full-covariance sampler")
    lengths = np.sqrt(np.diag(sm.C))
    order = np.argsort(lengths, kind="stable")
    sm.D, sm.B = lengths[order], np.eye(len(lengths))[:, order]
    es._updateBDfromSM(sm)


def _read_checkpoint(path: str) -> dict | None:
    """The CMA-ES state checkpointed at ``path``, or None: none there, or one that fails its checksum or does not
    unpickle, which is moved aside (``<path>.corrupt``, logged) so the search starts again from its seed."""
    if not os.path.exists(path):
        return None
    try:
        with open(path, "rb") as fh:
            return pickle.loads(unseal(fh.read(), path))
    except (CorruptArtifact, pickle.UnpicklingError, EOFError, AttributeError, ValueError) as err:
        os.replace(path, f"{path}.corrupt")
        log.warning(
            "CMA-ES checkpoint %s is unreadable (%s); moved it to %s.corrupt and starting the search again",
            path,
            err,
            path,
        )
        return None


def gain_floor(K0: np.ndarray, where: np.ndarray, kind: str = "mean") -> np.ndarray | float:
    """The floor added to |K0| in CMA-ES's per-gain scale, for the searched gains (``where``, flat): 0.1 times the
    mean |K0| over them (``mean``), or 0.1 times the geometric mean of its row's and its column's mean |K0| over
    them (``row_column``), so a gain between an input and a state of small units is not searched on the scale of
    one between large ones. At least 1e-4 either way (an all-zero seed still moves)."""
    A = np.abs(np.asarray(K0, float))
    if kind == "mean":
        return 0.1 * max(np.mean(A.ravel()[where]), 1e-3)
    if kind != "row_column":
        raise ValueError(
            f"design.cmaes.scale_floor must be 'mean' or 'row_column' here ('auto' is resolved by the "
            f"config's validation), got {kind!r}"
        )
    W = np.asarray(where, bool).reshape(A.shape)
    count_r, count_c = np.maximum(W.sum(axis=1), 1), np.maximum(W.sum(axis=0), 1)
    row = np.where(W, A, 0.0).sum(axis=1) / count_r
    col = np.where(W, A, 0.0).sum(axis=0) / count_c
    return np.maximum(0.1 * np.sqrt(np.outer(row, col)), 1e-4).ravel()[W.ravel()]


def run_cmaes(
    spec: EvaluationSpec,
    K0: np.ndarray,
    cfg,
    checkpoint: os.PathLike,
    executor_cfg,
    progress: Callable[[str], None] = log.info,
    mask: np.ndarray | None = None,
    admissible: Callable[[np.ndarray], bool] | None = None,
) -> dict:
    """CMA-ES over the gains from ``K0``; resumes from ``checkpoint`` if it exists.

    ``mask`` (K's shape, bool): the gains searched (a reduced-order law's sensors); the others stay 0.
    ``admissible(K_flat)`` (design.cmaes.stable_only): a candidate it refuses scores as a fall undisturbed (h = 0,
    the cost of 1e9) without being simulated; the count per generation is the history's ``refused``. The seed is
    a candidate like the others (a regression seed need not be stable), and the result is always admissible.
    Returns the history (one dict per generation) and the best gain found (the seed K0
    counts as a candidate, so the result's cost is never worse than the seed's on these patterns: under 1/h its h,
    under ``graded_h`` its graded h, whose h can then be below the seed's by up to the bisection's resolution).
    With ``cfg.patterns = per_generation`` every generation scores its candidates on a new draw of
    patterns (``generation_patterns``), and the result is the search distribution's mean at the end,
    scored on the evaluation's own patterns (it can then be worse than the seed there); when ``admissible``
    refuses the mean, the result is the last generation's best admissible candidate instead.
    """
    import cma

    checkpoint = os.fspath(checkpoint)
    K0 = np.asarray(K0, float)
    where = np.ones(K0.size, bool) if mask is None else np.asarray(mask, bool).ravel()

    def full(k):  # the whole K (flattened) from the searched gains
        out = np.zeros(where.size)
        out[where] = k
        return out

    k0 = K0.ravel()[where]
    floor = gain_floor(K0, where, cfg.scale_floor)
    scale = np.asarray(cfg.scale, float) if cfg.scale is not None else np.abs(k0) + floor
    if scale.shape != k0.shape:
        raise ValueError(f"design.cmaes.scale needs {k0.size} entries (one per gain), got {scale.size}")
    per_generation = cfg.patterns == "per_generation"
    n_patterns = spec.evaluation["patterns"]
    kind = cfg.cost

    def task(K_flat, generation=None):  # what a worker evaluates: K on the evaluation's patterns or a generation's draw
        if not per_generation:
            return K_flat
        indices = range(n_patterns) if generation is None else generation_patterns(generation, n_patterns)
        return K_flat, tuple(indices)

    with make_executor(spec, executor_cfg, evaluate_gain_on if per_generation else evaluate_gain) as executor:
        state = _read_checkpoint(checkpoint)
        if state is not None:
            es, history, best = state["es"], state["history"], state["best"]
            last_admissible = state.get("last_admissible")
            np.random.set_state(state["numpy_random"])  # pycma samples from NumPy's global generator
            progress(f"resuming CMA-ES after generation {len(history) - 1} ({checkpoint})")
        else:
            t0 = time.perf_counter()
            seed_ok = admissible is None or admissible(full(k0))
            seed_eval = executor.map([task(full(k0))])[0] if seed_ok else {"h": 0.0, "steps": 0, "seconds": 0.0}
            best = {"K": full(k0), "h": seed_eval["h"], "f": scored(seed_eval, kind), "generation": 0}
            last_admissible = full(k0) if seed_ok else None
            history = [
                {
                    "generation": 0,
                    "f_best": best["f"],
                    "f_median": best["f"],
                    "h_best": best["h"],
                    "h_best_so_far": best["h"],
                    "sigma": cfg.sigma0,
                    "spread_min": cfg.sigma0,
                    "spread_max": cfg.sigma0,
                    "evaluations": int(seed_ok),
                    "refused": int(not seed_ok),
                    "steps": seed_eval["steps"],
                    "evaluation_s": seed_eval["seconds"],
                    "wall_time_s": time.perf_counter() - t0,
                }
            ]
            es = cma.CMAEvolutionStrategy(
                k0 / scale,
                cfg.sigma0,
                {
                    "popsize": cfg.population,
                    "seed": cfg.seed,
                    "maxiter": cfg.max_generations,
                    "tolfun": cfg.tolfun,
                    "tolflatfitness": cfg.tolflatfitness,
                    "tolfunhist": cfg.tolfunhist,
                    "verbose": -9,
                },
            )
            coordinate_axes(es)
            progress(
                f"CMA-ES seed (the LQR or regression gain): h = {best['h']:.4g}"
                if seed_ok
                else "CMA-ES seed (the LQR or regression gain): refused unsimulated (design.cmaes.stable_only: the "
                "designed gait is not linearly stable under it), scored as a fall"
            )
        while not es.stop() and len(history) <= cfg.max_generations:
            t0 = time.perf_counter()
            thetas = es.ask()
            gains = [full(t * scale) for t in thetas]
            ok = [admissible is None or admissible(K) for K in gains]
            done = iter(executor.map([task(K, len(history)) for K, a in zip(gains, ok) if a]) if any(ok) else [])
            evals = [next(done) if a else {"h": 0.0, "steps": 0, "seconds": 0.0} for a in ok]
            fs = [scored(e, kind) for e in evals]
            with stable_ranking():
                es.tell(thetas, fs)
            i = int(np.argmin(fs))
            if any(ok):
                last_admissible = gains[min((j for j, a in enumerate(ok) if a), key=lambda j: fs[j])]
            if (
                fs[i] < best["f"] and ok[i] and not per_generation
            ):  # scores on other draws do not compare across generations
                best = {"K": full(thetas[i] * scale), "h": evals[i]["h"], "f": fs[i], "generation": len(history)}
            history.append(
                {
                    "generation": len(history),
                    "f_best": float(fs[i]),
                    "f_median": float(np.median(fs)),
                    "h_best": evals[i]["h"],
                    "h_best_so_far": np.nan if per_generation else best["h"],
                    # sigma alone says little: pycma's C can shrink as sigma grows. The spread is each
                    # searched gain's standard deviation in the search distribution, in units of its scale.
                    "sigma": float(es.sigma),
                    "spread_min": float(np.min(es.result.stds)),
                    "spread_max": float(np.max(es.result.stds)),
                    "evaluations": int(sum(ok)),
                    "refused": len(ok) - int(sum(ok)),
                    "steps": int(sum(e["steps"] for e in evals)),
                    # the evaluations' time summed over the workers: over the wall time, how many cores'
                    # worth the generation kept busy (the rest: waiting for its slowest evaluation, and CMA-ES)
                    "evaluation_s": float(sum(e["seconds"] for e in evals)),
                    "wall_time_s": time.perf_counter() - t0,
                }
            )
            atomic_write_bytes(
                checkpoint,
                seal(
                    pickle.dumps(
                        {
                            "es": es,
                            "history": history,
                            "best": best,
                            "last_admissible": last_admissible,
                            "numpy_random": np.random.get_state(),
                        }
                    )
                ),
            )
            progress(
                f"CMA-ES generation {len(history) - 1}/{cfg.max_generations}: best h = {evals[i]['h']:.4g}"
                + (
                    f" (median {np.median([e['h'] for e in evals]):.4g}, on this generation's draw)"
                    if per_generation
                    else f", best so far {best['h']:.4g}"
                )
                + f", sigma {es.sigma:.3g} (per-gain spread "
                f"{history[-1]['spread_min']:.2g}-{history[-1]['spread_max']:.2g}), {history[-1]['wall_time_s']:.1f} s "
                f"({history[-1]['evaluation_s'] / history[-1]['wall_time_s']:.2f} cores busy)"
                + (
                    f", {history[-1]['refused']} of {len(ok)} refused unsimulated (design.cmaes.stable_only)"
                    if history[-1]["refused"]
                    else ""
                )
            )
        if per_generation:  # the result: the search distribution's mean, scored on the evaluation's own patterns
            K_mean, what = full(np.asarray(es.result.xfavorite) * scale), "the search's mean"
            if admissible is not None and not admissible(K_mean):
                K_mean, what = (
                    last_admissible,
                    (
                        "the last generation's best linearly stable candidate (the search's "
                        "mean is not: design.cmaes.stable_only)"
                    ),
                )
            if K_mean is not None:
                mean_eval = executor.map([task(K_mean)])[0]
                h_mean = mean_eval["h"]
                best = {"K": K_mean, "h": h_mean, "f": scored(mean_eval, kind), "generation": len(history) - 1}
                progress(
                    f"CMA-ES result, {what} after generation {len(history) - 1}: h = {h_mean:.4g} on the "
                    f"evaluation's patterns"
                )
        if admissible is not None and not admissible(best["K"]):  # the refused seed, and nothing admissible better
            raise CMAESError(
                "design.cmaes.stable_only: no gain the search scored, the seed included, keeps the designed "
                f"gait linearly stable and tolerates any disturbance (checkpoint {checkpoint}); widen the "
                "search (design.cmaes.sigma0) or seed it with a stable gain"
            )
    stop = {k: (float(v) if isinstance(v, (int, float)) else str(v)) for k, v in es.stop().items()}
    return {"history": history, "best": best, "stop": stop}
