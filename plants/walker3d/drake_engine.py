"""The walker's reference engine: a step of several contact phases on Drake's Simulator.

Drake's Simulator integrates a LeafSystem whose derivatives come from the robot's
MultibodyPlants evaluated in double precision (mass matrix, bias, gravity, the constraint
points' Jacobians and Jdot v), with the phase's constrained equations solved by NumPy;
every guard is a witness function that isolates its crossing; every transition (heel rise,
strike, toe-off, ...) is applied in Python between simulations. The robot's kernels (control,
guards, the strike's coordinates) are the same plain functions the compiled engine compiles.
Nothing here is generated or compiled: it is the independent check of ``plants.walker3d.engine`` (parity tests).
"""

from __future__ import annotations

import numpy as np

from ..contract import Outcome, StepInfo, StepMap
from ..engines.drake import GuardedSimulation
from ..engines.settings import DrakeEngineSettings

DS, SS1, SS2 = 0, 1, 2
A_END, A_STRIKE, A_TO_SS2, A_TO_SS1, A_HEEL_DOWN, A_FALL, A_PASSED, A_CLEARS = 0, 1, 2, 3, 4, 5, 6, 7


class MultiPhasePlantModel:
    """The phases' constrained dynamics, forces and the strike, through Drake's double plants."""

    def __init__(self, robot):
        from . import model as wm
        from .engine import _actions

        self.robot, self.wm = robot, wm
        self.dyn, self.kin = robot.build_plant(False), robot.build_plant(True)
        self.dctx, self.kctx = self.dyn.CreateDefaultContext(), self.kin.CreateDefaultContext()
        pts = robot.points
        frames = lambda plant, ps: [
            (plant.GetBodyByName(p.body).body_frame(), np.array(p.offset, float).reshape(3, 1)) for p in ps
        ]
        self.dyn_frames = frames(self.dyn, pts[3:])
        self.kin_frames = frames(self.kin, pts[:3])
        self.mass_frames = frames(self.dyn, [pts[k] for k in wm.MASS_POINTS])
        self.masses = wm.mass_of_points(robot.params)
        self.mirror = [wm.MASS_POINTS.index(wm.MIRROR_MASS[k]) for k in wm.MASS_POINTS]
        self.nq, self.nvd, self.na = self.kin.num_positions(), self.dyn.num_velocities(), len(robot.act)
        self.act = list(robot.act)
        self.actions = _actions(robot)
        from .engine import ACTIVATIONS

        self.activation = [ACTIVATIONS[robot.activation.get(g.name, "always")] for g in robot.guards_spec]
        self.active = np.array(robot.active, bool)
        self.is_fall = [g.kind == "fall" for g in robot.guards_spec]
        self.gravity = robot.params.gravity

    # ---- plant evaluations ------------------------------------------------------------------
    def _dyn(self, q, v=None):
        self.dyn.SetPositions(self.dctx, q[: self.nvd])
        if v is not None:
            self.dyn.SetVelocities(self.dctx, v[: self.nvd])

    def mass_and_forces(self, q, v):
        self._dyn(q, v)
        M = self.dyn.CalcMassMatrix(self.dctx)
        f = self.dyn.CalcGravityGeneralizedForces(self.dctx) - self.dyn.CalcBiasTerm(self.dctx)
        return M, f

    def dyn_points(self, q):
        self._dyn(q)
        w = self.dyn.world_frame()
        return np.array([self.dyn.CalcPointsPositions(self.dctx, f, p, w)[:, 0] for f, p in self.dyn_frames])

    def _jac(self, plant, ctx, frames):
        from pydrake.multibody.tree import JacobianWrtVariable

        w = plant.world_frame()
        return np.vstack(
            [plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, f, p, w, w) for f, p in frames]
        )

    def _bias(self, plant, ctx, frames):
        from pydrake.multibody.tree import JacobianWrtVariable

        w = plant.world_frame()
        return np.concatenate(
            [plant.CalcBiasTranslationalAcceleration(ctx, JacobianWrtVariable.kV, f, p, w, w)[:, 0] for f, p in frames]
        )

    def mass_jacobians(self, q):
        self._dyn(q)
        return self._jac(self.dyn, self.dctx, self.mass_frames)

    def constraint_rows(self, mode, q, v):
        """(J_c over all coordinates, Jdot v of the rows, positions of the rows) of the phase's constraints."""
        cons = self.robot.constraints[mode]
        if not cons:
            return np.zeros((0, self.nq)), np.zeros(0), np.zeros(0)
        self.kin.SetPositions(self.kctx, q)
        self.kin.SetVelocities(self.kctx, v)
        J = self._jac(self.kin, self.kctx, self.kin_frames)
        b = self._bias(self.kin, self.kctx, self.kin_frames)
        w = self.kin.world_frame()
        P = np.concatenate([self.kin.CalcPointsPositions(self.kctx, f, p, w)[:, 0] for f, p in self.kin_frames])
        rows = lambda X: np.array([X[a] - (X[c] if c >= 0 else 0.0) for a, c in cons])
        return rows(J), rows(b), rows(P)

    # ---- the phases ------------------------------------------------------------------------
    def accel(self, t, y, p, mode):
        """(accelerations (NQ), [multipliers (4), generalized force on each coordinate (NQ)], efforts)."""
        nq, nvd = self.nq, self.nvd
        q, v = y[:nq].copy(), y[nq : 2 * nq].copy()
        M6, f6 = self.mass_and_forces(q, v)
        M = np.zeros((nq, nq))
        M[:nvd, :nvd] = M6
        f = np.zeros(nq)
        f[:nvd] = f6
        tau = np.zeros(self.na)
        self.robot.control(t, q, v, p, mode, tau)
        f[self.act] += tau
        F = list(self.robot.free[mode])
        Jc, bc, Pc = self.constraint_rows(mode, q, v)
        nc = len(bc)
        rhs_c = -bc
        stab = self.robot.params.constraint_stabilization
        if nc and stab > 0.0:
            from .robot import I_TOE

            rhs_c = rhs_c - 2.0 * stab * (Jc @ v) - stab * stab * (Pc - p[I_TOE : I_TOE + nc])
        A = np.block([[M[np.ix_(F, F)], -Jc[:, F].T], [Jc[:, F], np.zeros((nc, nc))]])
        sol = np.linalg.solve(A, np.concatenate([f[F], rhs_c]))
        acc = np.zeros(nq)
        acc[F] = sol[: len(F)]
        lam = np.zeros(4 + nq)
        lam[:nc] = sol[len(F) :]
        lam[4:] = M @ acc - f - Jc.T @ lam[:nc]
        return acc, lam, tau

    def guard_values(self, t, y, p, mode):
        nq = self.nq
        acc, lam, tau = self.accel(t, y, p, mode)
        q, v = y[:nq].copy(), y[nq : 2 * nq].copy()
        P = self.dyn_points(q)
        self._dyn(q, v)
        Jm = self._jac(self.dyn, self.dctx, self.mass_frames)
        bm = self._bias(self.dyn, self.dctx, self.mass_frames)
        a = (Jm @ acc[: self.nvd] + bm).reshape(-1, 3)
        F = self.masses @ a
        F[2] += self.masses.sum() * self.gravity
        g = np.empty(len(self.robot.guards_spec))
        self.robot.guards(mode, q, v, P, lam, F, tau, p, g)
        return g

    def is_active(self, mode, k, struck, passed, cleared):
        """As engine_loop._is_active."""
        if not self.active[mode, k]:
            return False
        a = self.activation[k]
        return {
            0: True,
            1: struck,
            2: cleared and not struck,
            3: not (passed or struck),
            4: passed and not (cleared or struck),
        }[a]

    def impulse(self, mode, qn, pm):
        """Post-impact velocities (NQ) in ``mode`` at qn for generalized momentum pm (NVD), and the impulses."""
        nq, nvd = self.nq, self.nvd
        M6, _ = self.mass_and_forces(qn, np.zeros(nq))
        M = np.zeros((nq, nq))
        M[:nvd, :nvd] = M6
        pfull = np.zeros(nq)
        pfull[:nvd] = pm
        F = list(self.robot.free[mode])
        Jc, _, _ = self.constraint_rows(mode, qn, np.zeros(nq))
        nc = Jc.shape[0]
        A = np.block([[M[np.ix_(F, F)], -Jc[:, F].T], [Jc[:, F], np.zeros((nc, nc))]])
        sol = np.linalg.solve(A, np.concatenate([pfull[F], np.zeros(nc)]))
        v = np.zeros(nq)
        v[F] = sol[: len(F)]
        return v, sol[len(F) :]

    def kinetic(self, q, v):
        M6, _ = self.mass_and_forces(q, v)
        return 0.5 * v[: self.nvd] @ M6 @ v[: self.nvd]

    def strike(self, y, p, hold_trailing=True):
        """The strike: the new tree's [q, v], the phase after it, the kinetic energy lost."""
        from .robot import I_IMPULSE, I_PUSH_AT_TOE_OFF

        nq, nvd = self.nq, self.nvd
        q, v = y[:nq].copy(), y[nq : 2 * nq].copy()
        P = self.dyn_points(q)
        J_old = self.mass_jacobians(q)
        ke0 = self.kinetic(q, v)
        qn, T = np.zeros(nq), np.zeros((3, 3))
        self.robot.strike_coordinates(q, P, p, qn, T)
        J_new = self.mass_jacobians(qn)
        Pn = self.dyn_points(qn)
        vel = (J_old @ v[:nvd]).reshape(-1, 3)
        pm = np.zeros(nvd)
        for k in range(len(self.masses)):
            pm += self.masses[k] * J_new[3 * self.mirror[k] : 3 * self.mirror[k] + 3].T @ (T @ vel[k])
        if p[I_PUSH_AT_TOE_OFF] == 0.0:
            pm += self.lateral_impulse(p[I_IMPULSE], Pn, J_new)
        mode = DS if hold_trailing else SS1
        vn, _ = self.impulse(mode, qn, pm)
        return np.concatenate([qn, vn]), mode, ke0 - self.kinetic(qn, vn)

    def lateral_impulse(self, imp, P, J):
        """The generalized impulse of imp (N s) on the pelvis along its axis (toward its left)."""
        if imp == 0.0:
            return np.zeros(self.nvd)
        pr, pl = self.wm.MASS_POINTS[0] - 3, self.wm.MASS_POINTS[1] - 3
        e = P[pl] - P[pr]
        return imp * 0.5 * (J[0:3] + J[3:6]).T @ (e / np.linalg.norm(e))

    def lateral_push(self, y, imp):
        """The lateral impulse in single support (foot flat) at y: the new [q, v]."""
        nq = self.nq
        q, v = y[:nq].copy(), y[nq : 2 * nq].copy()
        M6, _ = self.mass_and_forces(q, v)
        pm = M6 @ v[: self.nvd] + self.lateral_impulse(imp, self.dyn_points(q), self.mass_jacobians(q))
        vn, _ = self.impulse(SS1, q, pm)
        return np.concatenate([q, vn])

    def heel_down(self, y):
        nq = self.nq
        q, v = y[:nq].copy(), y[nq : 2 * nq].copy()
        M6, _ = self.mass_and_forces(q, v)
        q[0] = 0.0
        vn, _ = self.impulse(SS1, q, M6 @ v[: self.nvd])
        return np.concatenate([q, vn])


