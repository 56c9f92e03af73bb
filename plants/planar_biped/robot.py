"""A MARLO-like planar five-link biped with virtual-constraint (hybrid zero dynamics) control.

Model (chosen where the study is silent; every value is in ``conf/robot/planar_biped.yaml``):
torso plus two legs of two segments (thigh, shin) with knees, point feet, 55 kg, 1 m legs,
rooted at the stance foot (a passive pivot). Rotations are about +y, walking toward +x,
positive = leaning forward. Generalized coordinates ``q = [stance shin (absolute), stance
knee, stance hip, swing hip, swing knee]`` (the last four actuated, harmonic drives 50:1,
motor torque limit 2.5 N m, i.e. 125 N m at the joint).

Outputs in the robot's own terms (for equal thigh and shin, exactly linear in q):
``LA_st = -q1/2 - q2`` and ``LA_sw = q3 + q4/2`` (virtual-leg angle, hip to foot, relative
to the torso), ``KA_st = -q1`` and ``KA_sw = q4`` (knee flexion, positive = human-like).
Phase: ``theta = q0 + q1/2``, the stance virtual leg's angle from the vertical (the study
measures it clockwise from the horizontal; only ``tau`` matters), ``tau = (theta -
theta_min) / (theta_max - theta_min)``, where ``theta_min`` and ``theta_max`` (the phase at
the start and the end of the designed step: they set its length) are inputs of the gait
like the Bezier coefficients. With ``phase_start = impact`` (the default) every step moves
theta_min to its own post-impact theta, so tau = 0 after every impact and the designed
polynomial is spread over [theta+, theta_max]; on an orbit that starts at theta_min (the
design's) that is the same law. Virtual constraints ``y = H0 q - h_d(tau)`` with
``h_d`` Bezier polynomials of degree M (held at their end values past tau = 1; before
tau = 0 the polynomial re-fitted at the step's start is followed),
coefficients ``alpha`` (4 x (M + 1)); ``alpha[:, 0:2]``
are recomputed at the start of every step so that y = 0 and ydot = 0 right after impact,
the rest (``beta``, 4 x (M - 1)) and the phase range are the once-per-step inputs the gait
design chooses: ``u = [beta (output-major), theta_min, theta_max]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..contract import Guard, Point, WalkingRobot
from ..kernel_lib import solve_inplace
from ..multibody import pinned_plant, planar_impact_plant
from ..params import Interval, Options, param
from ..registry import ROBOTS
from .bezier import bernstein

N_OUT = 4  # LA_st, LA_sw, KA_st, KA_sw
H0 = np.array(
    [[0.0, -0.5, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0, 0.5], [0.0, -1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 1.0]]
)
PHASE = np.array([1.0, 0.5, 0.0, 0.0, 0.0])  # theta = PHASE @ q


@dataclass
class PlanarBipedParams:
    """MARLO-like parameters. The study gives total mass (about 55 kg), leg length (1 m), gearing
    and the torque limit; the split into segments, the inertias and the rotor inertia are chosen."""

    mass_torso: float = param(35.0, "kg", Interval(0, None, "neither"), "chosen: torso, boom share and motors")
    mass_thigh: float = param(6.0, "kg", Interval(0, None, "neither"), "chosen")
    mass_shin: float = param(4.0, "kg", Interval(0, None, "neither"), "chosen")
    length_thigh: float = param(
        0.5, "m", Interval(0, None, "neither"), "hip to knee (equal to the shin: outputs are then linear)"
    )
    length_shin: float = param(0.5, "m", Interval(0, None, "neither"), "knee to foot")
    com_torso: float = param(0.20, "m", Interval(None, None), "chosen: hip to torso centre of mass, upward")
    com_thigh: float = param(0.20, "m", Interval(0, None), "chosen: hip to thigh centre of mass")
    com_shin: float = param(0.20, "m", Interval(0, None), "chosen: knee to shin centre of mass")
    inertia_torso: float = param(1.5, "kg m^2", Interval(0, None, "neither"), "chosen: about its centre of mass")
    inertia_thigh: float = param(0.12, "kg m^2", Interval(0, None, "neither"), "chosen")
    inertia_shin: float = param(0.08, "kg m^2", Interval(0, None, "neither"), "chosen")
    gear_ratio: float = param(50.0, "", Interval(1, None), "harmonic drives 50:1")
    rotor_inertia: float = param(
        1.0e-4, "kg m^2", Interval(0, None), "chosen: motor rotor (reflected: gear_ratio^2 times this)"
    )
    motor_torque_limit: float = param(2.5, "N m", Interval(0, None, "neither"), "peak motor torque")
    gravity: float = param(9.81, "m/s^2", Interval(0, None, "neither"), "")
    kp: float = param(1111.1111111111111, "1/s^2", Interval(0, None), "(1/0.03)^2, the study's PD gain on the outputs")
    kd: float = param(60.0, "1/s", Interval(0, None), "the study's D gain")
    law: str = param(
        "pd",
        "",
        Options(("pd", "full")),
        "pd: -(LgLf h)^-1 (Kp y + Kd ydot); full: with Lf^2 h (input-output linearization)",
    )
    bezier_degree: int = param(5, "", Interval(2, 12), "M")
    min_hip_height: float = param(0.6, "m", Interval(0, None), "chosen: a lower hip is a fall")
    min_strike_distance: float = param(
        0.1, "m", Interval(0, None), "chosen: a strike nearer the stance foot than this is a scuff (a fall)"
    )
    max_step_time: float = param(2.0, "s", Interval(0, None, "neither"), "chosen: no strike by then is a stall")
    phase_start: str = param(
        "impact",
        "",
        Options(("designed", "impact")),
        "impact: theta_min is re-set to the post-impact theta at every step start, so tau = 0 after "
        "every impact (theta_max stays); designed: tau = 0 at the gait's theta_min every step",
    )
    ground_friction: float = param(
        0.0,
        "",
        Interval(0, None),
        "Coulomb friction of the ground: the stance foot slips "
        "(a fall) beyond it, lifts off if it would pull; 0: not checked",
    )
    x_guess: list[float] = param(
        [
            -0.0172482691188,
            -0.451390701603,
            0.516183695634,
            -0.0372808870305,
            0.458587797609,
            2.35978392393,
            -2.69324275764,
            0.445940688701,
            0.963113370264,
            -0.157449630984,
        ],
        "rad, rad/s",
        None,
        "initial guess of the fixed point [q, v] (the hand-designed gait's, pd law)",
    )


# Kernels. p = [kp, kd, law (0 pd, 1 full), joint torque limit, M, min hip height, min strike
#               distance, phase start (0 designed, 1 impact), alpha0 (4), alpha1 (4), beta (4 x (M - 1)),
#               theta_min, theta_max, d, workspace (kernel_scratch)]
I_KP, I_KD, I_LAW, I_TORQUE_LIMIT, I_DEGREE, I_MIN_HIP_HEIGHT, I_MIN_STRIKE_DISTANCE = 0, 1, 2, 3, 4, 5, 6
I_PHASE_START = 7
I_ALPHA0 = 8  # alpha0, alpha1: re-fitted by step_start
I_ALPHA1 = I_ALPHA0 + N_OUT
I_U = I_ALPHA1 + N_OUT  # the inputs u = [beta, theta_min, theta_max]


# Helpers of the kernels are compiled too (the kernels are compiled by the compiled engine
# and call them; inlined there).
_HELPER = {"cache": True, "error_model": "numpy", "nogil": True, "inline": "always"}


@njit(**_HELPER)
def _scratch(p, M):
    """Views of the kernels' workspace at the end of p (robot.kernel_scratch floats): no allocation per call."""
    o = I_U + N_OUT * (M - 1) + 3  # after u and d
    n = M + 1
    b0, b1, b2 = p[o : o + n], p[o + n : o + 2 * n], p[o + 2 * n : o + 3 * n]
    o += 3 * n
    vec = p[o : o + 5 * N_OUT]
    o += 5 * N_OUT
    Jy = p[o : o + N_OUT * 5].reshape((N_OUT, 5))
    o += N_OUT * 5
    A = p[o : o + 25].reshape((5, 5))
    X = p[o + 25 : o + 50].reshape((5, 5))
    o += 50
    L = p[o : o + 16].reshape((4, 4))
    r = p[o + 16 : o + 20].reshape((4, 1))
    return b0, b1, b2, vec[0:4], vec[4:8], vec[8:12], vec[12:16], vec[16:20], Jy, A, X, L, r


