"""The 3-D walker of Kim & Collins' once-per-step balance study (robot ``walker3d``).

The model (its tree, coordinates and sign convention) is in ``plants.walker3d.model``; this
module holds its parameters, the phases of a step, the low-level control and the kernels the
walker's multi-phase engine (``plants.walker3d.engine``) compiles.

A step runs from mid-stance (the Poincare section: the hip over the stance ankle, the stance
foot flat) to the next mid-stance of the other leg:

    SS1 (foot flat, 3 DOF) --heel force 0--> SS2 (on the toe, 4 DOF) --swing sole at the
    ground--> strike: inelastic impact, legs swap (mirror) --> DS (leading foot flat,
    trailing toe pivoting in pitch and yaw: 1 DOF as the joints are described, not the
    study's 2; with params.trailing_toe = "ball" the toe rolls too: 2 DOF) --trailing toe
    force 0--> SS1 --hip over the ankle--> section

A strike can come from SS1 too; the heel can land again (SS2 -> SS1, inelastic). Every
strike enters double support: the trailing toe is held through the impact (its massless
foot, pressed by the ankle's push-off torque, follows the ground), and double support ends
by the toe-off guard (at once if the toe's force is not positive). Scuffing of the swing foot
is ignored until its ankle is min_strike_distance ahead of the stance ankle (straight legs);
the sole must then rise swing_clearance above the ground patch before the strike guard is
active, and a swing leg that stops advancing before that is the fall "swing foot did not
clear the ground". With params.foot_collision (a variant) the swing foot passing through the
stance foot is a fall too (guard feet_collide).

Section state ``x = [ankle roll ai, hip flexion hf, stance hip abduction j1, ankle pitch
rate, ankle roll rate, hip flexion rate]`` (ankle pitch is 0 there by definition; the foot is
flat). Once-per-step inputs ``u = [phi_hf (hip flexion target), phi_ha (swing hip abduction,
set at mid-stance), ankle roll Kp, ankle roll Kd, tau_p (push-off torque offset)]``.
Disturbances ``w = [height of the ground patch under the next footfall (m), lateral impulse
on the pelvis at the strike (N s)]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..contract import Guard, WalkingRobot
from ..params import ConfigError, Interval, Options, param
from ..registry import ROBOTS
from . import model

TP, AP, AI, J1, HF, J2, C1, C2 = range(8)
ACT = (AP, AI, HF, C1, C2)  # coordinates the actuators act on
DS, SS1, SS2 = 0, 1, 2

# p = [constants (N_CONST), u (5), w (2), scratch]: the constants' slots in the order of Walker3d.constants
I_HIP_KP, I_HIP_KD, I_ANKLE_STIFFNESS, I_ANKLE_REST_ANGLE, I_PUSHOFF_RATE_WIDTH = 0, 1, 2, 3, 4
I_ROLL_REST_ANGLE, I_ROLL_REST_RATE = 5, 6
I_HEEL_TO_TOE, I_ANKLE_TO_TOE, I_SOLE_TO_ANKLE, I_HALF_FOOT_WIDTH = 7, 8, 9, 10
I_MIN_PELVIS_HEIGHT, I_MIN_STRIKE_DISTANCE, I_GRAVITY, I_SWING_CLEARANCE = 11, 12, 13, 14
N_CONST = 18
I_PUSH_AT_TOE_OFF = (
    15  # constant: when the lateral impulse acts: 0.0 at the strike, 1.0 at toe-off, 2.0 just before the strike
)
I_FOOT_COLLISION = (
    16  # constant: 1.0 if the swing foot passing through the stance foot is a fall (params.foot_collision)
)
I_PHASE_START_FALLS = (
    17  # constant: 1.0 if a fall guard already <= 0 where a phase starts is a fall (params.phase_start_falls)
)
I_U = N_CONST  # the inputs, in input_names order
I_PHI_HF, I_PHI_HA, I_ROLL_KP, I_ROLL_KD, I_TAU_P = I_U, I_U + 1, I_U + 2, I_U + 3, I_U + 4
I_D = I_U + 5
I_IMPULSE = I_D + 1
I_MODE = I_D + 2
I_STRUCK = I_D + 3
I_CLEARED = I_D + 4  # the swing sole has risen above the patch: it can strike
I_PASSED = I_D + 5  # the swing ankle is min_strike_distance ahead of the stance ankle
I_TOE = I_D + 6  # 4 floats: the trailing toe's place in double support, then the toe line's level (0; hinge toe only)
N_SCRATCH = 4 + 4
# The section state at the strike (section "strike": the state just before the impact; the
# swing foot is massless and held level, so its coordinates are not part of it)
STRIKE_STATE_NAMES = (
    "toe_pitch",
    "ankle_pitch",
    "ankle_roll",
    "stance_abduction",
    "hip_flexion",
    "swing_abduction",
    "toe_pitch_rate",
    "ankle_pitch_rate",
    "ankle_roll_rate",
    "hip_flexion_rate",
)
N_STRIKE_STATE = len(STRIKE_STATE_NAMES)

# dynamics-plant points (model.points()[3:]): indices used by the kernels
P_HEEL, P_ANKLE, P_HIP, P_SW_ANKLE, P_SW_X, P_SW_Y, P_PELVIS_R, P_PELVIS_L = 0, 1, 2, 3, 4, 5, 6, 7


@dataclass
class Walker3dParams:
    """The study's model (section 1 of the spec); values it does not state are marked chosen."""

    pelvis_mass: float = param(54.0, "kg", Interval(0, None, "neither"), "head, arms and trunk")
    pelvis_inertia: float = param(
        10.0,
        "kg m^2",
        Interval(0, None, "neither"),
        "about the roll and yaw axes; chosen: none about the hip axis (plants/walker3d/model.py)",
    )
    hip_width: float = param(0.30, "m", Interval(0, None, "neither"), "between the hip joints")
    leg_mass: float = param(10.0, "kg", Interval(0, None, "neither"), "each leg")
    leg_length: float = param(1.0, "m", Interval(0, None, "neither"), "hip to ankle")
    leg_com_from_hip: float = param(0.30, "m", Interval(0, None), "hip to the leg's centre of mass")
    leg_inertia: float = param(
        10.0 / 12.0,
        "kg m^2",
        Interval(0, None, "neither"),
        "transverse, about the leg's centre of mass; chosen: a uniform rod (m L^2 / 12)",
    )
    heel_to_toe: float = param(0.25, "m", Interval(0, None, "neither"), "the foot's length")
    ankle_to_toe: float = param(0.19, "m", Interval(0, None, "neither"), "horizontal")
    sole_to_ankle: float = param(0.09, "m", Interval(0, None, "neither"), "the ankle's height above the sole")
    foot_width: float = param(0.10, "m", Interval(0, None, "neither"), "for the centre-of-pressure check")
    gravity: float = param(9.81, "m/s^2", Interval(0, None, "neither"), "gravitational acceleration")
    hip_kp: float = param(150.0, "N m/rad", Interval(0, None), "chosen: stiffness of the hip flexion PD toward phi_hf")
    hip_kd: float = param(20.0, "N m s/rad", Interval(0, None), "chosen: damping of the hip flexion PD")
    ankle_stiffness: float = param(400.0, "N m/rad", Interval(0, None), "chosen: k_ank of the push-off law")
    ankle_rest_angle: float = param(
        0.15, "rad", Interval(-1, 1), "chosen: theta0 of the push-off law (plantarflexion positive)"
    )
    pushoff_rate_width: float = param(
        1.0,
        "rad/s",
        Interval(0, None, "neither"),
        "chosen: the push-off law's max(0, sign(rate)) is (1 + tanh(rate / this)) / 2",
    )
    roll_rest_angle: float | None = param(
        None,
        "rad",
        Interval(-1, 1),
        "theta0 of the ankle roll law; null: the cycle's "
        "stance ankle roll just after heel strike (set after the gait search)",
    )
    roll_rest_rate: float | None = param(
        None, "rad/s", Interval(None, None), "thetadot0 of the ankle roll law; null: the cycle's, likewise"
    )
    min_pelvis_height: float = param(0.6, "m", Interval(0, None), "chosen: a lower pelvis is a fall")
    min_strike_distance: float = param(
        0.05,
        "m",
        Interval(0, None),
        "chosen: scuffing is ignored until the swing ankle is this far ahead of the stance ankle",
    )
    swing_clearance: float = param(
        0.005,
        "m",
        Interval(0, None),
        "chosen: from there the sole must rise this far above the ground patch before it can strike",
    )
    lateral_impulse_at: str = param(
        "toe_off",
        "",
        Options(("strike", "toe_off", "before_strike")),
        "chosen: when the lateral impulse acts: at the strike, at toe-off (the end of double "
        "support) or an instant before the strike (compiled engine only)",
    )
    foot_collision: bool = param(
        False,
        "",
        None,
        "the swing foot passing through the stance foot is a fall (guard feet_collide; not one of the spec's falls)",
    )
    trailing_toe: str = param(
        "hinge",
        "",
        Options(("hinge", "ball")),
        "the trailing toe in double support: hinge, "
        "pitch and yaw about the toe line (1 DOF); ball, roll too (2 DOF, the study's count)",
    )
    phase_start_falls: bool = param(
        False,
        "",
        None,
        "a fall guard already inside its region where a phase starts is a "
        "fall (a guard otherwise fires only on crossing into it)",
    )
    max_step_time: float = param(3.0, "s", Interval(0, None, "neither"), "chosen: no mid-stance by then is a stall")
    constraint_stabilization: float = param(
        0.0, "1/s", Interval(0, None), "Baumgarte rate on the double-support constraints (0: none)"
    )
    gait: str = param(
        "normal", "", Options(("slow", "normal")), "which gait's targets (speed, step length) the limit cycle meets"
    )
    target_speed: dict = param({"slow": 1.00, "normal": 1.25}, "m/s", None, "per gait, the study's")
    target_step_length: dict = param({"slow": 0.63, "normal": 0.70}, "m", None, "per gait, the study's")
    target_step_width: float = param(0.15, "m", Interval(0, None, "neither"), "the study's (0.20 with wide steps)")
    section: str = param(
        "midstance",
        "",
        Options(("midstance", "strike", "per_input")),
        "the step map's Poincare section, set from controller.section: midstance (6 states), strike "
        "(just before the impact, 10 states) or per_input (each input at its own section, 21 numbers)",
    )
    x_guess: list[float] = param(
        [0.103245, 0.002841, -0.079243, 1.219386, -0.072918, 6.422408],
        "rad, rad/s",
        None,
        "guess of the mid-stance section state",
    )
    period_in_state: bool = param(
        False,
        "",
        None,
        "the strike state carries the period of the step that ended there "
        "(a sensor, set when controller.sensors names step_period)",
    )
    x_guess_strike: list[float] = param(
        [0.306201, 0.123667, 0.045418, -0.079243, 0.7215, -0.079243, 2.541668, -1.252791, -0.284567, -0.602661],
        "rad, rad/s",
        None,
        "guess of the strike section state",
    )
    u_guess: list[float] = param(
        [0.720897, -0.079243, 0.0, 0.0, 1.148873],
        "rad, rad, N m/rad, N m s/rad, N m",
        None,
        "guess of the inputs [phi_hf, phi_ha, roll Kp, roll Kd, tau_p]",
    )


