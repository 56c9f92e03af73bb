"""Disturbance bouts, the maximum tolerable disturbance, and closed-loop linear measures.

The once-per-step controller is ``u_n = clip(u* - K (x_n - x*))`` with ``x_n`` the state at
the Poincare section; a bout iterates the step map under a disturbance sequence until
``n_steps`` steps, a fall or a solver failure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plants import Outcome, StepMap
from plants.contract import RecordsSteps, closed_loop_input, input_limits

from .disturbances import disturbance_matrix


@dataclass
class Policy:
    """Linear once-per-step feedback around the fixed point."""

    x_star: np.ndarray
    u_star: np.ndarray
    K: np.ndarray  # nu x nx
    limits: tuple = (-np.inf, np.inf)  # one (low, high) for all inputs, or one pair per input
    input_index: np.ndarray | None = None  # which robot inputs the controller drives
    u_base: np.ndarray | None = None  # the robot's whole input vector; the law replaces the controlled entries


@dataclass
class BoutResult:
    steps: int  # steps completed
    outcome: Outcome  # STEP when all n_steps were completed
    reason: str = ""
    positive_work: dict[str, float] = field(default_factory=dict)  # J per step, mean over the steps taken
    speed: float = float("nan")  # m/s, mean over the steps taken

    @property
    def survived(self) -> bool:
        return self.outcome is Outcome.STEP


def how_it_ended(reason: str, outcome: str, steps: int) -> str:
    """A failed bout in a few words: its fall's reason (else its outcome) and the step it ended in."""
    return f"{reason or outcome}, in step {int(steps) + 1}"


def _index(step_map: StepMap, policy: Policy) -> np.ndarray:
    return policy.input_index if policy.input_index is not None else np.arange(step_map.nu)


def run_bout(step_map: StepMap, policy: Policy, w: np.ndarray, x0: np.ndarray | None = None) -> BoutResult:
    """Iterate the closed loop over the disturbance rows ``w`` (one per step), in the engine's own loop."""
    x0 = policy.x_star if x0 is None else np.asarray(x0, float)
    index = _index(step_map, policy)
    steps, outcome, reason, work, speed = step_map.bout(
        x0, policy.x_star, policy.u_star, policy.K, policy.limits, index, w, u_base=policy.u_base
    )
    return BoutResult(steps, outcome, reason, work, speed)


@dataclass
class ToleranceResult:
    """Maximum tolerable disturbance of one pattern, with the search that found it."""

    pattern: int
    magnitude: float  # largest magnitude survived (0 if even the undisturbed bout fails)
    first_failure: float  # smallest magnitude found to fail (inf if none up to the cap)
    capped: bool  # no failure up to max_magnitude
    trials: list[tuple[float, BoutResult]]

    def graded(self, n_steps: int) -> float:
        """``magnitude`` plus the bracket's width (``first_failure - magnitude``) times the fraction of ``n_steps``
        the bout at ``first_failure`` lasted: a figure between the tolerance and the first failure that ranks two
        searches ending on the same bracket by how far their falling bout got (design.cmaes.cost = graded_h). The
        bisection quantizes ``magnitude`` (to ``bisection_tolerance``), so equal tolerances are common; this breaks
        their ties and moves no figure by more than that resolution. ``magnitude`` when no bout failed (capped) or
        the undisturbed bout did (a bracket of width 0)."""
        if self.capped or not np.isfinite(self.first_failure) or self.first_failure <= self.magnitude:
            return self.magnitude
        steps = next(b.steps for m, b in reversed(self.trials) if m == self.first_failure and not b.survived)
        return self.magnitude + (self.first_failure - self.magnitude) * min(steps, n_steps) / n_steps


def initial_magnitude(cfg, disturbance) -> float:
    """The tolerance search's first magnitude for this disturbance: ``cfg.initial_magnitude_by_disturbance``'s
    entry for it, else ``cfg.initial_magnitude``."""
    starts = cfg.initial_magnitude_by_disturbance or {}
    return float(starts.get(disturbance.name, cfg.initial_magnitude))


def growth_magnitudes(cfg, disturbance):
    """The magnitudes the tolerance search grows through before it bisects: ``initial_magnitude`` times ``cfg.growth``
    per step, up to ``cfg.max_magnitude``."""
    m = initial_magnitude(cfg, disturbance)
    while m <= cfg.max_magnitude:
        yield m
        m = m * cfg.growth