@njit(**_HELPER)
def _phase_range(p, M):
    """(theta_min, theta_max): the last two inputs."""
    o = I_U + N_OUT * (M - 1)
    return p[o], p[o + 1]


@njit(**_HELPER)
def _outputs_of(q, v, Hq, Hv):
    """H0 q and H0 v (see the module docstring) into Hq, Hv."""
    Hq[0], Hq[1], Hq[2], Hq[3] = -0.5 * q[1] - q[2], q[3] + 0.5 * q[4], -q[1], q[4]
    Hv[0], Hv[1], Hv[2], Hv[3] = -0.5 * v[1] - v[2], v[3] + 0.5 * v[4], -v[1], v[4]


def control(t, q, v, p, D, tau):
    """The virtual-constraint law; D = [M(q) | tau_g - C v] from the engine.

    Explicit loops over small arrays in the workspace at the end of p (numba would call
    BLAS for each matrix product and allocate each temporary: more than the arithmetic
    costs at these sizes).
    """
    M = int(p[I_DEGREE])
    th_min, th_max = _phase_range(p, M)
    dth = th_max - th_min
    theta = q[0] + 0.5 * q[1]
    theta_dot = v[0] + 0.5 * v[1]
    s = (theta - th_min) / dth
    b0, b1, b2, Hq, Hv, y, ydot, ddhd, Jy, A, X, L, r = _scratch(p, M)
    # Past the end of the designed phase range (tau > 1: a late strike) the desired posture
    # holds its end value (the Bezier polynomial extrapolated there runs away, and so would the
    # torques). Before its start (tau < 0: a step that began behind theta_min, after a late
    # strike or a step down) the polynomial is followed: step_start fitted alpha0, alpha1 at
    # the step's own start, so the outputs and their rates are zero there; holding h_d(0)
    # instead would demand zero joint rates right after the impact (a torque spike that
    # brakes every such step).
    bernstein(M, min(1.0, s), b0, b1, b2)
    if s > 1.0:
        b1[:] = 0.0
        b2[:] = 0.0
    _outputs_of(q, v, Hq, Hv)
    Jy[:, :] = 0.0
    Jy[0, 1], Jy[0, 2] = -0.5, -1.0
    Jy[1, 3], Jy[1, 4] = 1.0, 0.5
    Jy[2, 1] = -1.0
    Jy[3, 4] = 1.0
    for i in range(N_OUT):
        hd = p[I_ALPHA0 + i] * b0[0] + p[I_ALPHA1 + i] * b0[1]
        dhd = p[I_ALPHA0 + i] * b1[0] + p[I_ALPHA1 + i] * b1[1]
        dd = p[I_ALPHA0 + i] * b2[0] + p[I_ALPHA1 + i] * b2[1]
        for k in range(M - 1):
            a = p[I_U + i * (M - 1) + k]
            hd += a * b0[2 + k]
            dhd += a * b1[2 + k]
            dd += a * b2[2 + k]
        y[i] = Hq[i] - hd
        ydot[i] = Hv[i] - dhd * theta_dot / dth
        ddhd[i] = dd
        Jy[i, 0] -= dhd / dth
        Jy[i, 1] -= 0.5 * dhd / dth
    # X = M^-1 [B | F] with B = [0; I4]
    for i in range(5):
        for j in range(5):
            A[i, j] = D[i, j]
            X[i, j] = 0.0
        X[i, 4] = D[i, 5]
    for i in range(4):
        X[i + 1, i] = 1.0
    solve_inplace(A, X)
    for i in range(N_OUT):
        for c in range(4):
            acc = 0.0
            for j in range(5):
                acc += Jy[i, j] * X[j, c]
            L[i, c] = acc
        lf2 = 0.0
        for j in range(5):
            lf2 += Jy[i, j] * X[j, 4]
        lf2 -= ddhd[i] * theta_dot * theta_dot / (dth * dth)
        r[i, 0] = p[I_LAW] * lf2 + p[I_KP] * y[i] + p[I_KD] * ydot[i]
    solve_inplace(L, r)
    for i in range(4):
        tau[i] = min(p[I_TORQUE_LIMIT], max(-p[I_TORQUE_LIMIT], -r[i, 0]))