_HELPER = {"cache": True, "error_model": "numpy", "nogil": True, "inline": "always"}


def control(t, q, v, p, mode, tau):
    """Efforts on [ankle pitch, ankle roll, hip flexion, trailing roll, trailing pitch] (N m)."""
    kp, kd, k_ank = p[I_HIP_KP], p[I_HIP_KD], p[I_ANKLE_STIFFNESS]
    th0, width = p[I_ANKLE_REST_ANGLE], p[I_PUSHOFF_RATE_WIDTH]
    tau[2] = -kp * (q[4] - p[I_PHI_HF]) - kd * v[4]
    # stance ankle: plantarflexion angle -ap; the plantarflexor torque acts on the leg along -ap
    rate = -v[1]
    tpf = -k_ank * (-q[1] - th0) + 0.5 * (1.0 + math.tanh(rate / width)) * p[I_TAU_P]
    tau[0] = -tpf
    tau[1] = -p[I_ROLL_KP] * (q[2] - p[I_ROLL_REST_ANGLE]) - p[I_ROLL_KD] * (v[2] - p[I_ROLL_REST_RATE])
    if mode == 0:  # double support: the trailing ankle (plantarflexion angle c2) pushes too
        rate = v[7]
        tau[4] = -k_ank * (q[7] - th0) + 0.5 * (1.0 + math.tanh(rate / width)) * p[I_TAU_P]
        tau[3] = 0.0
    else:
        tau[3] = 0.0
        tau[4] = 0.0


