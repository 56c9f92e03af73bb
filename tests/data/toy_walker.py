"""A toy walker for the plug-in test: a compass gait whose hip has a torsional spring (robot ``toy_walker``).

Coordinates as the compass gait's: q = [stance angle from the vertical, hip angle]; the spring pulls the hip
angle toward 0 with ``hip_spring`` N m/rad, on top of the once-per-step hip torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plants.contract import Guard, Point, WalkingRobot
from plants.multibody import pinned_plant, planar_impact_plant
from plants.params import Interval, param
from plants.registry import ROBOTS

P_TAN_SLOPE, P_SPRING, P_HIP_TORQUE, P_GROUND = 0, 1, 2, 3


@dataclass
class ToyWalkerParams:
    mass_hip: float = param(10.0, "kg", Interval(0, None, "neither"), "point mass at the hip")
    mass_leg: float = param(5.0, "kg", Interval(0, None, "neither"), "point mass of each leg")
    length_leg: float = param(1.0, "m", Interval(0, None, "neither"), "hip to foot")
    leg_com: float = param(0.5, "m", Interval(0, None), "hip to the leg's mass")
    slope: float = param(0.0525, "rad", Interval(-0.5, 0.5), "ramp angle")
    hip_spring: float = param(1.0, "N m/rad", Interval(0, None), "hip spring toward a hip angle of 0")
    max_step_time: float = param(3.0, "s", Interval(0, None, "neither"), "no strike by then is a stall")
    x_guess: list[float] = param([-0.219, 0.543, 1.09, -0.717], "rad, rad/s", None, "fixed-point guess")


def control(t, q, v, p, D, tau):
    tau[0] = p[P_HIP_TORQUE] - p[P_SPRING] * q[1]


def step_start(q, v, p):
    pass


def guards(q, v, points, p, g):
    above = points[0, 2] - (p[P_GROUND] - p[P_TAN_SLOPE] * points[0, 0])
    g[0] = max(above, 0.1 - points[0, 0])  # strike, once the foot is 0.1 m ahead
    g[1] = v[0]  # falling backward
    g[2] = points[1, 2] - 0.5  # the hip too low


def strike_check(points, p):
    return 0


def step_geometry(points):
    return points[0, 0], 0.0


@ROBOTS.add("toy_walker")
class ToyWalker(WalkingRobot):
    Params = ToyWalkerParams
    name = "toy_walker"
    state_names = ("stance", "hip", "stance_rate", "hip_rate")
    input_names = ("hip_torque",)
    disturbance_names = ("ground_height",)
    joint_names = ("hip",)
    guard_points = (Point("swing_foot", "swing_leg", (0.0, 0.0, 0.0)), Point("hip", "hip", (0.0, 0.0, 0.0)))
    impact_points = (Point("swing_foot", "swing_leg", (0.0, 0.0, 0.0)),)
    impact_rows = (0, 2)
    guards_spec = (
        Guard("foot_strike", "strike"),
        Guard("stance_rate", "fall", "fell_backward"),
        Guard("hip_height", "fall", "hip_too_low"),
    )

    def __init__(self, params: ToyWalkerParams | None = None):
        super().__init__(params or ToyWalkerParams())
        self.max_step_time = self.params.max_step_time

    def _add(self, plant, parent):
        from pydrake.math import RigidTransform
        from pydrake.multibody.tree import FixedOffsetFrame, RevoluteJoint, RotationalInertia, SpatialInertia, WeldJoint

        p = self.params
        L = p.length_leg
        mass = lambda m, z: SpatialInertia.MakeFromCentralInertia(m, [0.0, 0.0, z], RotationalInertia(0.0, 0.0, 0.0))
        stance = plant.AddRigidBody("stance_leg", mass(p.mass_leg, L - p.leg_com))
        hip = plant.AddRigidBody("hip", mass(p.mass_hip, 0.0))
        swing = plant.AddRigidBody("swing_leg", mass(p.mass_leg, L - p.leg_com))
        plant.AddJoint(RevoluteJoint("stance", parent, stance.body_frame(), [0.0, 1.0, 0.0]))
        top = plant.AddFrame(FixedOffsetFrame("top", stance.body_frame(), RigidTransform([0.0, 0.0, L])))
        plant.AddJoint(WeldJoint("hip_mass", top, hip.body_frame(), RigidTransform()))
        swing_top = plant.AddFrame(FixedOffsetFrame("swing_top", swing.body_frame(), RigidTransform([0.0, 0.0, L])))
        plant.AddJointActuator("hip", plant.AddJoint(RevoluteJoint("hip", top, swing_top, [0.0, 1.0, 0.0])))
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -9.81])

    def build_single_support_plant(self):
        return pinned_plant(self._add)

    def build_impact_plant(self):
        return planar_impact_plant(self._add)

    def impact_embedding(self):
        return np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

    def leg_swap(self):
        s = np.array([[1.0, 1.0], [0.0, -1.0]])
        return np.block([[s, np.zeros((2, 2))], [np.zeros((2, 2)), s]])

    def constants(self):
        return np.array([np.tan(self.params.slope), self.params.hip_spring])

    control = staticmethod(control)
    step_start = staticmethod(step_start)
    guards = staticmethod(guards)
    strike_check = staticmethod(strike_check)
    step_geometry = staticmethod(step_geometry)
