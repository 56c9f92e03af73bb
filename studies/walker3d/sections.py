"""Each input decided at its own time (controller.section = per_input): the walker study's two-section law.

The study's all-inputs law decides step length and width at mid-stance and the ankle's roll law and
push-off just after heel strike. A step is then two half steps with a decision before each:

    x_s  = A1 x_m + B1 u_in_force + W1 w          mid-stance -> the strike (before the impact)
    x_m' = A2 x_s + B2 u_in_force + W2 w          the strike -> the next mid-stance

where the inputs in force in the first half are the mid-stance decision and the strike decision of
the step before, in the second half both of this step's. The state at each decision is therefore
the section state with the inputs decided at the other section, which the controller holds:
z_a = [x_m, c_s] at mid-stance, z_b = [x_s, c_m] at the strike (robot.per_input_state stacks both).
The LQR gain of this period-2 system comes from its periodic Riccati equation; the closed loop's
Floquet multipliers are the eigenvalues of the product of the two halves' closed-loop maps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.limit_cycle import Linearization, linearize


class HalfStepMap:
    """A step map view of a per-input step map's half steps (for ``linearize``): mid-stance <-> strike."""

    def __init__(self, step_map):
        self.step_map, self.robot = step_map, step_map.robot

    def zero_disturbance(self):
        return self.step_map.zero_disturbance()

    def step(self, x, u, w):
        return self.step_map.half_step(x, u, w)


@dataclass
class TwoSectionModel:
    """The period-2 linear model of a per-input law: z_b = Fa z_a + Ga u_a, z_a' = Fb z_b + Gb u_b."""

    Fa: np.ndarray
    Ga: np.ndarray
    Fb: np.ndarray
    Gb: np.ndarray
    mid_rows: np.ndarray  # the controller's inputs decided at mid-stance (rows of K)
    strike_rows: np.ndarray  # ... and at the strike
    n_a: int  # len(z_a): K's first n_a columns are the mid-stance law's, the rest the strike law's


def layout(robot, input_index) -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
    """(controller rows decided at mid-stance, at the strike, the robot's strike group, its mid group)."""
    strike, mid = robot.input_groups()
    index = list(input_index)
    at_strike = np.array([i in strike for i in index], bool)
    return np.flatnonzero(~at_strike), np.flatnonzero(at_strike), strike, mid


def half_linearizations(step_map, x_star, u_full, input_index, h, input_scale) -> tuple[Linearization, Linearization]:
    """Each half step's A, B (the controller's inputs in force), W at the fixed point x_star (robot.per_input_state)."""
    nm = len(step_map.robot.midstance_state_names)
    ngs = len(step_map.robot.input_groups()[0])
    ns = len(step_map.robot.strike_state_names)
    half = HalfStepMap(step_map)
    x_star = np.asarray(x_star, float)
    a = linearize(half, x_star[:nm], u_full, input_index, h, input_scale)
    b = linearize(half, x_star[nm + ngs : nm + ngs + ns], u_full, input_index, h, input_scale)
    return a, b


def model(robot, input_index, A1, B1, A2, B2) -> TwoSectionModel:
    """The period-2 model of the halves (B1, B2 over the controller's inputs)."""
    mid_rows, strike_rows, strike, mid = layout(robot, input_index)
    index = list(input_index)
    ns, nm = A1.shape
    ngs, ngm = len(strike), len(mid)
    # held inputs the controller does not drive stay at u*: their columns are zero
    C1 = np.zeros((ns, ngs))  # effect on x_s of the strike inputs in force (held) in the first half
    for j in strike_rows:
        C1[:, strike.index(index[j])] = B1[:, j]
    C2 = np.zeros((nm, ngm))  # effect on x_m' of the mid-stance inputs in force (held) in the second half
    for j in mid_rows:
        C2[:, mid.index(index[j])] = B2[:, j]
    Em = np.zeros((ngm, len(mid_rows)))
    for c, j in enumerate(mid_rows):
        Em[mid.index(index[j]), c] = 1.0
    Es = np.zeros((ngs, len(strike_rows)))
    for c, j in enumerate(strike_rows):
        Es[strike.index(index[j]), c] = 1.0
    Fa = np.block([[A1, C1], [np.zeros((ngm, nm + ngs))]])
    Ga = np.vstack([B1[:, mid_rows], Em])
    Fb = np.block([[A2, C2], [np.zeros((ngs, ns + ngm))]])
    Gb = np.vstack([B2[:, strike_rows], Es])
    return TwoSectionModel(Fa, Ga, Fb, Gb, mid_rows, strike_rows, nm + ngs)