def guards(mode, q, v, P, lam, F, tau, p, g):
    """Guard values (fire going from > 0 to <= 0), in the order of Walker3d.guards_spec."""
    g[0] = P[1, 0] - P[2, 0]  # mid-stance: the hip passes over the stance ankle
    g[1] = P[3, 2] - p[I_SOLE_TO_ANKLE] - p[I_D]  # swing sole (held level) above the ground patch
    heel = lam[4 + 0] / p[I_HEEL_TO_TOE]  # the force holding the toe pitch at 0, as the heel's vertical force
    g[2] = heel
    g[3] = lam[2]  # double support: the trailing toe's vertical force
    g[4] = q[0]  # on the toe: the heel's pitch back to 0 (the heel lands)
    g[5] = (
        P[1, 0] + p[I_MIN_STRIKE_DISTANCE] - P[3, 0]
    )  # the swing ankle gets min_strike_distance ahead of the stance ankle
    g[6] = F[2] - heel  # foot flat: the toe's share of the vertical force
    g[7] = F[2]  # any load at all on the stance foot
    # lateral centre of pressure under the stance foot from the ankle roll torque (the foot is massless)
    pitch = q[0] + q[1]
    ex, ez = math.cos(pitch), -math.sin(pitch)
    den = ex * F[2] - ez * F[0]
    cop = (tau[1] - ex * P[1, 2] * F[1]) / den if den > 0.0 else 1e9
    g[8] = p[I_HALF_FOOT_WIDTH] - abs(cop)
    g[9] = 0.5 * (P[6, 2] + P[7, 2]) - p[I_MIN_PELVIS_HEIGHT]
    g[10] = v[4]  # the swing leg stops advancing (active only while its foot has not cleared the ground)
    g[11] = (
        p[I_D] + p[I_SWING_CLEARANCE] - (P[3, 2] - p[I_SOLE_TO_ANKLE])
    )  # the swing sole rises swing_clearance above the ground patch
    # > 0 while the swing foot is clear of the stance foot, <= 0 inside it (params.foot_collision; else 1). Each
    # foot is a box heel_to_toe long, foot_width wide, centred sideways on its ankle, from its sole up to its
    # ankle's height, both along the walking direction (their relative yaw, under 0.007 rad on the gait, is
    # ignored).
    # With the ankle at the same place in both feet the boxes overlap fore and aft while the ankles are less
    # than heel_to_toe apart; sideways while the swing ankle is less than foot_width to its own side (+y of this
    # tree) of the stance ankle, which takes in every place on the stance leg's side (legs crossed); in height
    # while the swing sole is below the stance ankle. Inside all three is a collision: the largest margin.
    if p[I_FOOT_COLLISION] == 0.0:
        g[12] = 1.0
    else:
        g[12] = max(
            abs(P[3, 0] - P[1, 0]) - p[I_HEEL_TO_TOE],
            P[3, 1] - P[1, 1] - 2.0 * p[I_HALF_FOOT_WIDTH],
            P[3, 2] - p[I_SOLE_TO_ANKLE] - P[1, 2],
        )