def largest_magnitude_tried(cfg, disturbance) -> float:
    """The figure of a search that met no fall (a lower bound): the last of ``growth_magnitudes``, the very floats the
    search tries, so it compares exactly."""
    return float(list(growth_magnitudes(cfg, disturbance))[-1])


def max_tolerable_disturbance(
    step_map: StepMap, policy: Policy, disturbance, cfg, pattern: int, undisturbed: BoutResult | None = None
) -> ToleranceResult:
    """Grow the magnitude by ``cfg.growth`` from ``initial_magnitude(cfg, disturbance)`` until a bout fails, then
    bisect the bracket ([0, start] when the first magnitude fails).

    Survival need not be monotonic in the magnitude; the result is the largest magnitude
    survived below the first failure found, which is how the study defines it. A start of
    ``cfg.initial_magnitude`` times a power of ``cfg.growth`` (2) tries the magnitudes the search from
    ``cfg.initial_magnitude`` tries from its first failure on: where survival is monotonic on them the
    result is the same, in fewer bouts (the smaller magnitudes are not walked; a start above the tolerance
    halves its way down to it, each of those bouts a fall). ``undisturbed``:
    this policy's bout at magnitude 0 from another pattern's search, used instead of walking it
    again when this pattern at magnitude 0 is no disturbance either (as every random one is).
    """
    unit = disturbance.unit_pattern(cfg.seed, pattern, cfg.n_steps)
    channels = step_map.robot.disturbance_names
    trials: list[tuple[float, BoutResult]] = []

    def survives(m: float, known: BoutResult | None = None) -> bool:
        W = disturbance_matrix(disturbance, channels, unit, m)
        result = known if known is not None and not W.any() else run_bout(step_map, policy, W)
        trials.append((m, result))
        return result.survived

    if not survives(0.0, undisturbed):
        return ToleranceResult(pattern, 0.0, 0.0, False, trials)
    lo, hi = 0.0, np.inf
    for m in growth_magnitudes(cfg, disturbance):
        if not survives(m):
            hi = m
            break
        lo = m
    if not np.isfinite(hi):
        return ToleranceResult(pattern, lo, np.inf, True, trials)
    # Bisect until (hi - lo) <= bisection_tolerance * hi. While lo is still 0 the relative width stays 1: a gain that
    # falls at every magnitude tried is searched down to 2^-60 of the start, where any magnitude it survives, however
    # small, is its tolerance (and CMA-ES's cost 1/h ranks it); one that survives none has h = 0.
    for _ in range(60):
        if hi - lo <= cfg.bisection_tolerance * hi:
            break
        mid = 0.5 * (lo + hi)
        if survives(mid):
            lo = mid
        else:
            hi = mid
    return ToleranceResult(pattern, lo, hi, False, trials)


def tolerance(step_map: StepMap, policy: Policy, disturbance, cfg, patterns=None) -> list[ToleranceResult]:
    """One search per pattern: the evaluation's own (``0 .. cfg.patterns - 1``) unless ``patterns`` names others."""
    indices = range(cfg.patterns) if patterns is None else patterns
    results: list[ToleranceResult] = []
    for k in indices:  # the undisturbed bout is walked once, not once per pattern
        results.append(
            max_tolerable_disturbance(
                step_map, policy, disturbance, cfg, k, results[0].trials[0][1] if results else None
            )
        )
    return results


# CMA-ES with design.cmaes.patterns = per_generation draws generation g's patterns from here on, far past any
# evaluation's or held-out index (a config with patterns + holdout_patterns this large is refused)
GENERATION_PATTERN_BASE = 1_000_000


def generation_patterns(generation: int, n: int) -> list[int]:
    """The pattern indices of one CMA-ES generation's new draw (common to its candidates)."""
    return [GENERATION_PATTERN_BASE + generation * n + k for k in range(n)]


def held_out_patterns(disturbance, cfg) -> list[int]:
    """The pattern indices a design never sees (for ``tolerance``): the ``cfg.holdout_patterns`` after the
    evaluation's own (CMA-ES and the evaluate stage use ``0 .. cfg.patterns - 1``); none for a deterministic probe."""
    return list(range(cfg.patterns, cfg.patterns + cfg.holdout_patterns)) if disturbance.random else []