def _make_system(model: MultiPhasePlantModel, n_params: int):
    from pydrake.systems.framework import BasicVector, LeafSystem, WitnessFunctionDirection

    robot = model.robot
    ny = 2 * model.nq + 2 * model.na

    class MultiPhaseWalker(LeafSystem):
        """Continuous state y = [q, v, positive work, net work]; parameter p (with the phase in it)."""

        def __init__(self):
            super().__init__()
            self.DeclareContinuousState(ny)
            self.DeclareNumericParameter(BasicVector(np.zeros(n_params)))
            self.flags = {"struck": False, "passed": False, "cleared": False}
            self._memo = None
            self._witnesses = [
                self.MakeWitnessFunction(
                    g.name,
                    WitnessFunctionDirection.kPositiveThenNonPositive,
                    lambda ctx, i=i: self.guard_values(ctx)[i],
                )
                for i, g in enumerate(robot.guards_spec)
            ]

        def _p(self, ctx):
            return np.array(ctx.get_numeric_parameter(0).get_value())

        def guard_values(self, ctx):
            """All guards at the context (memoized: Drake asks each witness function separately)."""
            from .robot import I_MODE

            p = self._p(ctx)
            y = ctx.get_continuous_state_vector().CopyToVector()
            f = self.flags
            key = (ctx.get_time(), y.tobytes(), p.tobytes(), f["struck"], f["passed"], f["cleared"])
            if self._memo is not None and self._memo[0] == key:
                return self._memo[1]
            mode = int(p[I_MODE])
            g = model.guard_values(ctx.get_time(), y, p, mode)
            for k in range(len(g)):  # an inactive guard never fires
                if not model.is_active(mode, k, f["struck"], f["passed"], f["cleared"]):
                    g[k] = 1.0
            self._memo = (key, g)
            return g

        def DoCalcTimeDerivatives(self, ctx, derivatives):
            from .robot import I_MODE

            y = ctx.get_continuous_state_vector().CopyToVector()
            p = self._p(ctx)
            nq = model.nq
            acc, _, tau = model.accel(ctx.get_time(), y, p, int(p[I_MODE]))
            pw = tau * y[nq + np.array(model.act)]
            derivatives.get_mutable_vector().SetFromVector(
                np.concatenate([y[nq : 2 * nq], acc, np.maximum(0.0, pw), pw])
            )

        def DoGetWitnessFunctions(self, ctx):
            return self._witnesses

    return MultiPhaseWalker()


