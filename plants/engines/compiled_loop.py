"""The compiled engine's simulation loop, compiled together with one robot's generated model.

This file is not imported on its own: ``plants.engines.compiled`` appends its source to a
generated module that defines, for one robot,

    NQ, NV, NA, NG, STRIKE        sizes and the index of the strike guard
    IS_FALL_GUARD                 bool array: guard k is a fall guard
    B_ACT (NV x NA)               actuation matrix;  QDOT_IS_V must be True (revolute/prismatic trees)
    E_IMP (NVI x NV), S_SWAP      impact embedding and leg swap
    IMPACT_ROWS                   rows of the stacked impact-point Jacobians that stick
    NPTS                          number of guard points
    CONTROL_USES_DYNAMICS         the robot's control kernel reads D (else D is not filled yet)
    NSCRATCH                      floats of kernel workspace at the end of p (robot.kernel_scratch)
    CONTACT_CHECK                 robot.contact_friction > 0: after every accepted integrator step the
                                  stance foot's ground reaction must push (lift-off) and stay in the
                                  friction cone of settings[8] (slip); False: the check is not compiled
    ss_dynamics_into(x, D)        single-support plant: D = [M(q) | tau_g(q) - C(q, v) v], x = [q, v, ...]
    ss_points_into(q, P)          its guard points
    im_mass_matrix_into(qi, M), im_point_jacobians_into(qi, J), im_dynamics_head_into(xi, D)
                                  impact plant (NPTS_IMP points; its base coordinates, those
                                  E_IMP does not reach, first, with their origin at the stance foot)
    _dop853_error, _dop853_dense_coefficients, _dop853_dense
                                  Dormand-Prince 8(5,3) error and dense output
                                  (generated with its coefficients; only in a DOP853 module)
    control(t, q, v, p, D, tau), step_start(q, v, p), guards(q, v, points, p, g), strike_check(points, p),
    step_geometry(points)         the robot's kernels
                                  (strike_check's reason k > 0 is reported as reason NG + k - 1)

and, after this file, the integrator it was generated for (one module per robot and method):

    METHOD, EXPO, FSAL            DP5 or DOP853, 1 / (order + 1) of the step size controller,
                                  the row of K holding f(t + h, y1)
    _stages, RK_C                 that method's stages (see below) and nodes
    _rk_error, _rk_dense_coefficients, _rk_dense
                                  aliases of that method's error norm and dense output

and compiles everything with numba (``cache=True``), so a whole bout runs without
returning to Python. Integration is Dormand-Prince 8(5,3) (the default) or 5(4) with error
control; only the chosen method is compiled. An event is located on the step's continuous
extension (Illinois; order 7 resp. 4), then reached by a step of exactly that length, so
the event state has the integrator's accuracy rather than an interpolant's. Nothing is
allocated per walking step: ``step`` allocates one workspace (``bout`` one per bout).
``step_trace`` also samples the step on the dense output, and ``trace_quantities`` gives
the torques, ground reaction and guard points along such a trace (gait design, plots).
"""
import numpy as np
from numba import njit

# Status of a step; reasons >= 0 are the index of the fall guard that fired.
STEP, FALL, SOLVER_FAILURE = 0, 1, 2
R_STALL, R_ZENO, R_BUDGET, R_MIN_STEP, R_NONFINITE, R_SLIP, R_LIFTOFF = -1, -2, -3, -4, -5, -6, -7
# settings = [tolerance, first step (s), max step (s), min step (s), max step time (s),
#             integrator step budget, zeno period (s), trace sample interval (s; step_trace),
#             ground friction coefficient of the contact check (0: off; only with CONTACT_CHECK)]
#            (the method is fixed per generated module)
DP5, DOP853 = 0, 1
SAFETY = 0.9  # step size controller: h <- h SAFETY (1 / err)^(1 / (order + 1))
# record = [period, step length, step width, speed, impact loss, min. angular momentum about the stance
#           foot (NaN unless the robot names its PIVOT_ROW), positive work per actuator...]
N_REC_FIXED = 6

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


