"""The fast engine: the robot's model generated from its MultibodyPlant and compiled with the loop.

The single-support and impact plants go through ``codegen`` (Drake's symbolic scalar type,
no hand-derived equations); the robot's kernels (``control``, ``guards``,
``step_geometry``) are compiled as they are; ``compiled_loop`` supplies the integrator,
event location, strike reset and bout loop. All of it is one generated module per robot
model, keyed by a hash of its inputs and cached on disk with numba's machine code.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
import time
from pathlib import Path

import numpy as np

from ..contract import Outcome, StepInfo, StepMap, StepTrace, WalkingRobot, input_limits
from . import codegen
from .settings import CompiledEngineSettings

_LOOP_SOURCE = Path(__file__).with_name("compiled_loop.py")


def array_source(name: str, a: np.ndarray, dtype: str = "np.float64") -> str:
    return f"{name} = np.array({np.asarray(a).tolist()!r}, dtype={dtype})\n"


def kernel_import_source(robot: WalkingRobot, kernel: str, inline: str = "always") -> str:
    fn = getattr(type(robot), kernel)
    return (
        f"from {fn.__module__} import {fn.__name__} as _py_{kernel}\n"
        f"{kernel} = njit(cache=True, error_model='numpy', inline={inline!r})(_py_{kernel})\n"
    )


METHODS = {"dp5": 0, "dop853": 1}


def _lin(terms) -> str:
    """Source of sum(coef * K[j, i]) over the nonzero coefficients."""
    parts = [f"{float(c)!r} * K[{j}, i]" for j, c in terms if c != 0.0]
    return " + ".join(parts) if parts else "0.0"


def _stages_source(A: np.ndarray, C: np.ndarray) -> str:
    """The method's ``_stages`` (see compiled_loop.py) with its table baked in, and its nodes RK_C.

    One function holds every stage: straight-line arguments per row (a branch on the row),
    then the one call of the right-hand side, which is inlined there. The robot's dynamics
    thus appears once in the module (compile time), with no call per stage (run time).
    """
    L = [
        "",
        array_source("RK_C", C),
        "# Stage bounds are passed as elements of this array, not as literals: numba compiles a",
        "# function once per distinct literal argument, and _stages inlines the whole dynamics.",
        "_ROWS = np.arange(32, dtype=np.int64)",
        "",
        "# Without numba's reference counting (_nrt=False): it allocates nothing.",
        "@njit(cache=True, error_model='numpy', nogil=True, _nrt=False)",
        "def _stages(t, y, h, p, K, first, last, ytmp, y1, D, tau, qb, vb):",
        "    m = y.shape[0]",
        "    for s in range(first, last):",
        "        if s == 0:",
        "            for i in range(m):",
        "                ytmp[i] = y[i]",
    ]
    for st in range(1, A.shape[0]):
        L += [
            f"        elif s == {st}:",
            "            for i in range(m):",
            f"                ytmp[i] = y[i] + h * ({_lin(enumerate(A[st, :st]))})",
        ]
    L += [
        "        if s == FSAL:",
        "            for i in range(m):",
        "                y1[i] = ytmp[i]",
        "        rhs_into(t + RK_C[s] * h, ytmp, p, K, s, D, tau, qb, vb)",
        "",
        "",
    ]
    return "\n".join(L) + _STEP_CONTROL


# The step and its size control, and the bouts' once-per-step law (the loop defines SAFETY, R_NONFINITE and
# R_MIN_STEP, the method's aliases EXPO and FSAL). A robot's own loop may call _rk_attempt; compiled_loop.py writes
# the control out, which measured 5-10 % faster on the compass gait's short steps than calling it (inlined or not).
_STEP_CONTROL = '''
@njit(cache=True, error_model='numpy', nogil=True, _nrt=False)
def _rk_step(t, y, h, p, K, ytmp, y1, D, tau, qb, vb):
    """One step of size h from (t, y) with K[0] = f(t, y): fills y1 and K[1..FSAL]."""
    _stages(t, y, h, p, K, _ROWS[1], _ROWS[FSAL + 1], ytmp, y1, D, tau, qb, vb)


@njit(cache=True, error_model='numpy', nogil=True, _nrt=False)
def _rk_attempt(t, y, h, h_min, tol, p, K, ytmp, y1, D, tau, qb, vb):
    """Try a step of size h: (code, error norm, h). Code 0: accepted (h unchanged); 1: rejected,
    retry with the smaller h returned; R_NONFINITE or R_MIN_STEP (< 0): the step size fell below h_min."""
    _rk_step(t, y, h, p, K, ytmp, y1, D, tau, qb, vb)
    e = _rk_error(y, y1, h, K, tol)
    if not np.isfinite(e):
        h *= 0.25
        return (R_NONFINITE if h < h_min else 1), e, h
    if e > 1.0:
        h *= max(0.2, SAFETY * e ** -EXPO)
        return (R_MIN_STEP if h < h_min else 1), e, h
    return 0, e, h


@njit(cache=True, error_model='numpy', nogil=True)
def _policy_into(p, nc, x, x_star, u_star, K, lo, hi, input_index, u_base):
    """The once-per-step inputs into their places in p (both loops' bouts): u_base, with
    u[input_index[j]] = clip(u*_j - K_j (x - x*), lo_j, hi_j)."""
    for i in range(u_base.shape[0]):
        p[nc + i] = u_base[i]
    nu, nx = K.shape
    for j in range(nu):
        u = u_star[j]
        for i in range(nx):
            u -= K[j, i] * (x[i] - x_star[i])
        p[nc + input_index[j]] = min(hi[j], max(lo[j], u))


@njit(cache=True, error_model='numpy', nogil=True, inline='always')
def _rk_next_h(h, e, rejected):
    """The step after an accepted one of error e (not grown right after a rejection: Hairer)."""
    grow = min(5.0, SAFETY * e ** -EXPO) if e > 0.0 else 5.0
    return h * (min(1.0, grow) if rejected else grow)

'''


_DP5_ERROR_AND_DENSE = '''
_E1, _E3, _E4, _E5, _E6, _E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                                22.0 / 525.0, -1.0 / 40.0)



@njit(cache=True, error_model='numpy', nogil=True)
def _dp5_error(y, y1, h, K, tol):
    """RMS of the embedded 4th-order error estimate, scaled by tol (1 + |y|)."""
    m = y.shape[0]
    e = 0.0
    for i in range(m):
        err = h * (_E1 * K[0, i] + _E3 * K[2, i] + _E4 * K[3, i] + _E5 * K[4, i] + _E6 * K[5, i] + _E7 * K[6, i])
        sc = tol + tol * max(abs(y[i]), abs(y1[i]))
        e += (err / sc) ** 2
    return np.sqrt(e / m)


# Dormand-Prince continuous extension (Hairer, Norsett & Wanner), order 4.
_D1, _D3, _D4 = -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0, -10690763975.0 / 1880347072.0
_D5, _D6, _D7 = 701980252875.0 / 199316789632.0, -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0


@njit(cache=True, error_model='numpy', nogil=True)
def _dp5_dense_coefficients(t, y, y1, h, p, K, R, ytmp, D, tau, qb, vb):
    """R[0..4] such that y(t + theta h) = R0 + th (R1 + (1 - th) (R2 + th (R3 + (1 - th) R4)))."""
    for i in range(y.shape[0]):
        d = y1[i] - y[i]
        b = h * K[0, i] - d
        R[0, i] = y[i]
        R[1, i] = d
        R[2, i] = b
        R[3, i] = d - h * K[6, i] - b
        R[4, i] = h * (_D1 * K[0, i] + _D3 * K[2, i] + _D4 * K[3, i] + _D5 * K[4, i] + _D6 * K[5, i] + _D7 * K[6, i])


@njit(cache=True, error_model='numpy', nogil=True)
def _dp5_dense(R, th, out):
    for i in range(out.shape[0]):
        out[i] = R[0, i] + th * (R[1, i] + (1.0 - th) * (R[2, i] + th * (R[3, i] + (1.0 - th) * R[4, i])))


'''


def dp5_source() -> str:
    """DP5's stage arguments, from SciPy's table of Dormand-Prince 5(4) (row 6: the solution), its
    error estimate and its continuous extension (order 4)."""
    from scipy.integrate._ivp.rk import RK45

    n = RK45.n_stages
    A = np.zeros((n + 1, n + 1))
    A[:n, : n - 1] = RK45.A
    A[n, :n] = RK45.B
    return (
        "\n# ---- Dormand-Prince 5(4), generated by plants.engines.compiled ----"
        + _stages_source(A, np.append(RK45.C, 1.0))
        + _DP5_ERROR_AND_DENSE
    )


def dop853_source() -> str:
    """DOP853's stage arguments, error norm and dense output, with the coefficients baked in.

    The numbers are read from SciPy's table of Dormand-Prince 8(5,3) (Hairer, Norsett &
    Wanner) at generation time; the code is ours. Row 12 of the table is the solution,
    rows 13-15 the extra stages of the continuous extension.
    """
    from scipy.integrate._ivp import dop853_coefficients as dc

    A, C, E3, E5, D = dc.A, dc.C, dc.E3, dc.E5, dc.D
    ns, nx = dc.N_STAGES, dc.N_STAGES_EXTENDED
    assert A.shape == (nx, nx) and np.allclose(A[ns, :ns], dc.B) and C[ns] == 1.0
    jit = "@njit(cache=True, error_model='numpy', nogil=True)"
    L = [
        "",
        "# ---- Dormand-Prince 8(5,3), generated by plants.engines.compiled ----",
        _stages_source(A, C),
        jit,
        "def _dop853_error(y, y1, h, K, tol):",
        '    """Hairer\'s scaled error norm of the step, from its 5th- and 3rd-order estimates."""',
        "    m = y.shape[0]",
        "    s5 = 0.0",
        "    s3 = 0.0",
        "    for i in range(m):",
        "        sc = tol + tol * max(abs(y[i]), abs(y1[i]))",
        f"        e5 = ({_lin(enumerate(E5))}) / sc",
        f"        e3 = ({_lin(enumerate(E3))}) / sc",
        "        s5 += e5 * e5",
        "        s3 += e3 * e3",
        "    if s5 == 0.0 and s3 == 0.0:",
        "        return 0.0",
        "    return abs(h) * s5 / np.sqrt((s5 + 0.01 * s3) * m)",
        "",
        "",
        jit,
        "def _dop853_dense_coefficients(t, y, y1, h, p, K, R, ytmp, D, tau, qb, vb):",
        '    """R[0..7] of the 7th-order continuous extension (three more stages into K[13..15])."""',
        f"    _stages(t, y, h, p, K, _ROWS[{ns + 1}], _ROWS[{nx}], ytmp, ytmp, D, tau, qb, vb)",
        "    m = y.shape[0]",
        "    for i in range(m):",
        "        dy = y1[i] - y[i]",
        "        R[0, i] = y[i]",
        "        R[1, i] = dy",
        "        R[2, i] = h * K[0, i] - dy",
        f"        R[3, i] = 2.0 * dy - h * (K[{ns}, i] + K[0, i])",
    ]
    L += [f"        R[{4 + r}, i] = h * ({_lin(enumerate(D[r]))})" for r in range(D.shape[0])]
    L += [
        "",
        "",
        jit,
        "def _dop853_dense(R, x, out):",
        '    """out <- the continuous extension at x = (t - t_step) / h in [0, 1]."""',
        "    x1 = 1.0 - x",
        "    for i in range(out.shape[0]):",
        "        out[i] = R[0, i] + x * (R[1, i] + x1 * (R[2, i] + x * (R[3, i] + x1 * (R[4, i] + x * (R[5, i]"
        " + x1 * (R[6, i] + x * R[7, i]))))))",
        "",
        "",
    ]
    return "\n".join(L)


