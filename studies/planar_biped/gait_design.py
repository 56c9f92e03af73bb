"""Gait optimization for virtual-constraint (HZD) robots: the nominal and the robust gaits.

The decision variables are z = [u, theta_dot-]: the gait's inputs u = [beta, theta_min,
theta_max] (the Bezier coefficients the gait keeps from step to step and the phase range
of the step, which sets its length; with ``phase_range: fixed`` the range stays the
starting gait's) and the phase rate just before the strike. On the design law
(input-output linearization, ``law = full``: the outputs stay zero along the step, so the
gait is the robot's zero dynamics) the end of a step at tau = 1 is fixed by u and that
rate (``robot.pre_impact_state``), so the post-impact state x0 is its impact map and the
gait is periodic when the step from x0 strikes again at tau = 1 with the same phase rate
(and the step starts at tau = 0, where the re-fitted outputs are zero): three equations
instead of the ten of P(x0) = x0 (which they imply; the full residual is reported). Every quantity comes from
simulating the step on the compiled engine
(``CompiledStepMap.trace``) with no torque clipping (the torque limit is a constraint).

Constraints (``design.gait`` in the config), all from the trace of the nominal step:

- periodic: the step from x0 starts at tau = 0 and strikes at tau = 1 with the phase rate it
  started from;
- peak motor torque (joint torque / gear ratio) at most the motor limit, per joint;
- vertical ground reaction at least ``min_normal_force``; friction use |F_x| / F_z at most
  ``friction``; the phase variable increases (theta rate at least ``min_phase_rate``);
- swing-foot clearance at mid-stance (tau = 0.5) at least ``clearance``; both knees bent
  at least ``min_knee_bend`` throughout; average speed at least ``min_speed``;
- swing-leg retraction (largest forward angle of the swing leg minus its angle at the
  strike) at least ``min_retraction``; dimensionless retraction rate at the strike
  (angular rate of the swing leg times sqrt(leg length / g)) at most ``max_retraction_rate``.

Cost: J0 = positive joint work per step / step length (J/m). The study writes J0 as the
integral of <motor torque, motor speed> over a step per distance; taken literally that is
the net work, which on a periodic gait only restates the impact loss, so the positive
work (no regeneration in the drives) is used: a choice, written down here and in the
report. Motor torque times motor speed is joint torque times joint speed (gearing cancels).

Robust gaits add sum_j w J_j over the ground heights d_j != 0 of ``robust_heights``: from
x0, a step ending at height d_j, then one step on ground at that new height; J_j is the
phase-synchronized deviation (dx' Q dx + du' R du, compared at equal tau with the nominal
step, the nominal's end values outside its range) averaged over each step's phase range,
weighted by (tau - tau+) / (tau- - tau+) in the scaled variant. Past tau = 1 the law holds its end posture, so its
torque changes branch there; the deviations read that switch with each branch on its own side
(``GaitProblem.phase_series``), so that a strike at tau = 1 does not make the cost jump. A perturbed step that
falls (typically: stalls after a step up) costs ``fall_penalty`` (1.1 - the phase it
reached) on top of its deviation so far: graded, so the optimizer can follow it out of a
falling gait.

Solved by SNOPT (default) or IPOPT through Drake's MathematicalProgram with central-difference gradients of
the simulated quantities (cached per z: the cost and the constraints share one
evaluation). The 2 n simulations of a gradient are independent and run on ``threads``
threads (the compiled step map releases the GIL; nine tenths of a gradient's time is in
it); the result does not depend on how many.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from plants.contract import StepTrace
from plants.planar_biped.robot import I_DEGREE, I_LAW, I_TORQUE_LIMIT, I_U, N_OUT

EQ_NAMES = ("start_at_tau_0", "strike_at_tau_1", "periodic_phase_rate")
GRID_NAMES = (
    "motor_torque_stance_knee",
    "motor_torque_stance_hip",
    "motor_torque_swing_hip",
    "motor_torque_swing_knee",
    "normal_force",
    "friction_use",
    "phase_rate",
    "knee_bend_stance",
    "knee_bend_swing",
)
SCALAR_NAMES = ("clearance_mid_stance", "speed", "retraction", "retraction_rate")


@dataclass
class GaitMetrics:
    """What the constraints and the cost read from one nominal step.

    Path quantities are read on a fixed grid of the phase tau (linear interpolation between
    trace samples), so that each constraint moves smoothly with the decision variables (a
    maximum over samples would switch between samples and kink the gradients).
    """

    ok: bool
    reason: str = ""
    x_next: np.ndarray | None = None
    J0: float = np.nan  # J/m
    period: float = np.nan
    step_length: float = np.nan
    speed: float = np.nan
    tau_start: float = np.nan
    tau_end: float = np.nan
    grid: np.ndarray | None = None  # (len(GRID_NAMES), n_grid): signed motor torques (N m), F_z (N), |F_x| / F_z,
    #                                 theta rate (rad/s), knee bends (rad)
    clearance: float = np.nan  # m, swing foot height at tau = 0.5
    retraction: float = np.nan  # rad
    retraction_rate: float = np.nan  # dimensionless
    impact_loss: float = np.nan  # J
    motor_torque: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))  # N m, peak per joint over the samples

    def inequalities(self) -> np.ndarray:
        return np.r_[self.grid.ravel(), self.clearance, self.speed, self.retraction, self.retraction_rate]


class GaitProblem:
    """The gait optimization of one virtual-constraint robot on the compiled engine.

    ``robot`` must expose ``phase(q)`` (the phase variable theta), ``tau(q, u)`` (the designed
    phase), ``step_tau(q, u)`` (the phase the law uses along a step from its start), ``knee_bend(q)``
    (stance, swing; rad), inputs ending in theta_min, theta_max, ``params.gear_ratio``,
    ``params.motor_torque_limit`` and the kernel layout of ``plants.planar_biped.robot``.
    """

    def __init__(self, step_map, cfg, robust: str = "none", threads: int = 1):
        if robust not in ("none", "scaled", "unscaled"):
            raise ValueError(f"robust must be none|scaled|unscaled, not {robust!r}")
        self.sm, self.robot, self.cfg, self.robust = step_map, step_map.robot, cfg, robust
        self.nb, self.nx = len(self.robot.input_names), self.robot.nx
        self.n = self.nb + 1
        self.evaluations = 0
        self.threads = int(threads)
        self._count_lock = threading.Lock()
        self._cache: dict[bytes, np.ndarray] = {}
        self._jac_cache: dict[bytes, np.ndarray] = {}
        nq = self.nx // 2
        self.Q = np.diag(np.r_[[cfg.Q_position] * nq, [cfg.Q_velocity] * nq])
        self.R = cfg.R_torque

    # ---- simulation -----------------------------------------------------------------------
    def kernel_params(self, u: np.ndarray, d: float) -> np.ndarray:
        p = self.robot.kernel_params(np.asarray(u, float), np.array([d]))
        p[I_LAW] = 1.0  # the design law: input-output linearization (the zero dynamics)
        p[I_TORQUE_LIMIT] = 1e9  # no clipping: the torque limit is a constraint
        return p

    def trace(self, x0, u, d: float = 0.0) -> StepTrace:
        with self._count_lock:
            self.evaluations += 1
        # no slip / lift-off falls in the design: its friction and normal-force constraints are smooth
        return self.sm.trace(x0, u, [d], dt=self.cfg.sample_interval, p=self.kernel_params(u, d), contact_check=False)

    def swing_angle(self, q: np.ndarray) -> float:
        """Swing leg (hip to swing foot) from the vertical, forward positive (rad)."""
        pts = np.empty((len(self.robot.guard_points), 3))
        self.sm.module.ss_points_into(np.ascontiguousarray(q, float), pts)
        return float(np.arctan2(pts[0, 0] - pts[1, 0], pts[1, 2] - pts[0, 2]))

    def swing_rate(self, x: np.ndarray, eps: float = 1e-6) -> float:
        """d/dt of swing_angle at state x: central difference of the geometry along v (exact to ~1e-10)."""
        q, v = x[: self.nx // 2], x[self.nx // 2 :]
        return (self.swing_angle(q + eps * v) - self.swing_angle(q - eps * v)) / (2 * eps)

    def grid(self) -> np.ndarray:
        """The phases of the path constraints: the midpoints of constraint_points equal cells of [0, 1].

        Not the ends: at the strike a trace's last interval can be arbitrarily short (the
        interpolation kinks), and with tau = 0 (the torque just after the impact) in the grid
        SNOPT did not find a feasible gait from our initial guess; the peak torque over every
        sample is reported beside the constraints.
        """
        n = self.cfg.constraint_points
        return (np.arange(n) + 0.5) / n

    def metrics(self, tr: StepTrace, u: np.ndarray) -> GaitMetrics:
        r, par = self.robot, self.robot.params
        if not tr.info.ok:
            return GaitMetrics(ok=False, reason=tr.info.reason or tr.info.outcome.value)
        q, v = tr.x[:, : self.nx // 2], tr.x[:, self.nx // 2 :]
        tau = r.tau(q, u)
        foot, hip = tr.points[:, 0, :], tr.points[:, 1, :]
        swing = np.arctan2(foot[:, 0] - hip[:, 0], hip[:, 2] - foot[:, 2])  # swing leg from the vertical, forward +
        rate = self.swing_rate(tr.x[-1])  # at the strike
        leg = par.length_thigh + par.length_shin
        fz = tr.grf[:, -1]
        knees = r.knee_bend(q)
        path = np.vstack(
            [tr.torque.T / par.gear_ratio, fz, np.abs(tr.grf[:, 0]) / np.maximum(fz, 1e-9), r.phase(v), *knees]
        )
        g = self.grid()
        grid = (
            np.array([np.interp(g, tau, row) for row in path])
            if np.all(np.diff(tau) > 0)
            else np.full((len(path), len(g)), -1e3)
        )  # a phase that does not increase fails the phase-rate rows
        return GaitMetrics(
            ok=True,
            x_next=tr.x_next,
            J0=float(tr.work[-1].sum() / tr.info.step_length),
            period=tr.info.period,
            step_length=tr.info.step_length,
            speed=tr.info.speed,
            tau_start=float(tau[0]),
            tau_end=float(tau[-1]),
            grid=grid,
            clearance=float(np.interp(0.5, tau, foot[:, 2])),
            retraction=float(swing.max() - swing[-1]),
            retraction_rate=float(rate * np.sqrt(leg / par.gravity)),
            impact_loss=tr.info.impact_loss,
            motor_torque=np.abs(tr.torque).max(axis=0) / par.gear_ratio,
        )

    def deviation(self, tr: StepTrace, reference, u: np.ndarray) -> float:
        """Phase-synchronized deviation of one step from the nominal step (both of gait u), averaged over its phase
        range; ``reference`` is the nominal as ``phase_series(nominal, u, keep_past=False)`` reads it (once per gait,
        in ``robust_cost``)."""
        tau_n, xn, un = reference
        tau, x, torque = self.phase_series(tr, u)
        dx = x - np.column_stack([np.interp(tau, tau_n, xn[:, i]) for i in range(self.nx)])
        du = torque - np.column_stack([np.interp(tau, tau_n, un[:, i]) for i in range(torque.shape[1])])
        dev = np.einsum("ki,ij,kj->k", dx, self.Q, dx) + self.R * np.sum(du * du, axis=1)
        span = tau[-1] - tau[0]
        if self.robust == "scaled":
            dev = dev * (tau - tau[0]) / span
        return float(np.trapezoid(dev, tau) / span)

    def phase_series(self, tr: StepTrace, u: np.ndarray, keep_past: bool = True):
        """(tau, x, torque) of a trace as the robust deviations read it.

        Past the designed range (tau > 1) the law holds its end posture and zeroes the desired rates
        (``plants.planar_biped.robot.control``), so its torque changes branch there. Where a sample interval holds
        tau = 1 its state there (interpolated) is put in twice, with the torque of each branch, so that a switch at
        the very end of a step weighs nothing and the deviations are continuous in the gait (read as sampled, a
        strike at tau = 1 carries either branch's torque as rounding puts it, and the cost jumps);
        ``keep_past=False`` (the nominal, whose end value the spec compares a step past its range with) ends the
        trace there, on the designed range's side."""
        nq = self.nx // 2
        tau = self.robot.step_tau(tr.x[:, :nq], u)
        past = np.flatnonzero(tau >= 1.0)
        if len(past) == 0 or past[0] == 0:  # nothing to split (or starts past it)
            return tau, tr.x, tr.torque
        k = past[0]  # tau[k - 1] < 1 <= tau[k]
        f = (1.0 - tau[k - 1]) / (tau[k] - tau[k - 1])
        row = (1.0 - f) * np.r_[tr.t[k - 1], tr.x[k - 1], tr.work[k - 1]] + f * np.r_[tr.t[k], tr.x[k], tr.work[k]]
        p = np.array(tr.p, float)
        o = I_U + N_OUT * (int(p[I_DEGREE]) - 1)  # this step's theta_min, theta_max (robot._phase_range)
        theta = float(self.robot.phase(row[1 : 1 + nq]))
        m = self.sm.module
        torques = []
        # the range stretched (shrunk) so that the state lies just inside (past) it: each branch's torque there
        for side in (1.0 - 1e-12, 1.0 + 1e-12)[: 2 if keep_past else 1]:
            q = p.copy()
            q[o + 1] = q[o] + (theta - q[o]) / side
            out = np.empty((1, m.NA + m.NB + 3 * m.NPTS))
            m.trace_quantities(row[None, :], q, out)
            torques.append(out[0, : tr.torque.shape[1]])
        x1 = row[1 : 1 + self.nx]
        if not keep_past:
            return np.r_[tau[:k], 1.0], np.vstack([tr.x[:k], x1]), np.vstack([tr.torque[:k], torques[0]])
        return (
            np.r_[tau[:k], 1.0, 1.0, tau[k:]],
            np.vstack([tr.x[:k], x1, x1, tr.x[k:]]),
            np.vstack([tr.torque[:k], torques[0], torques[1], tr.torque[k:]]),
        )

    # ---- the problem's vector: [cost, equalities, inequalities] --------------------------------
    def split(self, z: np.ndarray) -> tuple[np.ndarray, float]:
        return np.asarray(z[: self.nb], float), float(z[self.nb])

    def start_state(self, u: np.ndarray, theta_dot: float) -> np.ndarray:
        """x0: the impact map of the end of a step on the zero dynamics (tau = 1, phase rate theta_dot)."""
        return self.sm.impact(self.robot.pre_impact_state(u, theta_dot))[0]

    def initial_guess(self, u: np.ndarray, x_guess: np.ndarray) -> np.ndarray:
        """z0 from a gait's inputs u and a post-impact state near its orbit: the phase rate at its strike."""
        tr = self.trace(np.asarray(x_guess, float), u)
        if not tr.info.ok:
            raise ValueError(f"the initial gait does not take a step from the robot's x_guess: {tr.info.reason}")
        return np.r_[u, self.robot.phase(tr.x[-1, self.nx // 2 :])]

    def variable_bounds(self, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of z: the phase range's two entries (free: -theta_min, theta_max within phase_bounds;
        fixed: pinned at z0's), the rest unbounded."""
        lo, hi = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        i = self.nb - 2  # theta_min, theta_max: the last two inputs
        if self.cfg.phase_range == "fixed":
            lo[i : i + 2] = hi[i : i + 2] = z0[i : i + 2]
        else:
            a, b = self.cfg.phase_bounds
            lo[i : i + 2], hi[i : i + 2] = (-b, a), (-a, b)
        return lo, hi

    def vector(self, z: np.ndarray) -> np.ndarray:
        key = np.asarray(z, float).tobytes()
        if key in self._cache:
            return self._cache[key]
        u, thd = self.split(np.asarray(z, float))
        x0 = self.start_state(u, thd)
        tr = self.trace(x0, u)
        m = self.metrics(tr, u)
        if not m.ok or not np.all(np.isfinite(x0)):  # no step: infeasible everywhere, and costly
            n_ineq = len(GRID_NAMES) * self.cfg.constraint_points + len(SCALAR_NAMES)
            out = np.r_[
                self.cfg.fall_penalty,
                np.full(len(EQ_NAMES), self.cfg.fall_penalty),
                np.full(n_ineq, -self.cfg.fall_penalty),
            ]
        else:
            cost = m.J0 + self.robust_cost(x0, u, tr)
            thd_end = float(self.robot.phase(tr.x[-1, self.nx // 2 :]))
            out = np.r_[cost, m.tau_start, m.tau_end - 1.0, thd_end - thd, m.inequalities()]
        self._cache[key] = out
        return out

    def robust_cost(self, x0, u, nominal: StepTrace) -> float:
        if self.robust == "none":
            return 0.0
        reference = self.phase_series(nominal, u, keep_past=False)
        total = 0.0
        for d in self.cfg.robust_heights:
            total += self.robust_weight_of(self.perturbed_steps(x0, u, d), reference, u)
        return total

    def perturbed_steps(self, x0, u, d: float) -> list[StepTrace]:
        """From x0 a step ending at height d, then (if it made it) one step on ground at that height."""
        tr1 = self.trace(x0, u, d)
        return [tr1, self.trace(tr1.x_next, u, 0.0)] if tr1.info.ok else [tr1]

    def robust_weight_of(self, steps: list[StepTrace], reference, u: np.ndarray) -> float:
        """w (deviation of each step taken from ``reference``, the nominal as ``phase_series`` reads it); a step that
        falls adds fall_penalty (1 - tau reached),
        and a step never taken the full fall_penalty, so that the cost falls as a falling gait
        gets further (a flat penalty would give the optimizer nothing to follow)."""
        cost = 0.0
        for tr in steps:
            if tr.info.ok:
                cost += self.deviation(tr, reference, u)
            else:
                tau = self.robot.step_tau(tr.x[:, : self.nx // 2], u)
                cost += self.deviation(tr, reference, u) if len(tr.t) > 2 and tau[-1] > tau[0] else 0.0
                cost += self.cfg.fall_penalty * float(np.clip(1.0 - tau.max(), 0.0, 1.0) + 0.1)
        cost += self.cfg.fall_penalty * 1.1 * (2 - len(steps))
        return self.cfg.robust_weight * cost

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """Central differences of ``vector`` (the simulated quantities are strongly curved), every
        column, the pinned phase range's too: SNOPT's path depends on them (zeroed, the Nominal
        design ended elsewhere: J0 27.42 instead of 27.22 J/m)."""
        key = np.asarray(z, float).tobytes()
        if key in self._jac_cache:
            return self._jac_cache[key]
        z = np.asarray(z, float)
        f0 = self.vector(z)
        hs = self.cfg.fd_step * np.maximum(1.0, np.abs(z))
        points = []
        for i in range(self.n):
            e = z.copy()
            e[i] += hs[i]
            points.append(e.copy())
            e[i] -= 2 * hs[i]  # (z + h) - 2 h, not z - h: the designs in the store were made so, and an ulp
            points.append(e)  # in one difference moves SNOPT's path (Nominal: J0 27.227 instead of 27.221 J/m)
        if self.threads > 1:
            with ThreadPoolExecutor(self.threads) as pool:
                values = list(pool.map(self.vector, points))
        else:
            values = [self.vector(e) for e in points]
        J = np.empty((len(f0), self.n))
        for i in range(self.n):
            J[:, i] = (values[2 * i] - values[2 * i + 1]) / (2 * hs[i])
        self._jac_cache[key] = J
        return J

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of [equalities, inequalities]."""
        c, par, inf = self.cfg, self.robot.params, np.inf
        n, lim, knee = c.constraint_points, par.motor_torque_limit, np.deg2rad(c.min_knee_bend)
        rows = [(-lim, lim)] * 4 + [
            (c.min_normal_force, inf),
            (-inf, c.friction),
            (c.min_phase_rate, inf),
            (knee, inf),
            (knee, inf),
        ]
        ne = len(EQ_NAMES)
        lo = np.r_[
            np.zeros(ne),
            np.repeat([a for a, _ in rows], n),
            c.clearance,
            c.min_speed,
            np.deg2rad(c.min_retraction),
            -inf,
        ]
        hi = np.r_[np.zeros(ne), np.repeat([b for _, b in rows], n), inf, inf, inf, c.max_retraction_rate]
        return lo, hi

    def constraint_names(self) -> list[str]:
        grid = [f"{nm}@tau={t:.3f}" for nm in GRID_NAMES for t in self.grid()]
        return list(EQ_NAMES) + grid + list(SCALAR_NAMES)


@dataclass
class GaitSolution:
    u: np.ndarray  # the gait's inputs: beta, theta_min, theta_max
    x0: np.ndarray  # post-impact state of the gait
    theta_dot: float  # phase rate just before the strike (rad/s)
    periodicity: float  # max |P(x0) - x0| on the design law (implied by the two periodicity equations)
    cost: float
    J0: float
    metrics: GaitMetrics
    constraints: list[dict]  # name, value, lower, upper, violation
    max_violation: float
    solver: str
    status: str
    success: bool
    iterations: int
    evaluations: int
    seconds: float
    history: list[dict]


def solve_gait(problem: GaitProblem, u0: np.ndarray, x0: np.ndarray, log=print) -> GaitSolution:
    """Minimise the gait cost subject to its constraints with SNOPT or IPOPT (Drake's MathematicalProgram),
    from the gait u0 and a post-impact state x0 near its orbit."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
    from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

    cfg = problem.cfg
    z0 = problem.initial_guess(np.asarray(u0, float), x0)
    if not cfg.optimize:  # the gait as given: its cost and constraints, no solver
        t0 = time.perf_counter()
        return _solution(problem, z0, "not optimized (controller.nominal as given)", None, "none", t0, [], log)
    f_init = problem.vector(z0)
    scale = 1.0 / max(abs(f_init[0]), 1e-6) if np.isfinite(f_init[0]) else 1.0  # cost of order one at the start
    lo, hi = problem.bounds()
    n_con = len(lo)
    history: list[dict] = []
    t0 = time.perf_counter()

    def part(zz, sl, factor=1.0):
        if zz.dtype == object:  # AutoDiffXd: the solver wants gradients
            v = ExtractValue(zz).ravel()
            dv = ExtractGradient(zz)
            f, J = problem.vector(v)[sl], problem.jacobian(v)[sl]
            return InitializeAutoDiff(factor * f, factor * (J @ dv)).ravel()
        return factor * problem.vector(zz)[sl]

    def cost(zz):
        out = part(zz, slice(0, 1), scale)[0]
        v = ExtractValue(zz).ravel() if zz.dtype == object else zz
        f = problem.vector(v)
        viol = _violation(f[1:], lo, hi)
        if not history or abs(history[-1]["cost"] - f[0]) > 0 or history[-1]["max_violation"] != viol:
            history.append(
                {
                    "evaluation": problem.evaluations,
                    "seconds": time.perf_counter() - t0,
                    "cost": float(f[0]),
                    "max_violation": viol,
                }
            )
        return out

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(problem.n, "z")
    prog.AddCost(cost, vars=z)
    zlo, zhi = problem.variable_bounds(z0)
    bounded = np.isfinite(zlo)
    if bounded.any():
        prog.AddBoundingBoxConstraint(zlo[bounded], zhi[bounded], z[bounded])
    prog.AddConstraint(lambda zz: part(zz, slice(1, 1 + n_con)), lo, hi, vars=z)
    options = SolverOptions()
    if cfg.solver == "snopt":
        solver = SnoptSolver()
        settings = (
            ("Major iterations limit", int(cfg.max_iterations)),
            ("Major optimality tolerance", float(cfg.tolerance)),
            ("Major feasibility tolerance", float(cfg.constraint_tolerance)),
            ("Iterations limit", 100000),
        )
    else:
        solver = IpoptSolver()
        settings = (
            ("max_iter", int(cfg.max_iterations)),
            ("tol", float(cfg.tolerance)),
            ("constr_viol_tol", float(cfg.constraint_tolerance)),
            ("acceptable_tol", 10 * float(cfg.tolerance)),
            ("acceptable_constr_viol_tol", float(cfg.constraint_tolerance)),
            ("print_level", 0),
            ("hessian_approximation", "limited-memory"),
            ("nlp_scaling_method", "gradient-based"),
        )
    if not solver.available() or not solver.enabled():
        raise RuntimeError(f"design.gait.solver={cfg.solver}: the solver is not available in this Drake build")
    for k, v in settings:
        options.SetOption(solver.solver_id(), k, v)
    result = solver.Solve(prog, z0, options)
    zs = result.GetSolution(z)
    status = str(result.get_solution_result()).split(".")[-1]
    details = result.get_solver_details()
    if cfg.solver == "snopt":  # SNOPT's own exit code says more than Drake's summary of it
        info = int(details.info)
        status += f" (SNOPT info {info}: {_SNOPT_INFO.get(info, 'see the SNOPT manual')})"
    else:
        status += f" (IPOPT status {int(details.status)})"
    return _solution(
        problem,
        zs,
        status,
        bool(result.is_success()),
        f"{cfg.solver.upper()} (Drake MathematicalProgram)",
        t0,
        history,
        log,
    )


def _solution(
    problem: GaitProblem,
    zs: np.ndarray,
    status: str,
    solved: bool | None,
    solver: str,
    t0: float,
    history: list[dict],
    log,
) -> GaitSolution:
    """The gait at z: its step, cost and every constraint's value (solved: the solver's verdict, None without one)."""
    cfg = problem.cfg
    lo, hi = problem.bounds()
    f = problem.vector(zs)
    viol = _violation(f[1:], lo, hi)
    u, thd = problem.split(zs)
    xs = problem.start_state(u, thd)
    tr = problem.trace(xs, u)
    m = problem.metrics(tr, u)
    periodicity = float(np.max(np.abs(tr.x_next - xs))) if tr.info.ok else float("inf")
    names = problem.constraint_names()
    cons = [
        {
            "name": nm,
            "value": float(val),
            "lower": float(a),
            "upper": float(b),
            "violation": float(max(a - val, val - b, 0.0)),
        }
        for nm, val, a, b in zip(names, f[1:], lo, hi)
    ]
    sol = GaitSolution(
        u=u,
        x0=xs,
        theta_dot=thd,
        periodicity=periodicity,
        cost=float(f[0]),
        J0=m.J0,
        metrics=m,
        constraints=cons,
        max_violation=viol,
        solver=solver,
        status=status,
        success=bool(solved) or viol <= cfg.constraint_tolerance,
        iterations=-1,
        evaluations=problem.evaluations,
        seconds=time.perf_counter() - t0,
        history=history,
    )
    log(
        f"gait design ({problem.robust}): {status}, cost {sol.cost:.4g}, J0 {sol.J0:.4g} J/m, max constraint "
        f"violation {viol:.2e}, |P(x0) - x0| {periodicity:.1e}, {problem.evaluations} simulated steps in "
        f"{sol.seconds:.1f} s"
    )
    return sol


_SNOPT_INFO = {
    1: "optimality conditions satisfied",
    3: "requested accuracy could not be achieved",
    13: "nonlinear infeasibilities minimized",
    31: "iteration limit reached",
    32: "major iteration limit reached",
    41: "current point cannot be improved",
    42: "singular basis",
    43: "cannot satisfy the general constraints",
    44: "ill-conditioned null-space basis",
}


def unmet_constraints(table, tolerance: float) -> list[dict]:
    """The constraints a gait design's table (one row per constraint: name, value, lower, upper, violation) misses by
    more than ``tolerance`` (``design.gait.constraint_tolerance``), worst first: empty when the design is feasible."""
    rows = [r for r in table.to_dict("records") if r["violation"] > tolerance]
    return sorted(rows, key=lambda r: -r["violation"])


def describe_unmet(unmet: list[dict], limit: int = 3) -> str:
    """'friction_use@tau=0.988 = 1.206 (at most 0.6, off by 0.61); ...': the worst ``limit`` of
    ``unmet_constraints``."""

    def bound(r):
        if r["lower"] == r["upper"]:
            return f"= {r['lower']:.4g}"
        return f"at most {r['upper']:.4g}" if r["value"] > r["upper"] else f"at least {r['lower']:.4g}"

    text = "; ".join(f"{r['name']} = {r['value']:.4g} ({bound(r)}, off by {r['violation']:.2g})" for r in unmet[:limit])
    return text + (f"; and {len(unmet) - limit} more" if len(unmet) > limit else "")


def unmet_text(table, gait_cfg) -> str:
    """``describe_unmet`` of the constraints a gait design's table misses by more than design.gait
    (``gait_cfg``)'s constraint_tolerance: "" when the gait is within them."""
    return describe_unmet(unmet_constraints(table, gait_cfg.constraint_tolerance))


def _violation(g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    if not np.all(np.isfinite(g)):
        return float("inf")
    return float(max(0.0, np.max(lo - g), np.max(g - hi)))