def step_start(q, v, p):
    """Recompute alpha0, alpha1 so that y = 0 and ydot = 0 at the start of the step (in p); with
    phase_start = impact first move theta_min (in p) to this state's theta, so the step starts at tau = 0."""
    M = int(p[I_DEGREE])
    if p[I_PHASE_START] > 0.5:
        p[I_U + N_OUT * (M - 1)] = q[0] + 0.5 * q[1]
    th_min, th_max = _phase_range(p, M)
    dth = th_max - th_min
    s = (q[0] + 0.5 * q[1] - th_min) / dth
    sdot = (v[0] + 0.5 * v[1]) / dth
    b0, b1, b2, Hq, Hv, _, _, _, _, _, _, _, _ = _scratch(p, M)
    bernstein(M, s, b0, b1, b2)
    _outputs_of(q, v, Hq, Hv)
    for i in range(N_OUT):
        # h(s) = b0[0] a0 + b0[1] a1 + rest = Hq;  h'(s) sdot = (b1[0] a0 + b1[1] a1 + rest') sdot = Hv
        rest0, rest1 = 0.0, 0.0
        for k in range(M - 1):
            beta = p[I_U + i * (M - 1) + k]
            rest0 += b0[2 + k] * beta
            rest1 += b1[2 + k] * beta
        c0 = Hq[i] - rest0
        c1 = Hv[i] / sdot - rest1
        det = b0[0] * b1[1] - b0[1] * b1[0]
        p[I_ALPHA0 + i] = (c0 * b1[1] - b0[1] * c1) / det
        p[I_ALPHA1 + i] = (b0[0] * c1 - c0 * b1[0]) / det