DP5_ALIASES = """
# ---- the integrator of this module: Dormand-Prince 5(4) ----
METHOD, EXPO, FSAL = DP5, 1.0 / 5.0, 6
_rk_error, _rk_dense_coefficients, _rk_dense = _dp5_error, _dp5_dense_coefficients, _dp5_dense
"""
DOP853_ALIASES = """
# ---- the integrator of this module: Dormand-Prince 8(5,3) ----
METHOD, EXPO, FSAL = DOP853, 1.0 / 8.0, 12
_rk_error, _rk_dense_coefficients, _rk_dense = _dop853_error, _dop853_dense_coefficients, _dop853_dense
"""


def build_module(robot: WalkingRobot, cache_dir: str | None = None, method: str = "dop853"):
    """Generate (or load from the cache) and import the compiled module of ``robot`` with ``method``.

    Only that integrator is in the module, so only it is compiled.
    """
    if method not in METHODS:
        raise ValueError(f"engine.method must be one of {sorted(METHODS)}, not {method!r}")
    t0 = time.perf_counter()
    ss_plant, im_plant = robot.build_single_support_plant(), robot.build_impact_plant()
    ss = codegen.load_plant_functions(
        ss_plant, list(robot.guard_points), None, cache_dir, f"{robot.name}_single_support", warmup=False
    )
    im = codegen.load_plant_functions(
        im_plant, list(robot.impact_points), None, cache_dir, f"{robot.name}_impact", warmup=False
    )
    n_rows = len(robot.impact_rows)
    impact_rows = [3 * k + r for k in range(len(robot.impact_points)) for r in robot.impact_rows]
    assert len(impact_rows) == n_rows * len(robot.impact_points)
    kernels_module = sys.modules[type(robot).control.__module__]
    header = [
        f'"""Compiled model of robot {robot.name!r}: generated by plants.engines.compiled. Do not edit."""\n',
        "import numpy as np\nfrom numba import njit\n\n",
        f"from {ss.__name__} import dynamics_into as ss_dynamics_into, points_into as ss_points_into\n",
        f"from {im.__name__} import mass_matrix_into as im_mass_matrix_into\n",
        f"from {im.__name__} import point_jacobians_into as im_point_jacobians_into\n",
        f"from {im.__name__} import dynamics_head_into as im_dynamics_head_into\n",
        *(kernel_import_source(robot, k) for k in ("control", "step_start", "guards", "strike_check", "step_geometry")),
        f"NQ, NV = {ss_plant.num_positions()}, {ss_plant.num_velocities()}\n",
        f"NA = {ss_plant.num_actuators()}\n",
        f"NG = {len(robot.guards_spec)}\n",
        f"NPTS = {len(robot.guard_points)}\n",
        f"CONTROL_USES_DYNAMICS = {bool(robot.control_uses_dynamics)}\n",
        f"STRIKE = {[g.kind for g in robot.guards_spec].index('strike')}\n",
        array_source("IS_FALL_GUARD", [g.kind == "fall" for g in robot.guards_spec], "np.bool_"),
        array_source("B_ACT", ss_plant.MakeActuationMatrix()),
        array_source("E_IMP", robot.impact_embedding()),
        array_source("S_SWAP", robot.leg_swap()),
        array_source("IMPACT_ROWS", impact_rows, "np.int64"),
        f"NPTS_IMP = {len(robot.impact_points)}\n",
        f"N_STRIKE_CHECKS = {len(robot.strike_fall_reasons)}\n",
        f"NSCRATCH = {int(robot.kernel_scratch)}\n",
        f"CONTACT_CHECK = {bool(robot.contact_friction > 0.0)}\n",
        # the coordinate whose generalized momentum is the angular momentum about the stance foot (-1: not tracked)
        f"PIVOT_ROW = {-1 if robot.pivot_coordinate is None else int(robot.pivot_coordinate)}\n",
        dop853_source() if method == "dop853" else dp5_source(),
        "\n# ---- the loop (plants/engines/compiled_loop.py) ----\n",
    ]
    loop = _LOOP_SOURCE.read_text()
    source = "".join(header) + loop + (DOP853_ALIASES if method == "dop853" else DP5_ALIASES)
    mod = import_module_source(source, kernels_module, cache_dir, f"{robot.name}_robot_{method}")
    mod.BUILD_INFO = {
        "path": mod.__file__,
        "seconds_to_import": time.perf_counter() - t0,
        "single_support": ss.CODEGEN_INFO,
        "impact": im.CODEGEN_INFO,
    }
    return mod


