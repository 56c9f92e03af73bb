"""The compiled engine's simulation loop, compiled together with one robot's generated model.

This file is not imported on its own: ``plants.engines.compiled`` appends its source to a
generated module that defines, for one robot,

    NQ, NV, NA, NG, STRIKE        sizes and the index of the strike guard
    IS_FALL_GUARD                 bool array: guard k is a fall guard
    B_ACT (NV x NA)               actuation matrix;  QDOT_IS_V must be True (revolute/prismatic trees)
    E_IMP (NVI x NV), S_SWAP      impact embedding and leg swap
    IMPACT_ROWS                   rows of the stacked impact-point Jacobians that stick
    NPTS                          number of guard points
    ss_mass_matrix_into(q, M), ss_bias_into(q, v, c), ss_gravity_into(q, g), ss_points_into(q, P)
                                  single-support plant
    im_mass_matrix(qi), im_point_jacobians(qi)                        impact plant
    control(t, q, v, p, tau), guards(q, v, points, p, g), strike_check(points, p),
    step_geometry(points)         the robot's kernels
                                  (strike_check's reason k > 0 is reported as reason NG + k - 1)

and compiles everything with numba (``cache=True``), so a whole bout runs without
returning to Python. Integration is Dormand-Prince 5(4) with error control; an event is
located on the step's continuous extension (Illinois), then reached by a step of exactly
that length, so the event state has the integrator's accuracy rather than an interpolant's.
"""
import numpy as np
from numba import njit

# Status of a step; reasons >= 0 are the index of the fall guard that fired.
STEP, FALL, SOLVER_FAILURE = 0, 1, 2
R_STALL, R_ZENO, R_BUDGET, R_MIN_STEP, R_NONFINITE = -1, -2, -3, -4, -5
# settings = [tolerance, first step (s), max step (s), min step (s), max step time (s),
#             integrator step budget, zeno period (s)]
N_REC_FIXED = 5  # record = [period, step length, step width, speed, impact loss, work per actuator...]

_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4, _E5, _E6, _E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                                22.0 / 525.0, -1.0 / 40.0)


_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


@njit(**_JIT)
def _cholesky(A):
    """Lower Cholesky factor of a small SPD matrix, and whether it is positive definite."""
    n = A.shape[0]
    L = np.zeros_like(A)
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if s <= 0.0:
            return L, False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return L, True