@njit(**_HELPER)
def _ground(p):
    return p[I_U + N_OUT * (int(p[I_DEGREE]) - 1) + 2]  # d: after u


def guards(q, v, points, p, g):
    foot_x, foot_z = points[0, 0], points[0, 2]
    # strike: the swing foot coming down through the landing height d (the spec's guard) ahead of
    # the stance foot (the HZD switching surface: swing foot height = d with the foot in front).
    # Behind the stance foot the swing foot is over the ground it left and the stance foot's,
    # not over the landing ground: after a step down it starts above the stance foot, so a
    # step up that follows (d >= its starting height) is no landing there. Behind, the guard
    # is raised by the foot's distance behind the stance foot (continuous: a guard that jumps
    # is seen or missed depending on where the integrator's steps end, and the engines would
    # disagree), so a foot that is still below d as it reaches the stance foot crosses zero
    # there: a strike short of min_strike_distance, i.e. it scuffed (into the riser). A guard
    # that starts non-positive is armed once it is positive.
    g[0] = foot_z - _ground(p) + max(0.0, -foot_x)
    g[1] = v[0] + 0.5 * v[1]  # phase rate: the stance leg stopped (fell backward)
    g[2] = points[1, 2] - p[I_MIN_HIP_HEIGHT]  # hip height above the fall threshold


def strike_check(points, p):
    return (
        1 if points[0, 0] < p[I_MIN_STRIKE_DISTANCE] else 0
    )  # the foot came down behind min_strike_distance: it scuffed


def step_geometry(points):
    return points[0, 0], 0.0


