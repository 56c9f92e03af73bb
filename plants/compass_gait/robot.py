"""The compass gait walker built as a MultibodyPlant, with Drake's CompassGait parameters.

Coordinates (single support, rooted at the stance foot, walking toward +x in the x-z
plane, rotations about +y): ``q = [stance, hip]`` where ``stance`` is the stance leg's
angle from the vertical (foot to hip, positive = hip ahead of the foot) and ``hip`` is the
swing leg's angle relative to the stance leg. Drake's ``CompassGait`` uses absolute
angles: its ``swing = stance + hip``. Legs and hip are point masses, as in Drake's model.

The ground is a ramp of angle ``slope`` descending toward +x through the stance foot,
raised by the per-step ground-height disturbance ``w[0]`` (m) under the landing foot:
the landing patch's height relative to the stance patch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..contract import Guard, Point, WalkingRobot
from ..multibody import pinned_plant, planar_impact_plant
from ..params import Interval, param
from ..registry import ROBOTS


@dataclass
class CompassGaitParams:
    """Drake's ``CompassGaitParams`` defaults, plus the fall criteria of this project."""

    mass_hip: float = param(10.0, "kg", Interval(0, None, "neither"), "point mass at the hip")
    mass_leg: float = param(5.0, "kg", Interval(0, None, "neither"), "point mass of each leg")
    length_leg: float = param(1.0, "m", Interval(0, None, "neither"), "hip to foot")
    center_of_mass_leg: float = param(0.5, "m", Interval(0, None), "hip to leg centre of mass (Drake's b)")
    gravity: float = param(9.81, "m/s^2", Interval(0, None, "neither"), "gravitational acceleration")
    slope: float = param(0.0525, "rad", Interval(-0.5, 0.5), "ramp angle, positive = downhill toward +x")
    min_hip_height: float = param(
        0.5, "m", Interval(0, None), "chosen: hip lower than this above the stance foot is a fall"
    )
    min_strike_distance: float = param(
        0.1,
        "m",
        Interval(0, None),
        "chosen: the swing foot can land only this far ahead of the stance foot; closer, it is over the stance patch",
    )
    max_step_time: float = param(3.0, "s", Interval(0, None, "neither"), "chosen: no strike by then is a stall")
    x_guess: list[float] = param(
        [-0.219, 0.543, 1.09, -0.717],
        "rad, rad/s",
        None,
        "initial guess of the fixed point [stance, hip, stance rate, hip rate]",
    )


# Kernels over p = [constants (slots below), u = [hip torque (N m)], w = [ground height (m)]]: plain NumPy,
# self-contained, so that the compiled engine compiles these very functions (a helper would have to be
# compiled too).
P_TAN_SLOPE, P_MIN_HIP_HEIGHT, P_MIN_STRIKE_DISTANCE = 0, 1, 2  # constants: tan(slope), m, m
P_HIP_TORQUE = 3  # input, N m
P_GROUND_HEIGHT = 4  # disturbance, m


def control(t, q, v, p, D, tau):
    tau[0] = p[P_HIP_TORQUE]


def step_start(q, v, p):
    pass  # the hip torque is set once per step by the caller; nothing to re-fit


def guards(q, v, points, p, g):
    # With equal legs the swing foot passes through the ground as it swings past the stance
    # foot (Drake's CompassGait ignores that scuff the same way): it can strike only once it
    # is min_strike_distance ahead, where the landing patch begins.
    # ramp through the stance foot, raised by w
    above_ground = points[0, 2] - (p[P_GROUND_HEIGHT] - p[P_TAN_SLOPE] * points[0, 0])
    g[0] = max(above_ground, p[P_MIN_STRIKE_DISTANCE] - points[0, 0])  # strike
    g[1] = v[0]  # stance rate: falling backward when it reaches zero
    g[2] = points[1, 2] - p[P_MIN_HIP_HEIGHT]  # hip height above the fall threshold


def strike_check(points, p):
    """0 for a landing; 1 ('tripped') when the foot is under the landing patch as it reaches it."""
    above_ground = points[0, 2] - (p[P_GROUND_HEIGHT] - p[P_TAN_SLOPE] * points[0, 0])
    return 1 if above_ground < -1e-6 else 0


def step_geometry(points):
    return points[0, 0], 0.0


