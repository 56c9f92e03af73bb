"""The reference engine: Drake's Simulator over the robot's MultibodyPlant, witness functions and resets.

Readable and checked rather than fast: every derivative, guard and reset is a Python
callback into the plant. The fast engine must agree with this one (parity tests).
"""

from __future__ import annotations

import numpy as np

from ..contract import Outcome, StepInfo, StepMap, WalkingRobot
from .settings import DrakeEngineSettings


class PlantModel:
    """Dynamics, guard kinematics and the impact map of a robot, evaluated through its plants."""

    def __init__(self, robot: WalkingRobot):
        self.robot = robot
        self.plant = robot.build_single_support_plant()
        self.context = self.plant.CreateDefaultContext()
        self.impact_plant = robot.build_impact_plant()
        self.impact_context = self.impact_plant.CreateDefaultContext()
        self.nq, self.nv = self.plant.num_positions(), self.plant.num_velocities()
        if self.nq + self.nv != robot.nx:
            raise ValueError(f"{robot.name}: plant has {self.nq}+{self.nv} states, state_names lists {robot.nx}")
        self.B = self.plant.MakeActuationMatrix()  # nv x n_actuators
        self.E = robot.impact_embedding()
        self.S = robot.leg_swap()
        self._guard_frames = [
            (self.plant.GetBodyByName(p.body).body_frame(), np.array(p.offset, float)) for p in robot.guard_points
        ]
        self._impact_frames = [
            (self.impact_plant.GetBodyByName(p.body).body_frame(), np.array(p.offset, float))
            for p in robot.impact_points
        ]
        self._rows = list(robot.impact_rows)

    def _set(self, q, v):
        self.plant.SetPositions(self.context, q)
        self.plant.SetVelocities(self.context, v)

    def dynamics(self, q, v):
        """D = [M(q) | tau_g(q) - C(q, v) v], what control kernels and the integrator use."""
        self._set(q, v)
        M = self.plant.CalcMassMatrix(self.context)
        f = self.plant.CalcGravityGeneralizedForces(self.context) - self.plant.CalcBiasTerm(self.context)
        return np.column_stack([M, f])

    def acceleration(self, q, v, tau, D=None):
        """vdot from M(q) vdot + C(q, v) = tau_g(q) + B tau (single support is a tree)."""
        D = self.dynamics(q, v) if D is None else D
        return np.linalg.solve(D[:, :-1], self.B @ tau + D[:, -1])

    def qdot(self, q, v):
        self._set(q, v)
        return self.plant.MapVelocityToQDot(self.context, v)

    def points(self, q):
        """World positions (m) of the robot's guard points, one row each."""
        self.plant.SetPositions(self.context, q)
        world = self.plant.world_frame()
        return np.array(
            [self.plant.CalcPointsPositions(self.context, f, p, world)[:, 0] for f, p in self._guard_frames]
        )

    def energy(self, q, v):
        """(kinetic, potential) energy in J."""
        self._set(q, v)
        return self.plant.CalcKineticEnergy(self.context), self.plant.CalcPotentialEnergy(self.context)

    def impact(self, q, v):
        """Perfectly inelastic strike on the open chain; returns (v_plus, KE before, KE after).

        Solves [M J^T; J 0] [v+; Lambda] = [M v-; 0] with J the Jacobian of the striking
        points (their sticking directions), i.e. impulse-momentum balance with the striking
        foot at rest afterwards.
        """
        from pydrake.multibody.tree import JacobianWrtVariable

        qi, vi = self.E @ q, self.E @ v
        ip, ic = self.impact_plant, self.impact_context
        ip.SetPositions(ic, qi)
        ip.SetVelocities(ic, vi)
        M = ip.CalcMassMatrix(ic)
        J = np.vstack(
            [
                ip.CalcJacobianTranslationalVelocity(
                    ic, JacobianWrtVariable.kV, f, p, ip.world_frame(), ip.world_frame()
                )[self._rows]
                for f, p in self._impact_frames
            ]
        )
        n, m = M.shape[0], J.shape[0]
        kkt = np.block([[M, J.T], [J, np.zeros((m, m))]])
        sol = np.linalg.solve(kkt, np.concatenate([M @ vi, np.zeros(m)]))
        vi_plus = sol[:n]
        ke_before, ke_after = 0.5 * vi @ M @ vi, 0.5 * vi_plus @ M @ vi_plus
        return self.E.T @ vi_plus, ke_before, ke_after