@njit(**_JIT)
def _cholesky_inplace(A, n):
    """A[:n, :n] <- its lower Cholesky factor (upper part left alone); False if not positive definite."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    return True


@njit(**_JIT)
def _chol_solve_col(L, n, B, c):
    """B[:, c] <- (L L^T)^-1 B[:, c], L the lower factor in L[:n, :n]."""
    for i in range(n):
        s = B[i, c]
        for k in range(i):
            s -= L[i, k] * B[k, c]
        B[i, c] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = B[i, c]
        for k in range(i + 1, n):
            s -= L[k, i] * B[k, c]
        B[i, c] = s / L[i, i]


@njit(**_JIT)
def _ldl_solve_inplace(A, n, c):
    """A[:, c] <- A[:n, :n]^-1 A[:, c] for SPD A[:n, :n] (overwritten by L D L^T, no square roots).

    False if A[:n, :n] is not positive definite.
    """
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k] * A[k, k]
        if not d > 0.0:
            return False
        A[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k] * A[k, k]
            A[i, j] = s * inv
    for i in range(n):
        s = A[i, c]
        for k in range(i):
            s -= A[i, k] * A[k, c]
        A[i, c] = s
    for i in range(n):
        A[i, c] /= A[i, i]
    for i in range(n - 1, -1, -1):
        s = A[i, c]
        for k in range(i + 1, n):
            s -= A[k, i] * A[k, c]
        A[i, c] = s
    return True


@njit(inline="always", **_JIT)
def rhs_into(t, y, p, out, r, D, tau, qb, vb):
    """out[r] <- d/dt [q, v, positive work per actuator] at (t, y) (inlined into _stages).

    D (NV x NV+1), tau (NA), qb (NQ), vb (NV) are scratch; rows and slices are not taken
    here (a view costs reference counting on every call).
    """
    for i in range(NQ):
        qb[i] = y[i]
    for i in range(NV):
        vb[i] = y[NQ + i]
    if not CONTROL_USES_DYNAMICS:  # a compile-time constant: one branch is compiled
        control(t, qb, vb, p, D, tau)  # D is not read: the law runs beside the dynamics
    ss_dynamics_into(y, D)
    if CONTROL_USES_DYNAMICS:
        control(t, qb, vb, p, D, tau)  # before D's last column becomes the acceleration
    for i in range(NV):
        s = D[i, NV]
        for a in range(NA):
            s += B_ACT[i, a] * tau[a]
        D[i, NV] = s
    if NV == 2:  # closed form: one division on the critical path instead of three in a chain
        m00, m01, m11 = D[0, 0], D[0, 1], D[1, 1]
        det = m00 * m11 - m01 * m01
        ok = m00 > 0.0 and det > 0.0
        if ok:
            inv = 1.0 / det
            f0, f1 = D[0, NV], D[1, NV]
            D[0, NV] = (m11 * f0 - m01 * f1) * inv
            D[1, NV] = (m00 * f1 - m01 * f0) * inv
    else:
        ok = _ldl_solve_inplace(D, NV, NV)
    if not ok:
        for i in range(out.shape[1]):
            out[r, i] = np.nan
        return
    for i in range(NQ):
        out[r, i] = y[NQ + i]  # QDOT_IS_V
    for i in range(NV):
        out[r, NQ + i] = D[i, NV]
    for a in range(NA):
        jv = 0.0
        for i in range(NV):
            jv += B_ACT[i, a] * y[NQ + i]
        out[r, NQ + NV + a] = max(0.0, tau[a] * jv)


# _stages(t, y, h, p, K, first, last, ytmp, y1, D, tau, qb, vb), generated per method (it
# comes before this file): K[s] <- f(t + c_s h, y + h sum_j a_sj K[j]) for the rows s = first
# .. last - 1 of the method's table. Row FSAL is the solution of the step: its argument is
# also stored in y1, so that K[FSAL] = f(t + h, y1) (first-same-as-last); rows after it are
# the extra stages of the continuous extension. Row 0 (c = 0) gives K[0] = f(t, y). It is
# the only caller of rhs_into, which is inlined there.


@njit(**_JIT)
def _guard_values(y, p, pts, g, qb, vb):
    """g <- the guards at state y (pts, qb, vb are scratch: the guard points, q and v)."""
    for i in range(NQ):
        qb[i] = y[i]
    for i in range(NV):
        vb[i] = y[NQ + i]
    ss_points_into(qb, pts)
    guards(qb, vb, pts, p, g)


@njit(**_JIT)
def _locate(R, ga, gb, p, k, tol_th, ys, pts, g, qb, vb):
    """theta in (0, 1] at which guard k reaches zero on the step's dense output, by Illinois.

    ga > 0 and gb <= 0 are its values at the start and the end of the step.
    """
    a, b, fa, fb = 0.0, 1.0, ga, gb
    side = 0
    for _ in range(100):
        if b - a <= tol_th:
            break
        th = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not (a < th < b):
            th = 0.5 * (a + b)
        _rk_dense(R, th, ys)
        _guard_values(ys, p, pts, g, qb, vb)
        fs = g[k]
        if fs > 0.0:
            a, fa = th, fs
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            b, fb = th, fs
            if side == 1:
                fa *= 0.5
            side = 1
        if fs == 0.0:
            break
    return b


NVI = E_IMP.shape[0]
NRI = IMPACT_ROWS.shape[0]


@njit(**_JIT)
def impact_reset(q, v, x_next, Mi, Jall, Z, qv):
    """Inelastic strike on the open chain, then the leg swap, into x_next: (KE before, KE after).

    Mi (NVI x NVI), Jall (3 NPTS_IMP x NVI), Z (NVI + NRI x NVI + NRI + 1), qv (2 NVI) are scratch.
    On failure x_next is NaN.
    """
    for r in range(NVI):
        a, b = 0.0, 0.0
        for j in range(NQ):
            a += E_IMP[r, j] * q[j]
            b += E_IMP[r, j] * v[j]
        qv[r], qv[NVI + r] = a, b
    qi, vi = qv[:NVI], qv[NVI:]
    im_mass_matrix_into(qi, Mi)
    im_point_jacobians_into(qi, Jall)
    ke0 = 0.0
    for r in range(NVI):
        s = 0.0
        for j in range(NVI):
            s += Mi[r, j] * vi[j]
            Z[r, j] = Mi[r, j]
        ke0 += 0.5 * vi[r] * s
    if not _cholesky_inplace(Z, NVI):
        x_next[:] = np.nan
        return np.nan, np.nan
    # Z[:NVI, NVI + c] <- M^-1 J^T column c; G = J M^-1 J^T in Z[NVI:, NVI:NVI + NRI], J vi next to it
    for c in range(NRI):
        s = 0.0
        for j in range(NVI):
            Z[j, NVI + c] = Jall[IMPACT_ROWS[c], j]
            s += Jall[IMPACT_ROWS[c], j] * vi[j]
        Z[NVI + c, NVI + NRI] = s
        _chol_solve_col(Z, NVI, Z, NVI + c)
    for a in range(NRI):
        for b in range(NRI):
            s = 0.0
            for j in range(NVI):
                s += Jall[IMPACT_ROWS[a], j] * Z[j, NVI + b]
            Z[NVI + a, NVI + b] = s
    G = Z[NVI:, NVI:]
    if not _cholesky_inplace(G, NRI):
        x_next[:] = np.nan
        return np.nan, np.nan
    _chol_solve_col(G, NRI, G, NRI)
    ke1 = 0.0
    for r in range(NVI):
        s = vi[r]
        for c in range(NRI):
            s -= Z[r, NVI + c] * G[c, NRI]
        qv[r] = s  # vi_plus (qi is no longer needed)
    for r in range(NVI):
        s = 0.0
        for j in range(NVI):
            s += Mi[r, j] * qv[j]
        ke1 += 0.5 * qv[r] * s
    n = NQ + NV
    for i in range(n):
        s = 0.0
        for j in range(NQ):
            s += S_SWAP[i, j] * q[j]
        for j in range(NV):
            vp = 0.0
            for r in range(NVI):
                vp += E_IMP[r, j] * qv[r]
            s += S_SWAP[i, NQ + j] * vp
        x_next[i] = s
    return ke0, ke1


@njit(**_JIT)
def _workspace(n_trace=0):
    """Scratch for _step; n_trace > 0 rows of trace buffer make _step sample the step."""
    m = NQ + NV + NA
    return (np.empty((16, m)), np.empty((8, m)), np.empty((5, m)), np.empty((NV, NV + 1)), np.empty(NA),
            np.empty((NPTS, 3)), np.empty((3, NG)), np.empty((NVI, NVI)), np.empty((3 * NPTS_IMP, NVI)),
            np.empty((NVI + NRI, NVI + NRI + 1)), np.empty(2 * NVI), np.empty(NQ), np.empty(NV),
            np.empty(NG, np.bool_), np.empty(2 * NVI), np.empty((NH, NVI + 1)), np.empty(NB),
            np.empty(3), np.empty((n_trace, 1 + m)))


@njit(**_JIT)
def step(x, p, settings, record):
    """One walking step from the section state x; fills record, returns (x_next, status, reason, n_steps)."""
    x_next = np.empty(NQ + NV)
    status, reason, steps = _step(x, p, settings, record, x_next, _workspace(0))
    return x_next, status, reason, steps


@njit(**_JIT)
def step_trace(x, p, settings, record, max_samples):
    """step, sampling the continuous phase every settings[7] s on the dense output.

    Returns (x_next, status, reason, trace) with trace rows [t, q, v, positive work per
    actuator]: t = 0, the sample times, then the state just before the strike (or where
    the step ended); at most max_samples rows (sampling stops when they are used up).
    p is left as the step used it (with what step_start re-fitted).
    """
    x_next = np.empty(NQ + NV)
    ws = _workspace(max_samples)
    status, reason, _ = _step(x, p, settings, record, x_next, ws)
    return x_next, status, reason, ws[-1][:int(ws[-2][1])].copy()


NB = NVI - NV  # the impact plant's base coordinates (before the embedded ones): the stance foot
NH = min(3, NVI)  # rows of im_dynamics_head_into (codegen.HEAD_ROWS)


@njit(**_JIT)
def _ground_reaction(y, K, row, xi, Di, f):
    """f[:NB] <- the ground reaction on the stance foot at state y with accelerations K[row, NQ:NQ + NV].

    The generalized force on the impact plant's base coordinates (whose origin is the stance
    foot) that holds the foot still: rows 0..NB-1 of M_i qdd_i - (tau_g - C v)_i. xi (2 NVI)
    and Di (NH x NVI + 1) are scratch.
    """
    for r in range(NVI):
        a, b = 0.0, 0.0
        for j in range(NQ):
            a += E_IMP[r, j] * y[j]
        for j in range(NV):
            b += E_IMP[r, j] * y[NQ + j]
        xi[r], xi[NVI + r] = a, b
    im_dynamics_head_into(xi, Di)  # rows 0..NB-1 (and up to HEAD_ROWS) are all it needs
    for bb in range(NB):
        g = -Di[bb, NVI]
        for r in range(NVI):
            qdd = 0.0
            for j in range(NV):
                qdd += E_IMP[r, j] * K[row, NQ + j]
            g += Di[bb, r] * qdd
        f[bb] = g


@njit(**_JIT)
def _contact_lost(f, mu):
    """R_LIFTOFF if the stance foot's normal force (last base row) is not positive, R_SLIP if the
    tangential force exceeds mu times it, else 0."""
    fn = f[NB - 1]
    if not fn > 0.0:
        return R_LIFTOFF
    ft = 0.0
    for bb in range(NB - 1):
        ft += f[bb] * f[bb]
    return R_SLIP if np.sqrt(ft) > mu * fn else 0


@njit(**_JIT)
def trace_quantities(trace, p, out):
    """Per trace row: out = [joint torque (NA), ground reaction on the stance foot (NB), guard points (NPTS x 3)].

    The torque is the control law's at p (so at the torque limit in p); the ground reaction
    is the generalized force on the impact plant's base coordinates (whose origin is the
    stance foot) that holds the foot still: rows 0..NB-1 of M_i qdd_i - (tau_g - C v)_i,
    with qdd from the single-support dynamics under that torque.
    """
    m = NQ + NV + NA
    K = np.empty((1, m))
    D = np.empty((NV, NV + 1))
    tau = np.empty(NA)
    qb, vb = np.empty(NQ), np.empty(NV)
    xi = np.empty(2 * NVI)
    Di = np.empty((NH, NVI + 1))
    f = np.empty(NB)
    pts = np.empty((NPTS, 3))
    for k in range(trace.shape[0]):
        y = trace[k, 1:1 + m]
        rhs_into(trace[k, 0], y, p, K, 0, D, tau, qb, vb)
        for a in range(NA):
            out[k, a] = tau[a]
        _ground_reaction(y, K, 0, xi, Di, f)
        for bb in range(NB):
            out[k, NA + bb] = f[bb]
        ss_points_into(qb, pts)
        for i in range(NPTS):
            for c in range(3):
                out[k, NA + NB + 3 * i + c] = pts[i, c]


@njit(**_JIT)
def step_probe(x, p, settings):
    """One walking step from x: (status, size of its second accepted integrator step, NaN if none).

    The second step is the first one the step size controller chose from an error estimate,
    so it is a good first step for walking steps that start near x.
    """
    ws = _workspace(0)
    status, _, _ = _step(x, p, settings, np.empty(N_REC_FIXED + NA), np.empty(NQ + NV), ws)
    return status, ws[-2][0]


@njit(**_JIT)
def _trace_row(t, y, trace, out):
    k = int(out[1])
    if k < trace.shape[0]:
        trace[k, 0] = t
        for i in range(y.shape[0]):
            trace[k, 1 + i] = y[i]
        out[1] = k + 1


@njit(**_JIT)
def _trace_dense(t, h, t_end, inclusive, R, trace, out, dt, ys):
    """Trace rows at the sample times out[2], out[2] + dt, ... in (t, t_end] (t_end excluded
    unless inclusive), from the dense output R of the step of size h from t."""
    while out[2] < t_end or (inclusive and out[2] == t_end):
        _rk_dense(R, (out[2] - t) / h, ys)
        _trace_row(out[2], ys, trace, out)
        out[2] += dt


@njit(**_JIT)
def _pivot_momentum(y, D):
    """Angular momentum about the stance foot, (M(q) v)[PIVOT_ROW]: the generalized momentum of the
    root coordinate that turns the whole robot about the foot (D is scratch)."""
    ss_dynamics_into(y, D)
    s = 0.0
    for j in range(NV):
        s += D[PIVOT_ROW, j] * y[NQ + j]
    return s


@njit(**_JIT)
def _step(x, p, settings, record, x_next, ws):
    """One walking step from x into x_next; returns (status, reason, n_steps).

    An event is located on the accepted step's dense output; the state at the event then
    comes from a step of exactly that length, so it has the integrator's accuracy rather
    than the interpolant's. x_next is x itself on a solver failure, the state reached on a
    fall (stall, fall guard, strike check), the post-impact state on a step or a Zeno fall.
    """
    K, R, V, D, tau, pts, G, Mi, Jall, Z, qv, qb, vb, armed, Xi, Di, Fg, out, trace = ws
    y, ytmp, y1, ye = V[0], V[1], V[2], V[3]
    g0, g1, gs = G[0], G[1], G[2]
    tol, h, h_max, h_min, t_max, budget = settings[0], settings[1], settings[2], settings[3], settings[4], settings[5]
    n = NQ + NV
    m = n + NA
    for i in range(n):
        y[i] = x[i]
        x_next[i] = x[i]
    for i in range(NQ):
        qb[i] = x[i]
    for i in range(NV):
        vb[i] = x[NQ + i]
    step_start(qb, vb, p)  # the robot may re-fit entries of p to the section state
    for i in range(n, m):
        y[i] = 0.0
    t = 0.0
    _stages(t, y, 0.0, p, K, _ROWS[0], _ROWS[1], ytmp, y1, D, tau, qb, vb)  # K[0] = f(0, y)
    _guard_values(y, p, pts, g0, qb, vb)
    for k in range(NG):
        armed[k] = g0[k] > 0.0
    record[:] = np.nan
    # the minimum angular momentum about the stance foot over the step, sampled at its start, after
    # every accepted integrator step and at the strike (a compile-time choice: robots without a pivot skip it)
    l_min = _pivot_momentum(y, D) if PIVOT_ROW >= 0 else np.nan
    out[0] = np.nan  # the size of the second accepted step's attempt (step_probe)
    tracing = trace.shape[0] > 0
    if tracing:  # out[1]: trace rows used, out[2]: the next sample time
        out[1], out[2] = 0.0, settings[7]
        _trace_row(0.0, y, trace, out)
    steps = 0
    rejected = False  # the last attempt was rejected: do not grow the step right after (Hairer)
    while True:  # the step-size control is written out here, not _rk_attempt: 5-10 % of the compass gait's speed
        if steps >= budget:
            return SOLVER_FAILURE, R_BUDGET, steps
        if t >= t_max:
            x_next[:] = y[:n]
            return FALL, R_STALL, steps
        h = min(h, h_max, t_max - t)
        _rk_step(t, y, h, p, K, ytmp, y1, D, tau, qb, vb)
        e = _rk_error(y, y1, h, K, tol)
        if not np.isfinite(e):
            h *= 0.25
            if h < h_min:
                return SOLVER_FAILURE, R_NONFINITE, steps
            continue
        if e > 1.0:
            h *= max(0.2, SAFETY * e ** -EXPO)
            rejected = True
            if h < h_min:
                return SOLVER_FAILURE, R_MIN_STEP, steps
            continue
        steps += 1
        if steps == 2:
            out[0] = h
        _guard_values(y1, p, pts, g1, qb, vb)
        first, th_first = -1, 1.0
        for k in range(NG):
            if armed[k] and g1[k] <= 0.0:
                if first < 0:
                    _rk_dense_coefficients(t, y, y1, h, p, K, R, ytmp, D, tau, qb, vb)
                th = _locate(R, g0[k], g1[k], p, k, 1e-13, ye, pts, gs, qb, vb)
                if first < 0 or th < th_first:
                    first, th_first = k, th
        if first >= 0:
            s_first = th_first * h
            if tracing:
                _trace_dense(t, h, t + s_first, False, R, trace, out, settings[7], ytmp)
            _rk_step(t, y, s_first, p, K, ytmp, ye, D, tau, qb, vb)
            te = t + s_first
            if tracing:
                _trace_row(te, ye, trace, out)
            _guard_values(ye, p, pts, gs, qb, vb)
            for k in range(NG):  # a fall that coincides with the strike is still a fall
                if IS_FALL_GUARD[k] and armed[k] and gs[k] <= 0.0:
                    x_next[:] = ye[:n]
                    return FALL, k, steps
            if IS_FALL_GUARD[first]:
                x_next[:] = ye[:n]
                return FALL, first, steps
            check = strike_check(pts, p)
            if check > 0:
                x_next[:] = ye[:n]
                return FALL, NG + check - 1, steps
            length, width = step_geometry(pts)
            if PIVOT_ROW >= 0:
                l_min = min(l_min, _pivot_momentum(ye, D))
            ke0, ke1 = impact_reset(ye[:NQ], ye[NQ:n], y1, Mi, Jall, Z, qv)
            for i in range(n):
                if not np.isfinite(y1[i]):
                    return SOLVER_FAILURE, R_NONFINITE, steps
            x_next[:] = y1[:n]
            record[0], record[1], record[2] = te, length, width
            record[3], record[4], record[5] = length / te, ke0 - ke1, l_min
            record[N_REC_FIXED:N_REC_FIXED + NA] = ye[n:]
            if te < settings[6]:
                return FALL, R_ZENO, steps
            return STEP, 0, steps
        if tracing:
            _rk_dense_coefficients(t, y, y1, h, p, K, R, ytmp, D, tau, qb, vb)
            _trace_dense(t, h, t + h, True, R, trace, out, settings[7], ytmp)
        if CONTACT_CHECK and settings[8] > 0.0:  # CONTACT_CHECK: compile time (robots without it
            _ground_reaction(y1, K, FSAL, Xi, Di, Fg)  # compile none of this); settings[8]: the friction
            lost = _contact_lost(Fg, settings[8])  # coefficient of this call (0: off); K[FSAL] = f(t + h, y1)
            if lost != 0:
                x_next[:] = y1[:n]
                return FALL, lost, steps
        t += h
        y[:] = y1
        K[0, :] = K[FSAL, :]
        if PIVOT_ROW >= 0:
            l_min = min(l_min, _pivot_momentum(y, D))
        for k in range(NG):  # a guard that started non-positive is armed once it is positive
            armed[k] = armed[k] or g1[k] > 0.0  # (as Drake's positive-then-non-positive witnesses)
        g0[:] = g1
        grow = min(5.0, SAFETY * e ** -EXPO) if e > 0.0 else 5.0
        h *= min(1.0, grow) if rejected else grow
        rejected = False


@njit(**_JIT)
def bout(x0, consts, x_star, u_star, K, lo, hi, input_index, u_base, W, settings, records):
    """Iterate the closed loop u = clip(u* - K (x - x*)) over the disturbance rows W (the inputs
    not controlled stay at u_base).

    Returns (steps completed, status of the last step, its reason, final state); records[k]
    holds step k's record.
    """
    nc, nw, n_inputs = consts.shape[0], W.shape[1], u_base.shape[0]
    p = np.zeros(nc + n_inputs + nw + NSCRATCH)
    p[:nc] = consts
    ws = _workspace(0)
    x = x0.copy()
    x_next = np.empty_like(x)
    for k in range(W.shape[0]):
        _policy_into(p, nc, x, x_star, u_star, K, lo, hi, input_index, u_base)
        p[nc + n_inputs:nc + n_inputs + nw] = W[k]
        status, reason, _ = _step(x, p, settings, records[k], x_next, ws)
        x, x_next = x_next, x
        if status != STEP:
            return k, status, reason, x
    return W.shape[0], STEP, 0, x


@njit(**_JIT)
def _terrain_height(edges, heights, linear, x):
    """Ground height at x through the breakpoints (edges, heights); 0 before edges[0].

    linear: the polyline through (0, 0) and the breakpoints, level after the last; else
    steps: heights[k] from edges[k] on (a riser at each edge).
    """
    k = np.searchsorted(edges, x, side="right")
    if not linear:
        return 0.0 if k == 0 else heights[k - 1]
    if k == edges.shape[0]:
        return heights[k - 1] if k > 0 else 0.0
    x0, h0 = (0.0, 0.0) if k == 0 else (edges[k - 1], heights[k - 1])
    return h0 + (heights[k] - h0) * (x - x0) / (edges[k] - x0)


@njit(**_JIT)
def bout_terrain(x0, consts, x_star, u_star, K, lo, hi, input_index, u_base, w_base, gh, edges, heights, linear,
                 length_guess, n_max, settings, records, feet):
    """Like bout, over a ground profile instead of per-step disturbance rows.

    The landing height (disturbance entry gh, relative to the stance foot) of each step is
    the profile's height where the swing foot lands. It is guessed from the last step
    length; when the foot lands where the profile's height differs, the step is taken again
    with the height found there until the two agree to 1e-9 m. On a stepped profile (eight
    tries) a landing that keeps changing its height is a landing onto an edge, i.e. into a
    riser: a fall (reason NG + number of strike checks). On a linear profile the landing
    height is a root of landed-minus-assumed height: secant steps, kept inside the bracket
    once one is found (bisection otherwise), up to 40 tries (the step length can change by
    several metres per metre of landing height, so a plain fixed-point update oscillates);
    one that still does not agree is a fall (reason NG + number of strike checks + 1: the
    foot's path grazes the slope). The ground under the swing foot
    before it lands is not checked against the profile. feet[k] = (x, z) of the stance foot at the start of step k. Returns
    (steps, status, reason, final state).
    """
    nc, nw, n_inputs = consts.shape[0], w_base.shape[0], u_base.shape[0]
    p = np.zeros(nc + n_inputs + nw + NSCRATCH)
    ws = _workspace(0)
    x = x0.copy()
    x_try = np.empty_like(x)
    xs, zs, length = 0.0, 0.0, length_guess
    for k in range(n_max):
        feet[k, 0], feet[k, 1] = xs, zs
        d = _terrain_height(edges, heights, linear, xs + length) - zs
        status, reason = STEP, 0
        d_prev, r_prev = np.nan, np.nan
        d_pos, d_neg = np.nan, np.nan  # landing heights whose mismatch was positive / negative (a bracket)
        tries = 40 if linear else 8
        for attempt in range(tries):
            p[:nc] = consts
            _policy_into(p, nc, x, x_star, u_star, K, lo, hi, input_index, u_base)
            p[nc + n_inputs:nc + n_inputs + nw] = w_base
            p[nc + n_inputs + gh] = d
            status, reason, _ = _step(x, p, settings, records[k], x_try, ws)
            if status != STEP:
                break
            r = _terrain_height(edges, heights, linear, xs + records[k, 1]) - zs - d  # landed minus assumed
            if abs(r) <= 1e-9:
                break
            if attempt == tries - 1:  # on an edge (hit_riser), or no landing found on a linear profile
                status, reason = FALL, NG + N_STRIKE_CHECKS + (1 if linear else 0)
                break
            d_next = d + r
            if linear:
                if r > 0.0:
                    d_pos = d
                else:
                    d_neg = d
                if attempt > 0 and r != r_prev:
                    d_next = d - r * (d - d_prev) / (r - r_prev)  # secant on the landing mismatch
                if not (np.isnan(d_pos) or np.isnan(d_neg)):
                    a, b = min(d_pos, d_neg), max(d_pos, d_neg)
                    if not (a < d_next < b):
                        d_next = 0.5 * (a + b)  # the secant left the bracket: bisect it
            d_prev, r_prev = d, r
            d = d_next
        if status != STEP:
            return k, status, reason, x_try
        x[:] = x_try
        length = records[k, 1]
        xs += length
        zs += d
    return n_max, STEP, 0, x