def closed_loop_periods(step_map: StepMap, policy: Policy, W: np.ndarray) -> tuple[np.ndarray, float]:
    """Step periods (s) of the closed loop from x* over the disturbance rows ``W`` (one per step), as far as it
    walked, and the period of one undisturbed step from x* (NaN if even that fails). In the engine's own loop where
    it has one (the only one a per-input law has), else step by step."""
    if isinstance(step_map, RecordsSteps):
        args = (policy.x_star, policy.x_star, policy.u_star, policy.K, policy.limits, _index(step_map, policy))
        period = step_map.record_names.index("period")
        steps, _, _, nominal = step_map.bout_records(*args, np.zeros((1, W.shape[1])), policy.u_base)
        n, _, _, rec = step_map.bout_records(*args, W, policy.u_base)
        return rec[:n, period], (float(nominal[0, period]) if steps else float("nan"))
    index = _index(step_map, policy)
    lo, hi = input_limits(policy.limits, len(index))
    base = step_map.zero_input() if policy.u_base is None else policy.u_base

    def inputs(x):
        return closed_loop_input(x, policy.x_star, policy.u_star, policy.K, lo, hi, index, base)

    x = np.asarray(policy.x_star, float)
    _, first = step_map.step(x, inputs(x), step_map.zero_disturbance())
    periods = []
    for w in W:
        x, info = step_map.step(x, inputs(x), np.asarray(w, float))
        if not info.ok:
            break
        periods.append(info.period)
    return np.asarray(periods, float), (float(first.period) if first.ok else float("nan"))


def gait_sensitivity(step_map: StepMap, policy: Policy, n_steps: int = 20, step_down: float = 0.001) -> dict | None:
    """The gait sensitivity norm (Hobbelen and Wisse) of the closed loop and what it is made of: a single step down
    of ``step_down`` (m) at the first footfall, the step period as the gait indicator, the norm
    sqrt(sum_k ((T_k - T*) / step_down)^2) over ``n_steps`` steps (the study's: 20 steps after 0.001 m).

    Returns ``norm`` (s/m; NaN if a step fails), ``period_change_s`` (T_k - T* per step walked), ``first_term``
    ((T_0 - T*) / step_down: the disturbed step's own term, s/m) and ``norm_after_first`` (the norm over the
    steps after it, the recovery's share), or None if the robot has no ground-height channel. The first step
    starts at x*, so a law decided at its section walks it under u*: its term does not depend on the gain and
    bounds the norm from below (at a section just before the strike it is the strike's delay, about 1 / v_z with
    v_z the landing foot's downward speed). A law whose inputs are decided at several sections may act within the
    first step, on the disturbed landing, so there the first term is the gain's too."""
    names = step_map.robot.disturbance_names
    if "ground_height" not in names:
        return None
    W = np.zeros((n_steps, len(names)))
    W[0, names.index("ground_height")] = -step_down
    periods, nominal = closed_loop_periods(step_map, policy, W)
    walked = len(periods) == n_steps and np.isfinite(nominal)
    terms = (periods - nominal) / step_down
    return {
        "norm": float(np.sqrt(np.sum(terms**2))) if walked else float("nan"),
        "period_change_s": (periods - nominal).tolist(),
        "step_down_m": float(step_down),
        "n_steps": int(n_steps),
        "first_term": float(terms[0]) if walked else float("nan"),
        "norm_after_first": float(np.sqrt(np.sum(terms[1:] ** 2))) if walked else float("nan"),
    }


# an undisturbed closed loop whose step period strays further than this from the designed gait's has left it
# (integration error alone moves it by about 1e-6 s in our engines' bout settings)
LEFT_GAIT_S = 1e-4