@ROBOTS.add("compass_gait")
class CompassGait(WalkingRobot):
    """Passive (or hip-torque actuated) compass gait on a ramp."""

    Params = CompassGaitParams
    name = "compass_gait"
    state_names = ("stance", "hip", "stance_rate", "hip_rate")
    input_names = ("hip_torque",)  # N m, held for the whole step
    disturbance_names = ("ground_height",)  # m, landing patch relative to the stance patch
    joint_names = ("hip",)
    guard_points = (
        Point("swing_foot", "swing_leg", (0.0, 0.0, 0.0)),
        Point("hip", "hip", (0.0, 0.0, 0.0)),
    )
    impact_points = (Point("swing_foot", "swing_leg", (0.0, 0.0, 0.0)),)
    impact_rows = (0, 2)  # planar: the foot sticks in x and z
    guards_spec = (
        Guard("foot_strike", "strike"),
        Guard("stance_rate", "fall", "fell_backward"),  # the stance leg stopped before the step ended
        Guard("hip_height", "fall", "hip_too_low"),
    )
    strike_fall_reasons = ("tripped",)

    def __init__(self, params: CompassGaitParams | None = None):
        super().__init__(params or CompassGaitParams())
        self.max_step_time = self.params.max_step_time

    # ---- MultibodyPlants ------------------------------------------------------------------
    def _add_legs(self, plant, parent_frame):
        """Stance leg on ``parent_frame`` (a revolute joint at the stance foot), hip, swing leg.

        Body frames sit at the feet for the legs (the leg's hip end at +z of the stance
        leg's frame; the swing leg's frame at its foot, hanging along -z from the hip).
        """
        from pydrake.math import RigidTransform
        from pydrake.multibody.tree import (
            FixedOffsetFrame,
            RevoluteJoint,
            RotationalInertia,
            SpatialInertia,
            WeldJoint,
        )

        p = self.params
        l, b = p.length_leg, p.center_of_mass_leg
        point = lambda m, pos: SpatialInertia.MakeFromCentralInertia(m, pos, RotationalInertia(0.0, 0.0, 0.0))
        stance = plant.AddRigidBody("stance_leg", point(p.mass_leg, [0.0, 0.0, l - b]))
        hip = plant.AddRigidBody("hip", point(p.mass_hip, [0.0, 0.0, 0.0]))
        # The swing leg's frame is at its foot; its mass is b below the hip, i.e. l - b above the foot.
        swing = plant.AddRigidBody("swing_leg", point(p.mass_leg, [0.0, 0.0, l - b]))
        plant.AddJoint(RevoluteJoint("stance", parent_frame, stance.body_frame(), [0.0, 1.0, 0.0]))
        hip_on_stance = plant.AddFrame(
            FixedOffsetFrame("hip_on_stance", stance.body_frame(), RigidTransform([0.0, 0.0, l]))
        )
        plant.AddJoint(WeldJoint("hip_mass", hip_on_stance, hip.body_frame(), RigidTransform()))
        # At hip = 0 the swing leg lies along the stance leg, foot at the stance foot's place
        # relative to the hip: the joint frame on the swing leg is l above its foot.
        hip_on_swing = plant.AddFrame(
            FixedOffsetFrame("hip_on_swing", swing.body_frame(), RigidTransform([0.0, 0.0, l]))
        )
        hip_joint = plant.AddJoint(RevoluteJoint("hip", hip_on_stance, hip_on_swing, [0.0, 1.0, 0.0]))
        plant.AddJointActuator("hip", hip_joint)
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -self.params.gravity])

    def build_single_support_plant(self):
        return pinned_plant(self._add_legs)

    def build_impact_plant(self):
        return planar_impact_plant(self._add_legs)

    def impact_embedding(self) -> np.ndarray:
        return np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

    def leg_swap(self) -> np.ndarray:
        # new stance = old swing = stance + hip; new hip = -hip (same for the rates).
        s = np.array([[1.0, 1.0], [0.0, -1.0]])
        return np.block([[s, np.zeros((2, 2))], [np.zeros((2, 2)), s]])

    # ---- kernels ----------------------------------------------------------------------------
    def constants(self) -> np.ndarray:
        p = self.params
        return np.array([np.tan(p.slope), p.min_hip_height, p.min_strike_distance])

    control = staticmethod(control)
    step_start = staticmethod(step_start)
    guards = staticmethod(guards)
    strike_check = staticmethod(strike_check)
    step_geometry = staticmethod(step_geometry)