class DrakeMultiPhaseStepMap(GuardedSimulation, StepMap):
    """One step (section to section) of the walker on Drake's Simulator: the reference engine."""

    Settings = DrakeEngineSettings

    def __init__(self, robot, **settings):
        from ..params import from_mapping

        section = robot.params.section
        if section != "midstance":
            raise ValueError(
                f"{robot.name}: the Drake engine's step runs from mid-stance to mid-stance; section "
                f"{section!r} is built in the compiled engine only (engine=compiled)"
            )
        if robot.params.lateral_impulse_at == "before_strike":
            raise ValueError(
                f"{robot.name}: lateral_impulse_at='before_strike' is built in the compiled engine only "
                "(engine=compiled); the Drake engine has 'strike' and 'toe_off'"
            )
        self.robot = robot
        self.settings = from_mapping(DrakeEngineSettings, settings, "engine")
        self.model = MultiPhasePlantModel(robot)
        n_params = len(robot.kernel_params(robot.u_guess(), np.zeros(len(robot.disturbance_names))))
        self._simulate(_make_system(self.model, n_params), self.settings, len(robot.guards_spec))

    def zero_input(self) -> np.ndarray:
        return self.robot.u_guess()

    def _advance(self, t, y, p, t_max):
        """Simulate from (t, y) with p until a guard fires: (fired guards, t, y) or a failure string."""
        ctx = self.context
        ctx.SetTime(t)
        ctx.get_mutable_continuous_state_vector().SetFromVector(y)
        ctx.get_mutable_numeric_parameter(0).SetFromVector(p)
        self.start(ctx)
        self.simulator.Initialize()
        status = self.simulator.AdvanceTo(t_max)
        yy = ctx.get_continuous_state_vector().CopyToVector()
        if not self._fired:
            return ("stall" if status.reason().name == "kReachedBoundaryTime" else "budget"), ctx.get_time(), yy
        return self._fired, ctx.get_time(), yy

    def step(self, x, u, w):
        from .robot import I_CLEARED, I_IMPULSE, I_MODE, I_PASSED, I_PHASE_START_FALLS, I_PUSH_AT_TOE_OFF, I_STRUCK

        robot, model = self.robot, self.model
        nq, na = model.nq, model.na
        p = robot.kernel_params(np.asarray(u, float), np.asarray(w, float))
        y = np.zeros(2 * nq + 2 * na)
        robot.start_state(np.asarray(x, float), p, y)
        flags = self.system.flags
        flags["struck"], flags["passed"], flags["cleared"] = False, False, False
        mode, t = SS1, 0.0
        p[I_MODE], p[I_STRUCK], p[I_CLEARED], p[I_PASSED] = mode, 0.0, 0.0, 0.0
        g = model.guard_values(t, y, p, mode)
        if g[robot.heel_guard] <= 0.0:
            mode = SS2
            p[I_MODE] = mode
        names = [gd.name for gd in robot.guards_spec]
        if g[names.index("swing_passed")] <= 0.0:  # as the compiled loop
            flags["passed"], p[I_PASSED] = True, 1.0
            if g[names.index("swing_clears")] <= 0.0:
                flags["cleared"], p[I_CLEARED] = True, 1.0

        def start_fall(g, falls):  # as the compiled loop's _start_fall (those guards are active in any state)
            for k, gd in enumerate(robot.guards_spec):
                if gd.name in falls and model.active[mode, k] and g[k] <= 0.0:
                    return StepInfo(Outcome.FALL, gd.reason, time=t)
            return None

        def phase_start_fall(g):
            return start_fall(g, robot.phase_start_fall_guards) if p[I_PHASE_START_FALLS] != 0.0 else None

        fell = start_fall(g, robot.swing_start_falls)
        if fell is not None:
            return x, fell

        fell = phase_start_fall(model.guard_values(t, y, p, mode))
        if fell is not None:
            return x, fell
        t_mode, t_enter = np.zeros(3), 0.0
        heel_rose, ds = float(mode == SS2), 0.0
        length = width = loss = float("nan")
        try:
            while True:
                fired, t, y = self._advance(t, y, p, robot.max_step_time)
                if isinstance(fired, str):
                    return x, StepInfo(
                        Outcome.FALL if fired == "stall" else Outcome.SOLVER_FAILURE,
                        "stall" if fired == "stall" else "integrator step budget",
                        time=t,
                    )
                falls = [k for k in fired if model.is_fall[k]]
                if falls:
                    return x, StepInfo(Outcome.FALL, robot.guards_spec[falls[0]].reason, time=t)
                k = fired[0]
                act = model.actions[k]
                t_mode[mode] += t - t_enter
                t_enter = t
                if act == A_END:
                    if mode != SS1:
                        return x, StepInfo(Outcome.FALL, robot.extra_fall_reasons[0], time=t)
                    x_next = np.zeros(len(x))
                    robot.section_state(y, x_next)
                    work = y[2 * nq : 2 * nq + na]
                    return x_next, StepInfo(
                        Outcome.STEP,
                        period=t,
                        speed=length / t,
                        step_length=length,
                        step_width=width,
                        impact_loss=loss,
                        time=t,
                        positive_work=dict(zip(robot.joint_names, map(float, work))),
                        extras={
                            "time_double_support": t_mode[0],
                            "time_foot_flat": t_mode[1],
                            "time_on_toe": t_mode[2],
                            "heel_rose": heel_rose,
                            "double_support": ds,
                        },
                    )
                if act == A_PASSED:
                    P = model.dyn_points(y[:nq])
                    check = int(robot.strike_check(y[:nq], P, p))
                    if check:
                        return x, StepInfo(Outcome.FALL, robot.strike_fall_reasons[check - 1], time=t)
                    flags["passed"], p[I_PASSED] = True, 1.0
                elif act == A_CLEARS:
                    flags["cleared"], p[I_CLEARED] = True, 1.0
                elif act == A_STRIKE:
                    length, width = map(float, robot.step_geometry(model.dyn_points(y[:nq])))
                    post, mode, loss = model.strike(y, p)
                    y = np.concatenate([post, y[2 * nq :]])
                    flags["struck"] = True
                    p[I_STRUCK] = 1.0
                    ds = 1.0
                elif act == A_TO_SS2:
                    mode, heel_rose = SS2, 1.0
                elif act == A_TO_SS1:
                    mode = SS1
                    y[nq + self.model.wm.C1] = 0.0
                    y[nq + self.model.wm.C2] = 0.0
                    if p[I_PUSH_AT_TOE_OFF] == 1.0 and p[I_IMPULSE] != 0.0:
                        y = np.concatenate([model.lateral_push(y, p[I_IMPULSE]), y[2 * nq :]])
                elif act == A_HEEL_DOWN:
                    mode = SS1
                    y = np.concatenate([model.heel_down(y), y[2 * nq :]])
                p[I_MODE] = mode
                if (
                    flags["passed"]
                    and not flags["cleared"]
                    and model.guard_values(t, y, p, mode)[names.index("swing_clears")] <= 0.0
                ):
                    flags["cleared"], p[I_CLEARED] = True, 1.0  # passed with the sole already clear
                if mode == SS1 and model.guard_values(t, y, p, mode)[robot.heel_guard] <= 0.0:
                    mode, heel_rose = SS2, 1.0
                    p[I_MODE] = mode
                fell = phase_start_fall(model.guard_values(t, y, p, mode))
                if fell is not None:
                    return x, fell
        except (RuntimeError, np.linalg.LinAlgError) as err:
            return x, StepInfo(Outcome.SOLVER_FAILURE, f"drake: {str(err).splitlines()[0]}", time=t)