def start_state(x, p, y):
    """y (q, v) <- the section state x: at mid-stance (6 numbers), or at the strike (N_STRIKE_STATE; one more,
    the period of the step that ended there, is a sensor and not read)."""
    for i in range(16):
        y[i] = 0.0
    if x.shape[0] >= N_STRIKE_STATE:  # just before the impact: the whole tree but the held swing foot
        for i in range(6):
            y[i] = x[i]
        y[8 + 0], y[8 + 1], y[8 + 2], y[8 + 4] = x[6], x[7], x[8], x[9]
        return
    y[2], y[4], y[3] = x[0], x[1], x[2]
    y[5] = p[I_PHI_HA]  # the swing hip abduction is set at mid-stance
    y[8 + 1], y[8 + 2], y[8 + 4] = x[3], x[4], x[5]


def section_state(y, x):
    """x <- the section state of y (the engine writes a step period after the strike's N_STRIKE_STATE)."""
    if x.shape[0] >= N_STRIKE_STATE:
        for i in range(6):
            x[i] = y[i]
        x[6], x[7], x[8], x[9] = y[8 + 0], y[8 + 1], y[8 + 2], y[8 + 4]
        return
    x[0], x[1], x[2] = y[2], y[4], y[3]
    x[3], x[4], x[5] = y[8 + 1], y[8 + 2], y[8 + 4]