def _make_system(model: PlantModel):
    from pydrake.systems.framework import BasicVector, LeafSystem, UnrestrictedUpdateEvent, WitnessFunctionDirection

    robot = model.robot
    nq, nv, na = model.nq, model.nv, model.B.shape[1]

    class HybridWalker(LeafSystem):
        """Continuous state [q, v, positive work per actuator]; parameter: the step's kernel params."""

        def __init__(self):
            super().__init__()
            self.DeclareContinuousState(nq, nv, na)
            self.DeclareNumericParameter(
                BasicVector(
                    np.zeros(
                        len(
                            robot.kernel_params(
                                np.zeros(len(robot.input_names)), np.zeros(len(robot.disturbance_names))
                            )
                        )
                    )
                )
            )
            self.strike = None  # what the last strike reset saw: points, kinetic energy before/after
            self._witnesses = []
            for i, g in enumerate(robot.guards_spec):
                calc = lambda ctx, i=i: self.guard_values(ctx)[i]
                if g.kind == "strike":
                    wf = self.MakeWitnessFunction(
                        g.name,
                        WitnessFunctionDirection.kPositiveThenNonPositive,
                        calc,
                        UnrestrictedUpdateEvent(self._strike_reset),
                    )
                else:
                    wf = self.MakeWitnessFunction(g.name, WitnessFunctionDirection.kPositiveThenNonPositive, calc)
                self._witnesses.append(wf)

        def _unpack(self, ctx):
            x = ctx.get_continuous_state_vector().CopyToVector()
            return x[:nq], x[nq : nq + nv], x[nq + nv :]

        def guard_values(self, ctx):
            q, v, _ = self._unpack(ctx)
            p = ctx.get_numeric_parameter(0).get_value()
            return robot.guard_values(q, v, model.points(q), p)

        def DoCalcTimeDerivatives(self, ctx, derivatives):
            q, v, _ = self._unpack(ctx)
            p = np.array(ctx.get_numeric_parameter(0).get_value())  # writable: the kernels' workspace is in p
            D = model.dynamics(q, v)
            tau = robot.efforts(ctx.get_time(), q, v, p, D)
            vdot = model.acceleration(q, v, tau, D)
            power = np.maximum(0.0, tau * (model.B.T @ v))
            derivatives.get_mutable_vector().SetFromVector(np.concatenate([model.qdot(q, v), vdot, power]))

        def _strike_reset(self, ctx, event, state):
            q, v, z = self._unpack(ctx)
            v_plus, ke0, ke1 = model.impact(q, v)
            x_next = model.S @ np.concatenate([q, v_plus])
            self.strike = {"points": model.points(q), "ke_before": ke0, "ke_after": ke1}
            state.get_mutable_continuous_state().get_mutable_vector().SetFromVector(np.concatenate([x_next, z]))

        def DoGetWitnessFunctions(self, ctx):
            return self._witnesses

    return HybridWalker()


class GuardedSimulation:
    """A Simulator over ``system`` (which has ``guard_values(ctx)``) whose monitor stops at the first
    armed guard that is non-positive after an integrator step (a guard that starts non-positive is
    armed once it is positive, as Drake's positive-then-non-positive witnesses), or at the step budget.
    Shared by the generic and the multi-phase (a robot's own) Drake engines."""

    def _simulate(self, system, s: DrakeEngineSettings, n_guards: int):
        from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
        from pydrake.systems.framework import EventStatus

        self.system = system
        self.simulator = Simulator(system)
        ResetIntegratorFromFlags(self.simulator, s.integrator, s.max_step)
        self.context = self.simulator.get_mutable_context()
        self.context.SetAccuracy(s.accuracy)
        self.reset_integrator()
        self._armed = np.ones(n_guards, bool)
        self._fired: list[int] = []
        self._steps = 0

        def monitor(ctx):
            self._steps += 1
            if self._steps > s.max_integrator_steps:
                return EventStatus.ReachedTermination(system, "integrator step budget")
            g = system.guard_values(ctx)
            fired = [i for i in range(len(g)) if self._armed[i] and g[i] <= 0.0]
            if fired:
                self._fired = fired
                return EventStatus.ReachedTermination(system, "guard")
            self._armed |= g > 0.0
            return EventStatus.Succeeded()

        self.simulator.set_monitor(monitor)

    def reset_integrator(self):
        """Forget the previous call's step sizes (a step is a pure function of its inputs) and set
        the integrator's accuracy (the context's alone is not enough), step limits and floor."""
        s = self.settings
        integ = self.simulator.get_mutable_integrator()
        integ.Reset()
        integ.set_maximum_step_size(s.max_step)
        integ.set_target_accuracy(s.accuracy)
        integ.set_requested_minimum_step_size(s.min_step)
        integ.set_throw_on_minimum_step_size_violation(True)

    def start(self, ctx):
        """Arm the guards at the context and forget the previous run's firing and step count."""
        self._armed = self.system.guard_values(ctx) > 0.0
        self._fired, self._steps = [], 0
        self.reset_integrator()


