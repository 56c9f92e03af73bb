"""The step-map contract shared by every robot and engine, and the hybrid-model description engines consume.

A robot describes its hybrid dynamics as data plus small array kernels:

* a continuous-time MultibodyPlant for single support (``time_step = 0``), whose mass
  matrix, bias, gravity and actuation give the within-step dynamics;
* named points on that plant whose world positions feed the guards;
* guards (witness functions): one ``strike`` guard ends the step, ``fall`` guards end
  the bout with a reason;
* an open-chain MultibodyPlant for the impact, the points that stick at the strike, and
  linear maps from single-support coordinates into it and back with the legs swapped;
* kernels written in plain NumPy over arrays (``control``, ``guards``), so that a
  compiled engine can compile the very same functions.

Engines (``plants.engines``) turn a description into a ``StepMap`` with
``step(x, u, w) -> (x_next, StepInfo)`` from one Poincare section to the next. A robot
whose step has several contact phases brings its own engine pair (``WalkingRobot.engines``).
What a step map may offer beyond ``step`` is a declared protocol (``RecordsSteps``).
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np


class Outcome(str, enum.Enum):
    """How one step ended. A fall and a solver failure are never folded together."""

    STEP = "step"  # reached the next Poincare section
    FALL = "fall"  # the walker fell; ``StepInfo.reason`` says how
    SOLVER_FAILURE = "solver_failure"  # the numerics failed; says nothing about the walker


@dataclass
class StepInfo:
    """What one step did. Units: s, m, m/s, J."""

    outcome: Outcome
    reason: str = ""  # empty for a normal step; the fall or failure otherwise
    period: float = float("nan")  # s, section to section
    speed: float = float("nan")  # m/s, step_length / period
    step_length: float = float("nan")  # m, horizontal distance between the feet at the strike
    step_width: float = 0.0  # m, lateral distance between the feet at the strike (0 if planar)
    positive_work: dict[str, float] = field(default_factory=dict)  # J per actuated joint
    impact_loss: float = float("nan")  # J of kinetic energy lost at the strike
    time: float = float("nan")  # s, time at which the step (or the fall) ended
    extras: dict[str, float] = field(default_factory=dict)  # robot-specific per-step numbers

    @property
    def fell(self) -> bool:
        return self.outcome is Outcome.FALL

    @property
    def ok(self) -> bool:
        return self.outcome is Outcome.STEP


@dataclass(frozen=True)
class StepTrace:
    """One step sampled along its continuous phase (``CompiledStepMap.trace``).

    Rows: t = 0, every sample interval, then the state just before the strike (or where
    the step ended). ``p`` is the kernel parameter vector as the step used it (after
    ``step_start``); ``torque`` the control law's joint efforts there (N m), ``grf`` the
    ground reaction on the stance foot ((x, z) for a planar robot; N), ``points`` the
    robot's guard points in world (rows x 3, m).
    """

    t: np.ndarray  # (n,) s
    x: np.ndarray  # (n, nx) [q, v]
    work: np.ndarray  # (n, nu_joints) J of positive work so far, per actuated joint
    torque: np.ndarray  # (n, na) N m
    grf: np.ndarray  # (n, nb) N
    points: np.ndarray  # (n, n_points, 3) m
    p: np.ndarray
    x_next: np.ndarray
    info: StepInfo


@dataclass(frozen=True)
class Point:
    """A point fixed on a body, given in that body's frame (m)."""

    name: str
    body: str
    offset: tuple[float, float, float]


@dataclass(frozen=True)
class Guard:
    """A witness function of the step: it fires when its value goes from positive to <= 0."""

    name: str
    kind: str  # "strike": ends the step and triggers the impact; "fall": ends the bout; for robots with
    #            several contact phases also "section" (the step ends there) and "phase" (a contact change)
    reason: str = ""  # for a fall: the reason recorded


