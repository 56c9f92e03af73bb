"""Fixed points of the step map (Newton) and its finite-difference linearization."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plants import StepInfo, StepMap


class LimitCycleError(RuntimeError):
    """The Newton search did not converge or the step map failed along the way."""


@dataclass
class FixedPoint:
    x: np.ndarray
    residual: float  # max |P(x) - x|
    iterations: int
    info: StepInfo  # the step from x (period, speed, work, ...)
    history: list[float]  # residual per iteration


def _step_ok(step_map: StepMap, x, u, w) -> tuple[np.ndarray, StepInfo]:
    x1, info = step_map.step(x, u, w)
    if not info.ok:
        raise LimitCycleError(
            f"the step map did not take a step ({info.outcome.value}: {info.reason}) from "
            f"x = {np.array2string(x, precision=6)}"
        )
    return x1, info


def jacobian(f, x0: np.ndarray, h) -> np.ndarray:
    """Central-difference Jacobian of ``f`` at ``x0`` with step ``h`` (a number, or one per coordinate)."""
    cols = []
    steps = np.broadcast_to(np.asarray(h, float), (len(x0),))
    for i in range(len(x0)):
        e = np.zeros_like(x0)
        e[i] = steps[i]
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * steps[i]))
    return np.column_stack(cols) if cols else np.zeros((len(f(x0)), 0))


def fixed_point(
    step_map: StepMap,
    x0: np.ndarray,
    u: np.ndarray,
    w: np.ndarray,
    tolerance: float,
    max_iterations: int,
    fd_step: float,
) -> FixedPoint:
    """Newton's method on P(x) - x = 0 with a central-difference Jacobian and a backtracking line search."""
    x = np.asarray(x0, float).copy()
    P = lambda z: _step_ok(step_map, z, u, w)[0]
    x1, info = _step_ok(step_map, x, u, w)
    r = x1 - x
    history = [float(np.max(np.abs(r)))]
    for it in range(1, max_iterations + 1):
        if history[-1] <= tolerance:
            return FixedPoint(x, history[-1], it - 1, info, history)
        J = jacobian(P, x, fd_step)
        dx = np.linalg.lstsq(J - np.eye(len(x)), -r, rcond=None)[0]
        alpha = 1.0
        while True:
            try:
                xn = x + alpha * dx
                x1n, infon = _step_ok(step_map, xn, u, w)
                rn = x1n - xn
                if np.max(np.abs(rn)) < history[-1] or alpha < 1e-3:
                    break
            except LimitCycleError:
                if alpha < 1e-3:
                    raise
            alpha *= 0.5
        x, r, info = xn, rn, infon
        history.append(float(np.max(np.abs(r))))
    if history[-1] <= tolerance:
        return FixedPoint(x, history[-1], max_iterations, info, history)
    raise LimitCycleError(
        f"Newton did not reach |P(x) - x| <= {tolerance:g} in {max_iterations} iterations "
        f"(residuals {', '.join(f'{h:.1e}' for h in history)}); try a better robot.params.x_guess"
    )


@dataclass
class Linearization:
    A: np.ndarray
    B: np.ndarray
    W: np.ndarray
    halving_change: float  # max relative change of [A B W] when the step is halved


def linearize(step_map: StepMap, x_star, u_star_full, input_index, h: float, input_scale=None) -> Linearization:
    """x_{n+1} - x* = A (x_n - x*) + B (u_n - u*) + W w_n by central differences (step h and h/2; the h/2 ones are
    returned, with their largest relative change from the h ones).

    The step of input j is h * input_scale[j] (default 1), of disturbance k h times the robot's
    ``disturbance_scale[k]`` (default 1): inputs in N m and rad, or impulses and heights, need
    steps of their own size for the differences to rise above the integrator's error.
    """
    w0 = step_map.zero_disturbance()
    u_scale = np.ones(len(input_index)) if input_scale is None else np.asarray(input_scale, float)
    scale = step_map.robot.disturbance_scale
    w_scale = np.ones(len(w0)) if scale is None else np.asarray(scale, float)

    def blocks(step):
        A = jacobian(lambda x: _step_ok(step_map, x, u_star_full, w0)[0], x_star, step)

        def with_u(du):
            u = u_star_full.copy()
            u[input_index] += du
            return _step_ok(step_map, x_star, u, w0)[0]

        B = jacobian(with_u, np.zeros(len(input_index)), step * u_scale)
        W = jacobian(lambda w: _step_ok(step_map, x_star, u_star_full, w)[0], w0, step * w_scale)
        return A, B, W

    A, B, W = blocks(h)
    A2, B2, W2 = blocks(h / 2)
    full, half = (
        np.hstack([A, B * u_scale, W * w_scale]),
        np.hstack([A2, B2 * u_scale, W2 * w_scale]),
    )  # in scaled units
    change = float(np.max(np.abs(full - half)) / max(np.max(np.abs(half)), 1e-300))
    return Linearization(A2, B2, W2, change)
