"""Drake's own closed-form compass gait as a step map: the golden reference for ``compass_gait``.

``pydrake.examples.CompassGait`` (C++, equations of motion written out, its ``FootCollision``
witness and ``CollisionDynamics`` reset) stepped under Drake's ``Simulator``. Used by the
golden test and by the benchmark, never by the pipeline.
"""

from __future__ import annotations

import numpy as np

# d(drake state) / d(our state): [stance, swing = stance + hip, rates likewise]
C = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 1.0, 1.0]])


def to_drake(x):
    return C @ np.asarray(x, float)


def from_drake(d):
    return np.linalg.solve(C, np.asarray(d, float))


class DrakeCompassGaitMap:
    """Step map of ``pydrake.examples.CompassGait`` under Drake's Simulator.

    The step ends where Drake's own ``FootCollision`` witness fires; ``AdvancePendingEvents``
    then applies Drake's own ``CollisionDynamics`` (leg swap and impact), which also moves
    the stance toe (discrete state 0) forward along the ramp by the step length.
    """

    def __init__(self, accuracy=1e-12, max_step=0.05, max_time=3.0, integrator="runge_kutta5"):
        from pydrake.examples import CompassGait
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import EventStatus

        self.accuracy, self.max_step, self.max_time, self.integrator = accuracy, max_step, max_time, integrator
        self.system = CompassGait()
        self.simulator = Simulator(self.system)
        self.context = self.simulator.get_mutable_context()
        self.context.SetAccuracy(accuracy)
        self.params = self.context.get_numeric_parameter(0).CopyToVector()  # [mh, m, l, b, g, slope]
        self.slope = float(self.params[5])
        self._armed = False

        def monitor(ctx):
            d = ctx.get_continuous_state_vector().CopyToVector()
            if self.foot_collision(d) > 0.0:
                self._armed = True
            elif self._armed:
                return EventStatus.ReachedTermination(self.system, "foot collision")
            return EventStatus.Succeeded()

        self.simulator.set_monitor(monitor)

    def foot_collision(self, d):
        """Drake's ``CompassGait::FootCollision`` witness value."""
        return max(2.0 * self.slope - d[0] - d[1], d[1] - d[0])

    def step(self, d, u=0.0):
        """(post-impact Drake state, period, toe advance along the ramp) from Drake state d."""
        from pydrake.systems.analysis import ResetIntegratorFromFlags

        # A fresh integrator per step: no step-size history carried between steps.
        ResetIntegratorFromFlags(self.simulator, self.integrator, self.max_step)
        self.simulator.get_mutable_integrator().set_target_accuracy(self.accuracy)
        ctx = self.context
        ctx.SetTime(0.0)
        ctx.get_mutable_continuous_state_vector().SetFromVector(np.asarray(d, float))
        ctx.get_mutable_discrete_state_vector().SetAtIndex(0, 0.0)
        self.system.get_input_port(0).FixValue(ctx, [float(u)])
        self._armed = False
        self.simulator.Initialize()
        status = self.simulator.AdvanceTo(self.max_time)
        assert status.reason().name == "kReachedTerminationCondition", status.FormatMessage()
        period = ctx.get_time()
        toe_before = ctx.get_discrete_state_vector()[0]
        self.simulator.AdvancePendingEvents()  # Drake's CollisionDynamics
        toe_advance = ctx.get_discrete_state_vector()[0] - toe_before
        assert toe_advance > 0, "Drake's collision reset did not run"
        return ctx.get_continuous_state_vector().CopyToVector(), period, toe_advance