def strike_coordinates(q, P, p, qn, T):
    """The new tree's coordinates at the strike (the swing foot lands flat, yawed with its leg),
    the map T of old-world vectors into the new (mirrored) world, and the trailing toe's place."""
    ex0, ex1, ex2 = P[4, 0] - P[3, 0], P[4, 1] - P[3, 1], P[4, 2] - P[3, 2]
    ey0, ey1, ey2 = P[5, 0] - P[3, 0], P[5, 1] - P[3, 1], P[5, 2] - P[3, 2]
    ez2 = ex0 * ey1 - ex1 * ey0  # the z component of ez = ex x ey (the only one phi needs)
    # R = [ex ey ez] = Rz(psi) Ry(theta) Rx(phi)
    psi = math.atan2(ex1, ex0)
    theta = math.asin(min(1.0, max(-1.0, -ex2)))
    phi = math.atan2(ey2, ez2)
    c, s = math.cos(psi), math.sin(psi)
    T[0, 0], T[0, 1], T[0, 2] = c, s, 0.0
    T[1, 0], T[1, 1], T[1, 2] = s, -c, 0.0
    T[2, 0], T[2, 1], T[2, 2] = 0.0, 0.0, 1.0
    tx, tz = p[I_ANKLE_TO_TOE], -p[I_SOLE_TO_ANKLE]
    toe0, toe1, toe2 = P[3, 0] + c * tx, P[3, 1] + s * tx, P[3, 2] + tz
    for r in range(3):  # the old stance toe (the old origin) in the new frame
        p[I_TOE + r] = -(T[r, 0] * toe0 + T[r, 1] * toe1 + T[r, 2] * toe2)
    p[I_TOE + 3] = 0.0
    qn[0], qn[1], qn[2] = 0.0, theta, -phi
    qn[3], qn[4], qn[5] = q[5], -q[4], q[3]
    qn[6], qn[7] = q[2], -q[1]


def strike_check(q, P, p):
    """At the swing_passed event (the swing ankle min_strike_distance ahead of the stance ankle): 0.

    Straight legs of equal length pass the swing sole through the ground's height under the
    hip, so scuffing is ignored up to here; then the sole must rise swing_clearance above the
    ground patch (guard swing_clears) before it can strike. A foot that has not when the swing
    leg stops advancing (guard swing_not_clear) is a fall: the swing foot did not clear the ground.
    """
    return 0


def step_geometry(P):
    return P[3, 0] - P[1, 0], abs(P[3, 1] - P[1, 1])