def undisturbed_departure(step_map: StepMap, policy: Policy, n_steps: int) -> dict:
    """Whether the closed loop, undisturbed from x* for ``n_steps`` steps (the bout length), stays on the gait it was
    designed around: the largest change of the step period from the designed gait's, and at the end that between one
    step and the next (a period-2 gait, a limp, when the loop left the gait through a multiplier near -1). A loop that
    is not linearly stable leaves the gait from integration error alone, and what its tolerance measures is then the
    other gait's."""
    periods, nominal = closed_loop_periods(step_map, policy, np.zeros((n_steps, len(step_map.robot.disturbance_names))))
    walked = len(periods) > 0 and np.isfinite(nominal)
    change = float(np.max(np.abs(periods - nominal))) if walked else float("nan")
    return {
        "steps": int(len(periods)),
        "n_steps": int(n_steps),
        "max_period_change_s": change,
        "alternation_s": float(abs(periods[-1] - periods[-2])) if len(periods) > 1 else float("nan"),
        "left_gait": bool(not walked or change > LEFT_GAIT_S or len(periods) < n_steps),
    }


def departure_kind(d: dict | None) -> str:
    """``undisturbed_departure``'s finding in one word: 'keeps', 'leaves', 'period-2' (left for an alternating gait),
    'falls', or '-' for an artifact computed before it was recorded."""
    if not d:
        return "-"
    if d["steps"] < d["n_steps"] or not np.isfinite(d["max_period_change_s"]):
        return "falls"
    if not d["left_gait"]:
        return "keeps"
    return "period-2" if d["alternation_s"] > LEFT_GAIT_S else "leaves"


def capped_counts(summary: dict) -> dict[str, tuple[int, int]]:
    """Of an evaluate summary's tolerance searches, how many met no fall up to ``evaluation.max_magnitude`` (their
    figure the largest magnitude tried: a lower bound) and of how many, by where they ran (the evaluation's patterns,
    the held-out patterns, the seed's gains on them); only where some did. Summaries from before the flags were
    recorded give none."""
    where = (
        ("the evaluation's patterns", summary),
        ("held-out patterns", summary.get("held_out") or {}),
        ("held-out patterns, the seed's gains", summary.get("held_out_seed") or {}),
    )
    counts = {label: (int(sum(h.get("capped", []))), len(h.get("capped", []))) for label, h in where}
    return {label: kn for label, kn in counts.items() if kn[0]}


def capped_text(counts: dict[str, tuple[int, int]]) -> str:
    """``capped_counts`` in words: 'the evaluation's patterns: 1 of 1; held-out patterns: 20 of 20'."""
    return "; ".join(f"{label}: {k} of {n}" for label, (k, n) in counts.items())


def departure_text(d: dict | None) -> str:
    """``undisturbed_departure``'s finding in words."""
    kind = departure_kind(d)
    if kind == "-":
        return kind
    if kind == "keeps":
        return (
            f"keeps the designed gait over {d['n_steps']} steps (step period within {d['max_period_change_s']:.1e} s)"
        )
    if not np.isfinite(d["max_period_change_s"]):
        return f"falls undisturbed, in step {d['steps'] + 1}"
    limp = (
        f", successive steps {d['alternation_s']:.3g} s apart at the end (a period-2 gait)"
        if kind == "period-2"
        else ""
    )
    fell = f", falls in step {d['steps'] + 1}" if kind == "falls" else ""
    off = f"step period up to {d['max_period_change_s']:.3g} s off over {d['steps']} steps"
    return f"leaves the designed gait ({off}){limp}{fell}"


def floquet_multipliers(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Eigenvalues of the closed-loop step-to-step linear map A - B K, largest modulus first."""
    eig = np.linalg.eigvals(A - B @ K)
    return eig[np.argsort(-np.abs(eig))]


def inert_states(A: np.ndarray, B: np.ndarray, W: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Which section states never leave their fixed-point value in a bout that starts on the cycle: no input of
    the law, no disturbance and no state that does move feeds them (their rows of B and W are zero, and so are
    their entries of A in the columns of moving states). A gain on such a state does nothing, so a search over the
    gains finds no cost along it (CMA-ES's spread there is a random walk). Entries below ``rtol`` times the largest
    of [A B W] count as zero (finite differences leave round-off where the map has none)."""
    A, B, W = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, W))
    zero = rtol * max(np.abs(A).max(initial=0.0), np.abs(B).max(initial=0.0), np.abs(W).max(initial=0.0))
    moving = (np.abs(B) > zero).any(axis=1) | (np.abs(W) > zero).any(axis=1)
    while True:  # a state moves if a moving state feeds it; at most n passes
        fed = moving | (np.abs(A[:, moving]) > zero).any(axis=1)
        if (fed == moving).all():
            return ~moving
        moving = fed