@njit(**_JIT)
def _chol_solve(L, B):
    """Solve (L L^T) X = B for a matrix B (n x m)."""
    n, m = B.shape
    X = B.copy()
    for c in range(m):
        for i in range(n):
            s = X[i, c]
            for k in range(i):
                s -= L[i, k] * X[k, c]
            X[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = X[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * X[k, c]
            X[i, c] = s / L[i, i]
    return X


@njit(**_JIT)
def _solve_spd_inplace(M, b):
    """b <- M^-1 b for SPD M (overwritten by its Cholesky factor); False if M is not SPD."""
    n = M.shape[0]
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= M[j, k] * M[j, k]
        if s <= 0.0:
            return False
        d = np.sqrt(s)
        M[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= M[i, k] * M[j, k]
            M[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= M[i, k] * b[k]
        b[i] = s / M[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= M[k, i] * b[k]
        b[i] = s / M[i, i]
    return True


@njit(**_JIT)
def rhs_into(t, y, p, out, M, h, c, tau):
    """out <- d/dt [q, v, positive work per actuator]; M, h, c, tau are scratch (NV x NV, NV, NV, NA)."""
    q = y[:NQ]
    v = y[NQ:NQ + NV]
    control(t, q, v, p, tau)
    ss_mass_matrix_into(q, M)
    ss_gravity_into(q, h)
    ss_bias_into(q, v, c)
    for i in range(NV):
        s = h[i] - c[i]
        for a in range(NA):
            s += B_ACT[i, a] * tau[a]
        h[i] = s
    if not _solve_spd_inplace(M, h):
        out[:] = np.nan
        return
    for i in range(NQ):
        out[i] = v[i]  # QDOT_IS_V
    for i in range(NV):
        out[NQ + i] = h[i]
    for a in range(NA):
        jv = 0.0
        for i in range(NV):
            jv += B_ACT[i, a] * v[i]
        out[NQ + NV + a] = max(0.0, tau[a] * jv)


@njit(**_JIT)
def _dp5(t, y, h, p, K, ytmp, y1, err, M, hv, c, tau):
    """One Dormand-Prince step of size h from (t, y) with K[0] = f(t, y).

    Fills y1, K[6] = f(t + h, y1) (first-same-as-last) and the error estimate err.
    """
    n = y.shape[0]
    for i in range(n):
        ytmp[i] = y[i] + h * (_A21 * K[0, i])
    rhs_into(t + h / 5.0, ytmp, p, K[1], M, hv, c, tau)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A31 * K[0, i] + _A32 * K[1, i])
    rhs_into(t + 3.0 * h / 10.0, ytmp, p, K[2], M, hv, c, tau)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A41 * K[0, i] + _A42 * K[1, i] + _A43 * K[2, i])
    rhs_into(t + 4.0 * h / 5.0, ytmp, p, K[3], M, hv, c, tau)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A51 * K[0, i] + _A52 * K[1, i] + _A53 * K[2, i] + _A54 * K[3, i])
    rhs_into(t + 8.0 * h / 9.0, ytmp, p, K[4], M, hv, c, tau)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A61 * K[0, i] + _A62 * K[1, i] + _A63 * K[2, i] + _A64 * K[3, i] + _A65 * K[4, i])
    rhs_into(t + h, ytmp, p, K[5], M, hv, c, tau)
    for i in range(n):
        y1[i] = y[i] + h * (_B1 * K[0, i] + _B3 * K[2, i] + _B4 * K[3, i] + _B5 * K[4, i] + _B6 * K[5, i])
    rhs_into(t + h, y1, p, K[6], M, hv, c, tau)
    for i in range(n):
        err[i] = h * (_E1 * K[0, i] + _E3 * K[2, i] + _E4 * K[3, i] + _E5 * K[4, i] + _E6 * K[5, i] + _E7 * K[6, i])


@njit(**_JIT)
def _guard_values(y, p, pts, g):
    """g <- the guards at state y (pts is scratch for the guard points)."""
    q = y[:NQ]
    ss_points_into(q, pts)
    guards(q, y[NQ:NQ + NV], pts, p, g)


# Dormand-Prince continuous extension (Hairer, Norsett & Wanner), order 4.
_D1, _D3, _D4 = -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0, -10690763975.0 / 1880347072.0
_D5, _D6, _D7 = 701980252875.0 / 199316789632.0, -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0


@njit(**_JIT)
def _dense_coefficients(y, y1, h, K, R):
    """R[0..4] such that y(t + theta h) = R0 + th (R1 + (1 - th) (R2 + th (R3 + (1 - th) R4)))."""
    for i in range(y.shape[0]):
        d = y1[i] - y[i]
        b = h * K[0, i] - d
        R[0, i] = y[i]
        R[1, i] = d
        R[2, i] = b
        R[3, i] = d - h * K[6, i] - b
        R[4, i] = h * (_D1 * K[0, i] + _D3 * K[2, i] + _D4 * K[3, i] + _D5 * K[4, i] + _D6 * K[5, i] + _D7 * K[6, i])


@njit(**_JIT)
def _dense(R, th, out):
    for i in range(out.shape[0]):
        out[i] = R[0, i] + th * (R[1, i] + (1.0 - th) * (R[2, i] + th * (R[3, i] + (1.0 - th) * R[4, i])))


@njit(**_JIT)
def _locate(R, ga, gb, p, k, tol_th, ys, pts, g):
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
        _dense(R, th, ys)
        _guard_values(ys, p, pts, g)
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


@njit(**_JIT)
def impact_reset(q, v):
    """Inelastic strike on the open chain, then the leg swap: (x_next, KE before, KE after)."""
    qi = E_IMP @ q
    vi = E_IMP @ v
    Mi = im_mass_matrix(qi)
    J = im_point_jacobians(qi)[IMPACT_ROWS, :]
    L, ok = _cholesky(Mi)
    x_next = np.empty(NQ + NV)
    if not ok:
        x_next[:] = np.nan
        return x_next, np.nan, np.nan
    MinvJt = _chol_solve(L, np.ascontiguousarray(J.T))
    G = J @ MinvJt
    Lg, ok = _cholesky(G)
    lam = _chol_solve(Lg, (J @ vi).reshape(-1, 1))[:, 0]
    vi_plus = vi - MinvJt @ lam
    ke0 = 0.5 * vi @ (Mi @ vi)
    ke1 = 0.5 * vi_plus @ (Mi @ vi_plus)
    x_next[:NQ] = q
    x_next[NQ:] = E_IMP.T @ vi_plus
    return S_SWAP @ x_next, ke0, ke1


@njit(**_JIT)
def step(x, p, settings, record):
    """One walking step from the section state x; fills record, returns (x_next, status, reason, n_steps).

    An event is located on the accepted step's dense output; the state at the event then
    comes from a Dormand-Prince step of exactly that length, so it has the integrator's
    accuracy rather than the interpolant's.
    """
    tol, h, h_max, h_min, t_max, budget = settings[0], settings[1], settings[2], settings[3], settings[4], settings[5]
    n = NQ + NV
    m = n + NA
    y = np.zeros(m)
    y[:n] = x
    K = np.empty((7, m))
    R = np.empty((5, m))
    ytmp, y1, ye, err = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    M, hv, c, tau = np.empty((NV, NV)), np.empty(NV), np.empty(NV), np.empty(NA)
    pts, g0, g1, gs = np.empty((NPTS, 3)), np.empty(NG), np.empty(NG), np.empty(NG)
    t = 0.0
    rhs_into(t, y, p, K[0], M, hv, c, tau)
    _guard_values(y, p, pts, g0)
    armed = g0 > 0.0
    record[:] = np.nan
    steps = 0
    while True:
        if steps >= budget:
            return x, SOLVER_FAILURE, R_BUDGET, steps
        if t >= t_max:
            return y[:n].copy(), FALL, R_STALL, steps
        h = min(h, h_max, t_max - t)
        _dp5(t, y, h, p, K, ytmp, y1, err, M, hv, c, tau)
        e = 0.0
        for i in range(m):
            sc = tol + tol * max(abs(y[i]), abs(y1[i]))
            e += (err[i] / sc) ** 2
        e = np.sqrt(e / m)
        if not np.isfinite(e):
            h *= 0.25
            if h < h_min:
                return x, SOLVER_FAILURE, R_NONFINITE, steps
            continue
        if e > 1.0:
            h *= max(0.2, 0.9 * e ** -0.2)
            if h < h_min:
                return x, SOLVER_FAILURE, R_MIN_STEP, steps
            continue
        steps += 1
        _guard_values(y1, p, pts, g1)
        first, th_first = -1, 1.0
        for k in range(NG):
            if armed[k] and g1[k] <= 0.0:
                if first < 0:
                    _dense_coefficients(y, y1, h, K, R)
                th = _locate(R, g0[k], g1[k], p, k, 1e-13, ye, pts, gs)
                if first < 0 or th < th_first:
                    first, th_first = k, th
        if first >= 0:
            s_first = th_first * h
            _dp5(t, y, s_first, p, K, ytmp, ye, err, M, hv, c, tau)
            te = t + s_first
            _guard_values(ye, p, pts, gs)
            for k in range(NG):  # a fall that coincides with the strike is still a fall
                if IS_FALL_GUARD[k] and armed[k] and gs[k] <= 0.0:
                    return ye[:n].copy(), FALL, k, steps
            if IS_FALL_GUARD[first]:
                return ye[:n].copy(), FALL, first, steps
            q = np.ascontiguousarray(ye[:NQ])
            v = np.ascontiguousarray(ye[NQ:n])
            check = strike_check(pts, p)
            if check > 0:
                return ye[:n].copy(), FALL, NG + check - 1, steps
            length, width = step_geometry(pts)
            x_next, ke0, ke1 = impact_reset(q, v)
            if not np.all(np.isfinite(x_next)):
                return x, SOLVER_FAILURE, R_NONFINITE, steps
            record[0], record[1], record[2] = te, length, width
            record[3], record[4] = length / te, ke0 - ke1
            record[N_REC_FIXED:N_REC_FIXED + NA] = ye[n:]
            if te < settings[6]:
                return x_next, FALL, R_ZENO, steps
            return x_next, STEP, 0, steps
        t += h
        y[:] = y1
        K[0, :] = K[6, :]
        g0[:] = g1
        h *= min(5.0, 0.9 * e ** -0.2) if e > 0.0 else 5.0


@njit(**_JIT)
def bout(x0, consts, x_star, u_star, K, lo, hi, input_index, n_inputs, W, settings, records):
    """Iterate the closed loop u = clip(u* - K (x - x*)) over the disturbance rows W.

    Returns (steps completed, status of the last step, its reason, final state); records[k]
    holds step k's record.
    """
    nc, nw = consts.shape[0], W.shape[1]
    p = np.zeros(nc + n_inputs + nw)
    p[:nc] = consts
    x = x0.copy()
    for k in range(W.shape[0]):
        u = u_star - K @ (x - x_star)
        for j in range(u.shape[0]):
            p[nc + input_index[j]] = min(hi, max(lo, u[j]))
        p[nc + n_inputs:] = W[k]
        x, status, reason, _ = step(x, p, settings, records[k])
        if status != STEP:
            return k, status, reason, x
    return W.shape[0], STEP, 0, x