@ROBOTS.add("planar_biped")
class PlanarBiped(WalkingRobot):
    """The five-link biped; its once-per-step inputs are the Bezier coefficients beta and the phase range."""

    Params = PlanarBipedParams
    name = "planar_biped"
    pivot_coordinate = 0  # the stance shin's absolute angle turns the whole robot about the foot
    state_names = (
        "stance_shin",
        "stance_knee",
        "stance_hip",
        "swing_hip",
        "swing_knee",
        "stance_shin_rate",
        "stance_knee_rate",
        "stance_hip_rate",
        "swing_hip_rate",
        "swing_knee_rate",
    )
    disturbance_names = ("ground_height",)  # m: terrain height d under the landing foot, relative to the stance foot
    joint_names = ("stance_knee", "stance_hip", "swing_hip", "swing_knee")
    impact_rows = (0, 2)
    guards_spec = (
        Guard("foot_strike", "strike"),
        Guard("phase_rate", "fall", "fell_backward"),  # stalled: not enough momentum to finish the step
        Guard("hip_height", "fall", "hip_too_low"),
    )
    strike_fall_reasons = ("scuffed",)  # the swing foot came down short of min_strike_distance
    outputs = ("LA_st", "LA_sw", "KA_st", "KA_sw")
    control_uses_dynamics = True  # the decoupling matrix LgLf h = J_y M^-1 B

    control = staticmethod(control)
    step_start = staticmethod(step_start)
    guards = staticmethod(guards)
    strike_check = staticmethod(strike_check)
    step_geometry = staticmethod(step_geometry)

    def __init__(self, params: PlanarBipedParams | None = None):
        super().__init__(params or PlanarBipedParams())
        M = self.params.bezier_degree
        self.input_names = tuple(f"beta_{o}_{k}" for o in self.outputs for k in range(2, M + 1)) + (
            "theta_min",
            "theta_max",
        )
        self.max_step_time = self.params.max_step_time
        self.kernel_scratch = 3 * (M + 1) + 5 * N_OUT + 5 * N_OUT + 50 + 20  # see _scratch
        self.contact_friction = self.params.ground_friction
        foot = Point("swing_foot", "swing_shin", (0.0, 0.0, -self.params.length_shin))
        self.guard_points = (foot, Point("hip", "torso", (0.0, 0.0, 0.0)))
        self.impact_points = (foot,)

    # ---- MultibodyPlants ------------------------------------------------------------------
    def _add_body(self, plant, name, mass, com_z, inertia):
        from pydrake.multibody.tree import RotationalInertia, SpatialInertia

        # Planar motion about y: only Iyy matters; Ixx = Iyy, Izz small keep it physically valid.
        rot = RotationalInertia(inertia, inertia, 0.01 * inertia)
        return plant.AddRigidBody(name, SpatialInertia.MakeFromCentralInertia(mass, [0.0, 0.0, com_z], rot))

    def _add_biped(self, plant, parent_frame):
        from pydrake.math import RigidTransform
        from pydrake.multibody.tree import FixedOffsetFrame, RevoluteJoint

        p = self.params
        lt, ls = p.length_thigh, p.length_shin
        # Stance leg built upward from the foot, swing leg downward from the hip.
        stance_shin = self._add_body(plant, "stance_shin", p.mass_shin, ls - p.com_shin, p.inertia_shin)
        stance_thigh = self._add_body(plant, "stance_thigh", p.mass_thigh, lt - p.com_thigh, p.inertia_thigh)
        torso = self._add_body(plant, "torso", p.mass_torso, p.com_torso, p.inertia_torso)
        swing_thigh = self._add_body(plant, "swing_thigh", p.mass_thigh, -p.com_thigh, p.inertia_thigh)
        swing_shin = self._add_body(plant, "swing_shin", p.mass_shin, -p.com_shin, p.inertia_shin)
        y = [0.0, 1.0, 0.0]
        at = lambda name, body, z: plant.AddFrame(
            FixedOffsetFrame(name, body.body_frame(), RigidTransform([0.0, 0.0, z]))
        )
        joints = [
            RevoluteJoint("stance_ankle", parent_frame, stance_shin.body_frame(), y),
            RevoluteJoint("stance_knee", at("stance_knee_on_shin", stance_shin, ls), stance_thigh.body_frame(), y),
            RevoluteJoint("stance_hip", at("stance_hip_on_thigh", stance_thigh, lt), torso.body_frame(), y),
            RevoluteJoint("swing_hip", torso.body_frame(), swing_thigh.body_frame(), y),
            RevoluteJoint("swing_knee", at("swing_knee_on_thigh", swing_thigh, -lt), swing_shin.body_frame(), y),
        ]
        joints = [plant.AddJoint(j) for j in joints]  # use the plant's own references
        for j in joints[1:]:
            act = plant.AddJointActuator(j.name(), j)
            act.set_default_gear_ratio(p.gear_ratio)
            act.set_default_rotor_inertia(p.rotor_inertia)
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -p.gravity])

    def build_single_support_plant(self):
        return pinned_plant(self._add_biped)

    def build_impact_plant(self):
        return planar_impact_plant(self._add_biped)

    def impact_embedding(self) -> np.ndarray:
        return np.vstack([np.zeros((2, 5)), np.eye(5)])

    def leg_swap(self) -> np.ndarray:
        # Absolute angles a = A q: (shin_st, thigh_st, torso, thigh_sw, shin_sw) -> (shin_sw, thigh_sw, torso,
        # thigh_st, shin_st).
        A = np.tril(np.ones((5, 5)))
        P = np.eye(5)[::-1]
        S = np.linalg.solve(A, P @ A)
        return np.block([[S, np.zeros((5, 5))], [np.zeros((5, 5)), S]])

    def split_inputs(self, u: np.ndarray) -> tuple[np.ndarray, float, float]:
        """u = [beta (output-major), theta_min, theta_max] -> (beta as 4 x (M - 1), theta_min, theta_max)."""
        M = self.params.bezier_degree
        u = np.asarray(u, float)
        if u.shape != (len(self.input_names),):
            raise ValueError(
                f"planar_biped inputs: expected {len(self.input_names)} numbers (beta, then theta_min, "
                f"theta_max), got shape {u.shape}"
            )
        return u[:-2].reshape(N_OUT, M - 1), float(u[-2]), float(u[-1])

    def tau(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The phase tau of positions q (last axis: coordinates) under the gait u's designed range."""
        _, th_min, th_max = self.split_inputs(u)
        return (self.phase(q) - th_min) / (th_max - th_min)

    def step_tau(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The phase tau the control law uses along one step, positions q (rows: the step from its start).

        The designed range unless ``phase_start = impact``, where the step's own start replaces
        theta_min (tau = 0 at q[0]); on a periodic orbit that starts at theta_min the two agree.
        """
        if self.params.phase_start != "impact":
            return self.tau(q, u)
        _, _, th_max = self.split_inputs(u)
        theta = self.phase(q)
        return (theta - theta[0]) / (th_max - theta[0])

    def pre_impact_state(self, u: np.ndarray, theta_dot: float) -> np.ndarray:
        """The state at tau = 1 on the virtual constraints, for a phase rate (rad/s).

        There h_d = alpha_M and dh_d/dtau = M (alpha_M - alpha_{M-1}), both columns of beta
        (M >= 3), so the end of every step on the zero dynamics is fixed by u and the
        phase rate alone: solves H0 q = alpha_M, PHASE q = theta_max and
        H0 v = M (alpha_M - alpha_{M-1}) theta_dot / dtheta, PHASE v = theta_dot.
        """
        M = self.params.bezier_degree
        if M < 3:
            raise ValueError(f"pre_impact_state needs bezier_degree >= 3 (alpha_M-1 must be a design column), got {M}")
        b, th_min, th_max = self.split_inputs(u)
        A = np.vstack([H0, PHASE])
        q = np.linalg.solve(A, np.concatenate([b[:, -1], [th_max]]))
        dh = M * (b[:, -1] - b[:, -2])
        v = np.linalg.solve(A, np.concatenate([dh * theta_dot / (th_max - th_min), [theta_dot]]))
        return np.concatenate([q, v])

    @staticmethod
    def phase(q: np.ndarray) -> np.ndarray:
        """The phase variable theta (rad) of positions (or its rate, of velocities); last axis: coordinates."""
        return np.asarray(q) @ PHASE

    @staticmethod
    def knee_bend(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Knee flexion (stance, swing) in rad, positive = human-like; last axis: coordinates."""
        q = np.asarray(q)
        return -q[..., 1], q[..., 4]

    def constants(self) -> np.ndarray:
        p = self.params
        head = [
            p.kp,
            p.kd,
            1.0 if p.law == "full" else 0.0,
            p.motor_torque_limit * p.gear_ratio,
            float(p.bezier_degree),
            p.min_hip_height,
            p.min_strike_distance,
            1.0 if p.phase_start == "impact" else 0.0,
        ]
        return np.array(head + [0.0] * (2 * N_OUT))  # alpha0, alpha1: filled by step_start