class DrakeStepMap(GuardedSimulation, StepMap):
    """One walking step on Drake's Simulator: integrate until a guard fires, apply the strike reset."""

    Settings = DrakeEngineSettings

    def __init__(self, robot: WalkingRobot, **settings):
        from ..params import from_mapping

        self.robot = robot
        self.settings = from_mapping(DrakeEngineSettings, settings, "engine")
        self.model = PlantModel(robot)
        self._simulate(_make_system(self.model), self.settings, len(robot.guards_spec))

    def step(self, x, u, w):
        robot, model, ctx = self.robot, self.model, self.context
        x = np.asarray(x, float)
        nq = model.nq
        ctx.SetTime(0.0)
        ctx.get_mutable_continuous_state_vector().SetFromVector(np.concatenate([x, np.zeros(model.B.shape[1])]))
        p = robot.kernel_params(np.asarray(u, float), np.asarray(w, float))
        robot.step_start(x[:nq], x[nq : robot.nx], p)
        ctx.get_mutable_numeric_parameter(0).SetFromVector(p)
        self.start(ctx)
        self.system.strike = None
        try:
            self.simulator.Initialize()
            status = self.simulator.AdvanceTo(robot.max_step_time)
            if not self._fired:
                if status.reason().name == "kReachedBoundaryTime":
                    return x, StepInfo(Outcome.FALL, "stall", time=ctx.get_time())
                return x, StepInfo(
                    Outcome.SOLVER_FAILURE, status.message() or "integrator step budget", time=ctx.get_time()
                )
            strike = next((i for i in self._fired if robot.guards_spec[i].kind == "strike"), None)
            falls = [robot.guards_spec[i].reason for i in self._fired if robot.guards_spec[i].kind == "fall"]
            if falls:  # a fall that coincides with a strike is still a fall
                xs = ctx.get_continuous_state_vector().CopyToVector()[: robot.nx]
                return xs, StepInfo(Outcome.FALL, falls[0], time=ctx.get_time())
            assert strike is not None
            q_pre = ctx.get_continuous_state_vector().CopyToVector()[:nq]
            check = int(robot.strike_check(model.points(q_pre), p))
            if check:
                xs = ctx.get_continuous_state_vector().CopyToVector()[: robot.nx]
                return xs, StepInfo(Outcome.FALL, robot.strike_fall_reasons[check - 1], time=ctx.get_time())
            self.simulator.AdvancePendingEvents()  # applies the strike reset (unrestricted update)
        except RuntimeError as err:  # minimum step size, non-finite derivatives, ...
            return x, StepInfo(Outcome.SOLVER_FAILURE, f"drake: {str(err).splitlines()[0]}", time=ctx.get_time())
        state = ctx.get_continuous_state_vector().CopyToVector()
        x_next, work = state[: robot.nx], state[robot.nx :]
        if not np.all(np.isfinite(x_next)):
            return x, StepInfo(Outcome.SOLVER_FAILURE, "non-finite state", time=ctx.get_time())
        strike_info = self.system.strike
        length, width = map(float, robot.step_geometry(strike_info["points"]))
        period = ctx.get_time()
        return x_next, StepInfo(
            Outcome.STEP,
            period=period,
            speed=length / period,
            step_length=length,
            step_width=width,
            positive_work=dict(zip(robot.joint_names, map(float, work))),
            impact_loss=float(strike_info["ke_before"] - strike_info["ke_after"]),
            time=period,
        )