@ROBOTS.add("walker3d")
class Walker3d(WalkingRobot):
    """Kim & Collins' 3-D walker; its step has three contact phases, so it runs on its own engines."""

    Params = Walker3dParams
    name = "walker3d"
    engines = {
        "compiled": "plants.walker3d.engine:MultiPhaseStepMap",
        "drake": "plants.walker3d.drake_engine:DrakeMultiPhaseStepMap",
    }
    act = ACT
    midstance_state_names = (
        "ankle_roll",
        "hip_flexion",
        "stance_abduction",
        "ankle_pitch_rate",
        "ankle_roll_rate",
        "hip_flexion_rate",
    )
    strike_state_names = STRIKE_STATE_NAMES
    coordinate_names = (
        "toe_pitch",
        "ankle_pitch",
        "ankle_roll",
        "stance_abduction",
        "hip_flexion",
        "swing_abduction",
        "trailing_roll",
        "trailing_pitch",
    )
    input_names = ("hip_flexion_target", "hip_abduction", "ankle_roll_kp", "ankle_roll_kd", "pushoff_torque")
    disturbance_names = ("ground_height", "lateral_impulse")
    joint_names = ("ankle_pitch", "ankle_roll", "hip", "trailing_ankle_roll", "trailing_ankle_pitch")
    guards_spec = (
        Guard("midstance", "section"),
        Guard("strike", "strike"),
        Guard("heel_rise", "phase"),
        Guard("toe_off", "phase"),
        Guard("heel_down", "phase"),
        Guard("swing_passed", "phase"),
        Guard("foot_tipped_back", "fall", "stance foot tipped onto its heel"),
        Guard("lifted_off", "fall", "stance foot lifted off"),
        Guard("cop_outside_foot", "fall", "centre of pressure left the foot"),
        Guard("pelvis_low", "fall", "pelvis or a leg reached the ground"),
        Guard("swing_not_clear", "fall", "swing foot did not clear the ground"),
        Guard("swing_clears", "phase"),
        Guard("feet_collide", "fall", "swing foot struck the stance foot"),
    )
    # fall guards already <= 0 where the swing leg's abduction is set (mid-stance): a fall there, since
    # that jump is instantaneous and would otherwise start the guard inside its region, disarmed
    swing_start_falls = ("feet_collide",)
    # fall guards that are falls already <= 0 where a phase starts, with params.phase_start_falls (a guard fires only
    # on crossing into its region)
    phase_start_fall_guards = ("foot_tipped_back", "lifted_off", "cop_outside_foot", "pelvis_low")
    # when a guard is active besides its phases: after the strike, once the swing foot has cleared
    # the ground (before the strike), before / after the swing ankle passed (and before it cleared)
    activation = {
        "midstance": "after_strike",
        "strike": "cleared",
        "swing_passed": "before_passed",
        "swing_clears": "passed",
        "swing_not_clear": "passed",
    }
    force_guards = ("heel_rise", "toe_off", "foot_tipped_back", "lifted_off", "cop_outside_foot")  # read contact forces
    reaction_guards = (
        "foot_tipped_back",
        "lifted_off",
        "cop_outside_foot",
    )  # of those, the ground reaction on the stance foot
    disturbance_scale = (
        1.0,
        10.0,
    )  # m, N s: finite-difference steps of the linearization, relative to linearize.fd_step
    sections = ("midstance", "strike", "per_input")
    # section per_input (each input at its own time, the study's all-inputs law): these are decided just after heel
    # strike (from the state just before the impact), the others (step length and width) at mid-stance
    strike_inputs = ("ankle_roll_kp", "ankle_roll_kd", "pushoff_torque")
    strike_fall_reasons = ()
    extra_fall_reasons = ("heel raised at mid-stance (no section state)",)
    # per phase (DS, SS1, SS2): which guards are active
    active = (
        (False, False, False, True, False, False, False, False, False, True, False, False, False),
        (True, True, True, False, False, True, True, True, True, True, True, True, True),
        (True, True, False, False, True, True, False, True, True, True, True, True, True),
    )
    free = ((AP, AI, HF, C1, C2), (AP, AI, HF), (TP, AP, AI, HF))
    heel_guard = 2

    def __init__(self, params: Walker3dParams | None = None):
        super().__init__(params or Walker3dParams())
        self.max_step_time = self.params.max_step_time

    @classmethod
    def configure(cls, given, *, section, sensors, engine):
        """The step map runs between the controller's sections (``params.section``); a strike-section sensor of
        the step period adds it to the section state (``params.period_in_state``). Sections other than
        mid-stance and the impulse an instant before the strike are built in the compiled engine only."""
        if given.get("section") is not None and given["section"] != section:
            raise ConfigError(
                f"'robot.params.section' is '{given['section']}' but the controller decides its inputs at "
                f"'{section}': set controller.section (the robot's section follows it)"
            )
        if section != "midstance" and engine != "compiled":
            raise ConfigError(
                f"controller.section={section} is built in the compiled engine only: use engine=compiled, "
                f"not engine={engine} (or a family decided at mid-stance)"
            )
        if given.get("lateral_impulse_at") == "before_strike" and engine != "compiled":
            raise ConfigError(
                f"robot.params.lateral_impulse_at=before_strike is built in the compiled engine only: use "
                f"engine=compiled, not engine={engine} (or lateral_impulse_at=strike|toe_off)"
            )
        updates = {"section": section}
        if sensors and "step_period" in sensors:
            if section != "strike":
                raise ConfigError(
                    f"'controller.sensors' names step_period, which the walker measures at the strike: "
                    f"controller.section must be strike, not {section}"
                )
            updates["period_in_state"] = True  # the strike state carries the period
        return updates

    @property
    def constraints(self) -> tuple:
        """Per phase, the holonomic constraints (rows (a, b): point coordinate a minus b, -1 none) of the
        kinematic plant's points: in double support the trailing toe's x, y, z (point 0) and, for the
        hinge toe, the toe line level (z of point 1 minus z of point 2)."""
        toe = ((0, -1), (1, -1), (2, -1))
        return (toe + ((5, 8),) if self.params.trailing_toe == "hinge" else toe), (), ()

    @property
    def state_names(self) -> tuple[str, ...]:
        """The section state's names: at mid-stance, at the strike or both (``params.section``)."""
        if self.params.section == "per_input":
            return self.per_input_state_names
        if self.params.section == "strike":
            return self.strike_state_names + (("step_period",) if self.params.period_in_state else ())
        return self.midstance_state_names

    def lqr_state_weight(self, name: str) -> float:
        """The weight of a section state in a scalar LQR Q: 1, but 0 for what the controller holds or measures
        (held_* inputs of section per_input, the step period) rather than the walker's own state."""
        return 0.0 if name.startswith("held_") or name == "step_period" else 1.0

    @property
    def per_input_state_names(self) -> tuple[str, ...]:
        """Section ``per_input``: [mid-stance state, the strike-decided inputs in force there, the state just before the
        impact (prefixed ``strike_``), the mid-stance-decided inputs in force there (prefixed ``held_``)]."""
        strike, mid = self.input_groups()
        return (
            *self.midstance_state_names,
            *(f"held_{self.input_names[i]}" for i in strike),
            *(f"strike_{n}" for n in self.strike_state_names),
            *(f"held_{self.input_names[i]}" for i in mid),
        )

    def input_groups(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """Section ``per_input``: (indices of the inputs decided at the strike, of those decided at mid-stance)."""
        strike = tuple(self.input_names.index(n) for n in self.strike_inputs)
        return strike, tuple(i for i in range(len(self.input_names)) if i not in strike)

    def per_input_state(self, x_mid, x_strike, u) -> np.ndarray:
        """The ``per_input`` section state from the two sections' states and the robot's whole input vector u."""
        strike, mid = self.input_groups()
        u = np.asarray(u, float)
        return np.concatenate([np.asarray(x_mid, float), u[list(strike)], np.asarray(x_strike, float), u[list(mid)]])

    def x_guess(self) -> np.ndarray:
        p = self.params
        if p.section == "per_input":
            return self.per_input_state(p.x_guess, p.x_guess_strike, p.u_guess)
        if p.section == "strike":
            return np.asarray(p.x_guess_strike + ([self.period_guess] if p.period_in_state else []), float)
        return np.asarray(p.x_guess, float)

    period_guess = 0.56  # s, the normal gait's (the step_period entry of the strike state guess)

    @property
    def points(self):
        return model.points(self.params)

    def build_plant(self, trailing_foot: bool = False):
        return model.build_plant(self.params, trailing_foot)

    def build_single_support_plant(self):
        return self.build_plant(False)

    def build_impact_plant(self):
        return self.build_plant(False)

    def impact_embedding(self):
        raise NotImplementedError("walker3d: the strike re-roots the tree (strike_coordinates), no linear embedding")

    def leg_swap(self):
        raise NotImplementedError("walker3d: the leg swap is part of strike_coordinates")

    def constants(self) -> np.ndarray:
        p = self.params
        return np.array(
            [
                p.hip_kp,
                p.hip_kd,
                p.ankle_stiffness,
                p.ankle_rest_angle,
                p.pushoff_rate_width,
                p.roll_rest_angle or 0.0,
                p.roll_rest_rate or 0.0,
                p.heel_to_toe,
                p.ankle_to_toe,
                p.sole_to_ankle,
                0.5 * p.foot_width,
                p.min_pelvis_height,
                p.min_strike_distance,
                p.gravity,
                p.swing_clearance,
                {"strike": 0.0, "toe_off": 1.0, "before_strike": 2.0}[p.lateral_impulse_at],
                1.0 if p.foot_collision else 0.0,
                1.0 if p.phase_start_falls else 0.0,
            ]
        )

    kernel_scratch = N_SCRATCH

    def u_guess(self) -> np.ndarray:
        return np.asarray(self.params.u_guess, float)

    @property
    def targets(self) -> tuple[float, float, float]:
        p = self.params
        return p.target_speed[p.gait], p.target_step_length[p.gait], p.target_step_width

    control = staticmethod(control)
    guards = staticmethod(guards)
    start_state = staticmethod(start_state)
    section_state = staticmethod(section_state)
    strike_coordinates = staticmethod(strike_coordinates)
    strike_check = staticmethod(strike_check)
    step_geometry = staticmethod(step_geometry)