def lifted(robot, input_index, A1, B1, W1, A2, B2, W2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The whole step on the per-input state with the inputs open loop (what MultiPhaseStepMap.step does on section
    per_input): z' = A z + B u + W w, u all of the controller's inputs (mid-stance ones from the start, strike ones
    from the strike on)."""
    m = model(robot, input_index, A1, B1, A2, B2)
    nu = B1.shape[1]
    ns, nm = A1.shape
    na, nb = m.Fa.shape[1], m.Fb.shape[1]
    n = na + nb
    A, B, W = np.zeros((n, n)), np.zeros((n, nu)), np.zeros((n, W1.shape[1]))
    # z_b = Fa z_a + Ga u_m; z_a' = Fb z_b + Gb u_s
    A[na:, :na] = m.Fa
    B[na:, m.mid_rows] = m.Ga
    A[:na, :na] = m.Fb @ m.Fa
    B[:na, m.mid_rows] = m.Fb @ m.Ga
    B[:na, m.strike_rows] = m.Gb
    W[na : na + ns] = W1
    W[:nm] = A2 @ W1 + W2
    return A, B, W


def periodic_lqr(
    m: TwoSectionModel, Q: np.ndarray, R: np.ndarray, max_iterations: int = 100_000, tolerance: float = 1e-13
) -> np.ndarray:
    """K (controller inputs x per-input state) minimizing sum z_a'Q_a z_a + u_a'R_a u_a + z_b'Q_b z_b + u_b'R_b u_b
    (Q, R: diagonals over the per-input state and the controller's inputs), by the periodic Riccati recursion
    run backwards to its fixed point."""
    Q, R = np.asarray(Q, float), np.asarray(R, float)
    Qa, Qb = np.diag(Q[: m.n_a]), np.diag(Q[m.n_a :])
    Ra, Rb = np.diag(R[m.mid_rows]), np.diag(R[m.strike_rows])

    def gain(Rs, G, P, F):
        if G.shape[1] == 0:
            return np.zeros((0, F.shape[1]))
        return np.linalg.solve(Rs + G.T @ P @ G, G.T @ P @ F)

    Pa = Qa.copy()
    for _ in range(max_iterations):
        Kb = gain(Rb, m.Gb, Pa, m.Fb)
        Pb = Qb + m.Fb.T @ Pa @ (m.Fb - m.Gb @ Kb)
        Ka = gain(Ra, m.Ga, Pb, m.Fa)
        Pa_next = Qa + m.Fa.T @ Pb @ (m.Fa - m.Ga @ Ka)
        Pa_next = 0.5 * (Pa_next + Pa_next.T)
        change = np.max(np.abs(Pa_next - Pa)) / max(np.max(np.abs(Pa_next)), 1e-300)
        Pa = Pa_next
        if change < tolerance:
            break
    else:
        raise RuntimeError(
            f"the periodic Riccati recursion did not converge in {max_iterations} iterations "
            f"(relative change {change:.1e}): is the per-input system stabilizable?"
        )
    K = np.zeros((len(R), m.n_a + m.Fb.shape[1]))
    K[m.mid_rows, : m.n_a] = Ka
    K[m.strike_rows, m.n_a :] = Kb
    return K


def mask(robot, input_index) -> np.ndarray:
    """K's entries a per-input law has: the mid-stance rows on z_a = [x_m, c_s], the strike rows on z_b = [x_s, c_m]."""
    mid_rows, strike_rows, strike, _ = layout(robot, input_index)
    n_a, n = len(robot.midstance_state_names) + len(strike), len(robot.per_input_state_names)
    out = np.zeros((len(input_index), n), bool)
    out[np.ix_(mid_rows, np.arange(n_a))] = True
    out[np.ix_(strike_rows, np.arange(n_a, n))] = True
    return out


def closed_loop_multipliers(m: TwoSectionModel, K: np.ndarray) -> np.ndarray:
    """Eigenvalues of the closed loop over a whole step (z_a to z_a), largest modulus first."""
    Ka, Kb = K[m.mid_rows, : m.n_a], K[m.strike_rows, m.n_a :]
    M = (m.Fb - m.Gb @ Kb) @ (m.Fa - m.Ga @ Ka)
    eig = np.linalg.eigvals(M)
    return eig[np.argsort(-np.abs(eig))]


class PerInputSections:
    """The section law of ``controller.section = per_input`` (``pipeline.sections.SectionLaw``): each half step
    linearized, the whole step composed from them, LQR by the periodic Riccati equation, the closed loop's
    multipliers over a whole step, and K's structure (each input on the state where it is decided)."""

    def linearize(self, step_map, x_star, u_full, input_index, h, input_scale):
        r = step_map.robot
        a, b = half_linearizations(step_map, x_star, u_full, input_index, h, input_scale)
        lin = Linearization(
            *lifted(r, input_index, a.A, a.B, a.W, b.A, b.B, b.W), max(a.halving_change, b.halving_change)
        )
        mid, strike = list(r.midstance_state_names), [f"strike_{n}" for n in r.strike_state_names]
        inputs = [r.input_names[i] for i in input_index]
        dists = list(r.disturbance_names)
        return lin, [
            ("A1", a.A, strike, mid),
            ("B1", a.B, strike, inputs),
            ("W1", a.W, strike, dists),
            ("A2", b.A, mid, strike),
            ("B2", b.B, mid, inputs),
            ("W2", b.W, mid, dists),
        ]

    @staticmethod
    def _model(robot, input_index, lin) -> TwoSectionModel:
        return model(robot, input_index, lin.matrix("A1"), lin.matrix("B1"), lin.matrix("A2"), lin.matrix("B2"))

    def gain(self, robot, input_index, lin, Q, R):
        return periodic_lqr(self._model(robot, input_index, lin), Q, R)

    def multipliers(self, robot, input_index, lin, K):
        return closed_loop_multipliers(self._model(robot, input_index, lin), K)

    def mask(self, robot, input_index):
        return mask(robot, input_index)