def import_module_source(source: str, kernels_module, cache_dir: str | None, stem: str):
    """Write a generated module (atomically, once) as ``<cache>/<stem>_<digest>.py`` and import it;
    the digest covers its source and the robot kernels' module, so numba's cache next to it is
    never stale."""
    digest = hashlib.sha256((source + inspect.getsource(kernels_module)).encode()).hexdigest()[:16]
    cache = Path(cache_dir) if cache_dir else codegen.default_cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    path = cache / f"{stem}_{digest}.py"
    if not path.exists():
        codegen.write_source(path, source)
    return codegen.import_source(path, f"_legsim_{stem}_{digest}")


# the columns of a bout's per-step records (``bout_records``), before the positive work per actuated joint (J)
RECORD_NAMES = ("period", "step_length", "step_width", "speed", "impact_loss", "min_angular_momentum")


class CompiledStepMap(StepMap):
    """The step map on compiled code; ``bout`` runs a whole closed-loop bout in one call."""

    Settings = CompiledEngineSettings

    def __init__(self, robot: WalkingRobot, **settings):
        from ..params import from_mapping

        self.robot = robot
        self.settings = from_mapping(CompiledEngineSettings, settings, "engine")
        s = self.settings
        self.module = build_module(robot, s.cache_dir, s.method)
        self._settings = np.array(
            [
                s.tolerance,
                s.first_step,
                s.max_step,
                s.min_step,
                robot.max_step_time,
                float(s.max_integrator_steps),
                s.zeno_period,
                0.0,
                float(robot.contact_friction),
            ]
        )
        self._nrec = self.module.N_REC_FIXED + self.module.NA
        self.record_names = RECORD_NAMES + tuple(f"work_{j}" for j in robot.joint_names)
        t0 = time.perf_counter()
        # the probe step compiles (or loads) the machine code
        p = robot.kernel_params(np.asarray(self.zero_input(), float), np.asarray(self.zero_disturbance(), float))
        status, h = self.module.step_probe(np.asarray(robot.x_guess(), float), p, self._settings)
        if s.probe_first_step and status == self.module.STEP and 0.0 < h < np.inf:
            # the first step would otherwise be small and then grow into a rejected one
            self._settings[1] = min(h, s.max_step)
        self.step(robot.x_guess(), self.zero_input(), self.zero_disturbance())
        self.module.BUILD_INFO["seconds_to_first_step"] = time.perf_counter() - t0

    def _reason(self, status: int, reason: int) -> str:
        m = self.module
        if status == m.STEP:
            return ""
        if reason == len(self.robot.guards_spec) + len(self.robot.strike_fall_reasons):
            return "hit_riser"  # bout_terrain: the landing height kept changing (the foot came down on an edge)
        if reason == len(self.robot.guards_spec) + len(self.robot.strike_fall_reasons) + 1:
            # bout_terrain on a linear profile: no landing height agreed with where the foot landed in 40 tries
            # (the foot's path nearly parallel to the slope: it grazes the ground)
            return "landing_not_found"
        if reason >= len(self.robot.guards_spec):
            return self.robot.strike_fall_reasons[reason - len(self.robot.guards_spec)]
        if reason >= 0:
            return self.robot.guards_spec[reason].reason
        return {
            m.R_STALL: "stall",
            m.R_ZENO: "zeno",
            m.R_BUDGET: "integrator step budget",
            m.R_SLIP: "slipped",
            m.R_LIFTOFF: "lifted_off",
            m.R_MIN_STEP: "integrator minimum step size",
            m.R_NONFINITE: "non-finite state",
        }[reason]

    def _outcome(self, status: int) -> Outcome:
        m = self.module
        return {m.STEP: Outcome.STEP, m.FALL: Outcome.FALL, m.SOLVER_FAILURE: Outcome.SOLVER_FAILURE}[status]

    def _info(self, status: int, reason: int, rec: np.ndarray) -> StepInfo:
        if status != self.module.STEP:
            return StepInfo(self._outcome(status), self._reason(status, reason))
        n = self.module.N_REC_FIXED
        extras = {} if np.isnan(rec[5]) else {"min_angular_momentum": float(rec[5])}
        return StepInfo(
            Outcome.STEP,
            period=float(rec[0]),
            speed=float(rec[3]),
            step_length=float(rec[1]),
            step_width=float(rec[2]),
            impact_loss=float(rec[4]),
            time=float(rec[0]),
            positive_work=dict(zip(self.robot.joint_names, map(float, rec[n:]))),
            extras=extras,
        )

    def step(self, x, u, w):
        rec = np.empty(self._nrec)
        p = self.robot.kernel_params(np.asarray(u, float), np.asarray(w, float))
        x_next, status, reason, _ = self.module.step(np.asarray(x, float), p, self._settings, rec)
        return x_next, self._info(status, reason, rec)

    def impact(self, x_pre: np.ndarray) -> tuple[np.ndarray, float]:
        """The strike (inelastic impact on the open chain, then the leg swap) at a pre-impact
        state: (post-impact state, kinetic energy lost in J)."""
        m = self.module
        nvi, nri = m.NVI, m.NRI
        x = np.asarray(x_pre, float)
        out = np.empty(m.NQ + m.NV)
        ke0, ke1 = m.impact_reset(
            x[: m.NQ].copy(),
            x[m.NQ :].copy(),
            out,
            np.empty((nvi, nvi)),
            np.empty((3 * m.NPTS_IMP, nvi)),
            np.empty((nvi + nri, nvi + nri + 1)),
            np.empty(2 * nvi),
        )
        return out, float(ke0 - ke1)

    def trace(
        self,
        x,
        u,
        w,
        dt: float = 0.005,
        max_samples: int = 4000,
        p: np.ndarray | None = None,
        contact_check: bool = True,
    ) -> StepTrace:
        """One step from x sampled every dt seconds, with torques, ground reaction and points.

        ``p``: the kernel parameter vector to use instead of ``robot.kernel_params(u, w)``
        (gait design changes entries such as the torque limit); it is not modified.
        ``contact_check=False``: no slip / lift-off falls (a design constrains the ground
        reaction smoothly instead).
        """
        if not dt > 0.0:
            raise ValueError(f"trace: dt must be > 0 s, not {dt!r}")
        m = self.module
        p = np.array(self.robot.kernel_params(np.asarray(u, float), np.asarray(w, float)) if p is None else p, float)
        settings = self._settings.copy()
        settings[7] = dt
        if not contact_check:
            settings[8] = 0.0
        rec = np.empty(self._nrec)
        x_next, status, reason, tr = m.step_trace(np.asarray(x, float), p, settings, rec, int(max_samples))
        extra = np.empty((len(tr), m.NA + m.NB + 3 * m.NPTS))
        m.trace_quantities(tr, p, extra)
        n = m.NQ + m.NV
        return StepTrace(
            t=tr[:, 0],
            x=tr[:, 1 : 1 + n],
            work=tr[:, 1 + n :],
            torque=extra[:, : m.NA],
            grf=extra[:, m.NA : m.NA + m.NB],
            points=extra[:, m.NA + m.NB :].reshape(len(tr), m.NPTS, 3),
            p=p,
            x_next=x_next,
            info=self._info(status, reason, rec),
        )

    def _u_base(self, u_base) -> np.ndarray:
        return np.zeros(len(self.robot.input_names)) if u_base is None else np.asarray(u_base, float)

    def bout_records(self, x0, x_star, u_star, K, limits, input_index, W, u_base=None):
        """The closed-loop bout in compiled code with every completed step's record: (steps, Outcome, reason,
        records (steps x [period, step length, step width, speed, impact loss (J), min. angular momentum about
        the stance foot (kg m^2/s; NaN unless the robot has a pivot_coordinate), positive work per actuator]))."""
        W = np.ascontiguousarray(W, float)
        records = np.full((len(W), self._nrec), np.nan)
        lo, hi = input_limits(limits, len(input_index))
        steps, status, reason, _ = self.module.bout(
            np.asarray(x0, float),
            self.robot.constants(),
            np.asarray(x_star, float),
            np.asarray(u_star, float),
            np.asarray(K, float),
            lo,
            hi,
            np.asarray(input_index, np.int64),
            self._u_base(u_base),
            W,
            self._settings,
            records,
        )
        return steps, self._outcome(status), self._reason(status, reason), records[:steps]

    def bout(self, x0, x_star, u_star, K, limits, input_index, W, u_base=None):
        """Closed-loop bout in compiled code: (steps, Outcome, reason, mean work per step, mean speed)."""
        steps, outcome, reason, done = self.bout_records(x0, x_star, u_star, K, limits, input_index, W, u_base)
        n = self.module.N_REC_FIXED
        work = {j: float(done[:, n + a].mean()) for a, j in enumerate(self.robot.joint_names)} if steps else {}
        speed = float(done[:, 3].mean()) if steps else float("nan")
        return steps, outcome, reason, work, speed

    def bout_terrain(
        self,
        x0,
        x_star,
        u_star,
        K,
        limits,
        input_index,
        terrain,
        n_steps: int,
        length_guess: float | None = None,
        disturbance: str = "ground_height",
        u_base=None,
    ):
        """Closed-loop bout over a ground profile (``terrain``: ``edges``, ``heights`` and ``profile``, as a study's
        terrain model has them).

        Returns (steps, Outcome, reason, records (steps x record), stance feet (steps x 2)).
        """
        names = list(self.robot.disturbance_names)
        if disturbance not in names:
            raise ValueError(f"robot {self.robot.name!r} has no disturbance {disturbance!r} (has {names})")
        records = np.full((n_steps, self._nrec), np.nan)
        feet = np.full((n_steps, 2), np.nan)
        guess = float(length_guess) if length_guess is not None else 0.5
        steps, status, reason, _ = self.module.bout_terrain(
            np.asarray(x0, float),
            self.robot.constants(),
            np.asarray(x_star, float),
            np.asarray(u_star, float),
            np.asarray(K, float),
            *input_limits(limits, len(input_index)),
            np.asarray(input_index, np.int64),
            self._u_base(u_base),
            np.zeros(len(names)),
            names.index(disturbance),
            np.asarray(terrain.edges, float),
            np.asarray(terrain.heights, float),
            terrain.profile == "linear",
            guess,
            int(n_steps),
            self._settings,
            records,
            feet,
        )
        return steps, self._outcome(status), self._reason(status, reason), records[:steps], feet[:steps]