class WalkingRobot(ABC):
    """The hybrid model of one walking robot, independent of the engine that simulates it.

    Subclasses fill the class attributes and implement the builders and kernels. The
    state at the Poincare section is ``x = [q, v]`` of the single-support plant, taken
    just after the strike and the leg swap.
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]  # once-per-step parameters the low-level control accepts
    disturbance_names: tuple[str, ...]  # per-step disturbance channels the robot accepts
    joint_names: tuple[str, ...]  # actuated joints, in actuation order (for work)
    guard_points: tuple[Point, ...]  # positions fed to ``guards`` (single-support plant)
    impact_points: tuple[Point, ...]  # points that stick at the strike (impact plant)
    impact_rows: tuple[int, ...]  # which translational directions (0 x, 1 y, 2 z) stick
    guards_spec: tuple[Guard, ...]
    strike_fall_reasons: tuple[str, ...] = ()  # falls that ``strike_check`` can report at a strike
    control_uses_dynamics: bool = False  # control reads D; if False an engine may pass D unfilled
    max_step_time: float  # s; no strike by then is a stall
    # where the once-per-step inputs can be decided (the step map's Poincare sections); a robot with more than
    # one takes the chosen one as its parameter ``section`` (``configure``)
    sections: ClassVar[tuple[str, ...]] = ("post_impact",)
    # finite-difference steps of the linearization per disturbance channel, relative to linearize.fd_step
    # (None: 1 for every channel)
    disturbance_scale: ClassVar[tuple[float, ...] | None] = None
    # engine name -> "module:StepMap class" of the robot's own engine for that name; empty: the generic
    # engines of ``plants.engines`` run it (a single-support plant, one strike per step)
    engines: ClassVar[dict[str, str]] = {}

    def __init__(self, params: Any):
        self.params = params

    def guard_values(self, q, v, points, p) -> np.ndarray:
        g = np.empty(len(self.guards_spec))
        self.guards(q, v, points, p, g)
        return g

    def efforts(self, t, q, v, p, D) -> np.ndarray:
        tau = np.empty(len(self.joint_names))
        self.control(t, q, v, p, D, tau)
        return tau

    @property
    def nq(self) -> int:
        return len(self.state_names) // 2

    @property
    def nx(self) -> int:
        return len(self.state_names)

    # ---- model builders (MultibodyPlant, continuous) ---------------------------------
    @abstractmethod
    def build_single_support_plant(self):
        """Return a finalized ``MultibodyPlant(time_step=0)`` rooted at the stance foot."""

    @abstractmethod
    def build_impact_plant(self):
        """Return a finalized open-chain ``MultibodyPlant(time_step=0)`` for the strike."""

    # ---- linear coordinate maps --------------------------------------------------------
    @abstractmethod
    def impact_embedding(self) -> np.ndarray:
        """E with v_impact = E v (and q_impact = E q): single support into the impact plant."""

    @abstractmethod
    def leg_swap(self) -> np.ndarray:
        """S with x_next = S x applied to the post-impact state: the legs change roles."""

    # ---- kernels (plain NumPy over arrays, so a compiled engine can compile them) -----
    # The kernels' parameter vector is p = [constants(), u, w, scratch]: robot constants, then the
    # once-per-step inputs (input_names order), then the disturbance (disturbance_names order),
    # then kernel_scratch floats of workspace.
    @abstractmethod
    def constants(self) -> np.ndarray:
        """Robot constants the kernels read (the head of p)."""

    kernel_scratch = 0  # floats after [constants, u, w] in p that the kernels may use as workspace
    # > 0: the compiled engine checks the stance foot's ground reaction after every accepted
    # integrator step (a fall 'lifted_off' if it pulls, 'slipped' if it leaves this friction cone)
    contact_friction = 0.0
    # the coordinate that turns the whole robot about the stance foot (a root pivot joint): its generalized
    # momentum (M v)[k] is the angular momentum about the foot, whose minimum over each step the compiled
    # engine records (StepInfo.extras["min_angular_momentum"]); None: not tracked (it costs a dynamics call
    # per accepted integrator step)
    pivot_coordinate: int | None = None

    def kernel_params(self, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """p = [constants, u, w, scratch]: the kernels' parameter vector (scratch: kernel_scratch zeros,
        so that a kernel allocates nothing per call)."""
        return np.concatenate(
            [self.constants(), np.asarray(u, float), np.asarray(w, float), np.zeros(self.kernel_scratch)]
        )

    # Kernels are plain, self-contained functions (staticmethod-wrapped module-level functions)
    # that write into their last argument, so that compiled code allocates nothing per call:
    #   control(t, q, v, p, D, tau): tau[:] = actuator efforts (N m) within the step, given
    #       D = [M(q) | tau_g(q) - C(q, v) v] (nv x (nv + 1)) from the engine when the robot sets
    #       control_uses_dynamics (model-based laws); otherwise D may be unfilled (not read)
    #   step_start(q, v, p): at the Poincare section, before the step; may rewrite entries of p
    #       (e.g. virtual-constraint coefficients re-fitted to the post-impact state)
    #   guards(q, v, points, p, g): g[:] = values of guards_spec in order; points[k] is guard point k (m)
    #   strike_check(points, p) -> 0 for a landing, k > 0 for the fall strike_fall_reasons[k - 1]
    #   step_geometry(points) -> (step length, step width) in m from the guard points at the strike
    control: staticmethod
    step_start: staticmethod
    guards: staticmethod
    strike_check: staticmethod
    step_geometry: staticmethod

    def x_guess(self) -> np.ndarray:
        """An initial guess of the fixed point (from the robot's config)."""
        return np.asarray(self.params.x_guess, dtype=float)

    def lqr_state_weight(self, name: str) -> float:
        """The weight of section state ``name`` when design.lqr.Q is a number (times this)."""
        return 1.0

    @classmethod
    def configure(cls, params: Any, *, section: str, sensors: list[str] | None, engine: str) -> dict[str, Any]:
        """The robot parameters a study's choices set (the controller's section, the sensors it reads), as a
        mapping of updates; raises ``ConfigError`` where this robot cannot do what the config asks (e.g. a
        feature one engine lacks). Called by the config's validation, before any plant is built."""
        return {}


class StepMap(ABC):
    """``step(x, u, w) -> (x_next, info)``: one step from a Poincare section to the next."""

    robot: WalkingRobot

    @abstractmethod
    def step(self, x: np.ndarray, u: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, StepInfo]: ...

    @property
    def nx(self) -> int:
        return self.robot.nx

    @property
    def nu(self) -> int:
        return len(self.robot.input_names)

    @property
    def nw(self) -> int:
        return len(self.robot.disturbance_names)

    def zero_input(self) -> np.ndarray:
        return np.zeros(self.nu)

    def bout(self, x0, x_star, u_star, K, limits, input_index, W, u_base=None):
        """Iterate the closed loop u = clip(u* - K (x - x*)) (on the inputs ``input_index``)
        over the disturbance rows ``W``, one per step, until the rows run out or a step fails.

        ``limits``: one (low, high) for every input, or one pair per controlled input.
        ``u_base``: the robot's whole input vector, whose controlled entries the law replaces
        (default ``zero_input()``). Returns (steps completed, Outcome of the last step, its
        reason, mean positive work per step by joint, mean speed). Engines may override this
        with a faster loop.
        """
        x = np.asarray(x0, float)
        lo, hi = input_limits(limits, len(input_index))
        base = self.zero_input() if u_base is None else np.asarray(u_base, float)
        work = dict.fromkeys(self.robot.joint_names, 0.0)
        speed = 0.0
        for n in range(len(W)):
            u = closed_loop_input(x, x_star, u_star, K, lo, hi, input_index, base)
            x, info = self.step(x, u, W[n])
            if not info.ok:
                return n, info.outcome, info.reason, _per_step(work, n), speed / n if n else float("nan")
            for j, value in info.positive_work.items():
                work[j] += value
            speed += info.speed
        n = len(W)
        return n, Outcome.STEP, "", _per_step(work, n), speed / n if n else float("nan")

    def zero_disturbance(self) -> np.ndarray:
        return np.zeros(self.nw)


@runtime_checkable
class RecordsSteps(Protocol):
    """A step map whose closed-loop bout returns a record of every step it completed (compiled engines)."""

    record_names: tuple[str, ...]  # the records' columns: period, step_length, ..., work_<joint> per actuated joint

    def bout_records(self, x0, x_star, u_star, K, limits, input_index, W, u_base=None):
        """As ``StepMap.bout``: (steps completed, Outcome, reason, records (steps x record_names))."""


def closed_loop_input(x, x_star, u_star, K, lo, hi, input_index, u_base) -> np.ndarray:
    """The robot's whole input vector of the once-per-step law at section state x: u_base with the
    controlled entries clip(u* - K (x - x*), lo, hi) (what the compiled bouts' _policy_into computes)."""
    u = np.array(u_base, float)
    u[list(input_index)] = np.clip(u_star - K @ (np.asarray(x, float) - x_star), lo, hi)
    return u


def input_limits(limits, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) arrays for n inputs from one (low, high) pair or n pairs."""
    a = np.asarray(limits, float)
    if a.shape == (2,):
        a = np.tile(a, (n, 1))
    if a.shape != (n, 2):
        raise ValueError(
            f"input limits must be one (low, high) pair or {n} pairs (one per controlled input), got {limits!r}"
        )
    return np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(a[:, 1])


def _per_step(total: dict[str, float], n: int) -> dict[str, float]:
    return {k: v / n for k, v in total.items()} if n else {}


def check_step_map(step_map: StepMap, x0: np.ndarray | None = None, u: np.ndarray | None = None) -> StepInfo:
    """A public conformance check for a robot + engine; raises AssertionError on a violation.

    Checks shapes, that the map is deterministic, that outputs are finite and that the
    info fields of a normal step are filled, from x0 (default: the robot's guess) with
    input u (default: zeros). Returns the info of the checked step.
    """
    robot = step_map.robot
    assert len(robot.state_names) % 2 == 0, "state_names must list q then v"
    assert len({g.name for g in robot.guards_spec}) == len(robot.guards_spec), "guard names repeat"
    assert sum(g.kind == "strike" for g in robot.guards_spec) == 1, "exactly one strike guard"
    assert all(g.kind in ("strike", "fall", "section", "phase") for g in robot.guards_spec), (
        "guard kind: strike|fall|section|phase"
    )
    x0 = robot.x_guess() if x0 is None else np.asarray(x0, float)
    assert x0.shape == (robot.nx,), f"x has shape {x0.shape}, expected ({robot.nx},)"
    u = step_map.zero_input() if u is None else np.asarray(u, float)
    w = step_map.zero_disturbance()
    x1, info = step_map.step(x0, u, w)
    x1b, info_b = step_map.step(x0, u, w)
    assert info.outcome is Outcome.STEP, f"the guess does not take a step: {info.outcome} {info.reason}"
    assert np.all(np.isfinite(x1)), "non-finite state after a step"
    assert np.array_equal(x1, x1b) and info.period == info_b.period, "step map is not deterministic"
    assert info.period > 0 and np.isfinite(info.speed) and np.isfinite(info.step_length)
    assert set(info.positive_work) == set(robot.joint_names), "positive_work must cover every joint"
    return info
