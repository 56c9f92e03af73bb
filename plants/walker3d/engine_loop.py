"""The compiled loop of a walker whose step has several contact phases (robot ``walker3d``).

Not imported on its own: ``plants.walker3d.engine`` appends this source to a generated module
that defines, for one robot,

    NQ, NVD                       coordinates of the tree (NQ), of its massive part (the first NVD)
    NA, ACT                       actuators and the coordinate each acts on
    N_SCRATCH_P                   scratch floats at the end of the kernels' parameter vector p
    NPD, MASSES                   tracked points of the dynamics plant, the masses of the mass points
                                  (an equimomental set: sum m J^T J = M; their own generated module)
    NMODES, FREE, NFREE           per phase: the coordinates that move (the rest are locked)
    NCONS, CONS_A, CONS_B         per phase: constraint rows of the constraint points' stacked
                                  Jacobian (row CONS_A minus row CONS_B, -1 for none)
    NG, ACTIVE, ACTION, IS_FALL   guards: active per phase, what firing does (A_* below)
    SWING_START_FALL              fall guards that are falls already <= 0 where the swing abduction is set
    PHASE_START_FALL              fall guards that are falls already <= 0 where any phase starts (if p[I_PHASE_START_FALLS])
    FORCE_GUARD                   guards that read contact forces (the others are located on positions alone)
    REACTION_IN_MODE              per phase: whether an active guard reads the stance foot's ground reaction
                                  (else it is not computed after an accepted step)
    ACTIVATION                    when a guard is active besides its phases (see _is_active)
    dyn_dynamics_into, dyn_mass_matrix_into, dyn_points_into
                                  the massive tree (codegen, coordinates 0..NVD-1): dynamics, mass matrix, tracked points
    mass_point_jacobians_into, mass_point_bias_into
                                  the mass points alone on it (their own generated module: the ground
                                  reaction and the strike's momentum need nothing else)
    kin_points_into, kin_point_jacobians_into, kin_point_bias_into
                                  the constraint points on the whole tree (codegen)
    control, guards, start_state, section_state, strike_coordinates, strike_check, step_geometry
                                  the robot's kernels (plants/walker3d/robot.py documents them)
    I_MODE, I_STRUCK, I_CLEARED, I_PASSED, I_TOE, I_D, I_IMPULSE, I_PUSH_AT_TOE_OFF, I_U, I_PHI_HA,
    I_PHASE_START_FALLS
                                  slots of the kernels' parameter vector p
    HEEL_GUARD, PASSED_GUARD, CLEARS_GUARD, STRIKE_GUARD          indices of those guards

and the integrator (``_stages``, ``_rk_error``, ``_rk_dense_coefficients``, ``_rk_dense``:
the same generated Dormand-Prince code as ``compiled``). A phase's dynamics are the
constrained equations [M_FF  -J_F^T; J_F  0] [qdd_F; lambda] = [f_F; -Jdot v] over its free
coordinates F, so the contact forces (lambda, and the generalized force that holds a locked
coordinate) come from the dynamics and the force guards are exact. Massless coordinates (the
feet) have zero rows in M: only a phase that constrains them may free them.

The state is y = [q (NQ), v (NQ), positive work per actuator (NA), net work per actuator (NA)].
"""
import numpy as np
from numba import njit

STEP, FALL, SOLVER_FAILURE = 0, 1, 2
R_STALL, R_ZENO, R_BUDGET, R_MIN_STEP, R_NONFINITE, R_SINGULAR = -1, -2, -3, -4, -5, -8
A_END, A_STRIKE, A_TO_SS2, A_TO_SS1, A_HEEL_DOWN, A_FALL, A_PASSED, A_CLEARS = 0, 1, 2, 3, 4, 5, 6, 7
DS, SS1, SS2 = 0, 1, 2
# Phases are passed to functions as elements of this array (see _ROWS in the integrator's source):
# a literal argument would compile every phase's copy of the dynamics separately.
_PHASE = np.array([DS, SS1, SS2], dtype=np.int64)
SAFETY = 0.9
# record = [period, step length, step width, speed, impact loss, time in DS, SS1, SS2,
#           heel rose (0/1), double support entered (0/1), positive work per actuator (NA)]
N_REC_FIXED = 10
NY = 2 * NQ + 2 * NA
NMASS = MASSES.shape[0]
KKT_MAX = 12

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}
# The functions of the right-hand side and the guards run without numba's reference counting (its private but
# long-standing ``_nrt`` option): they allocate nothing, and with it every call and inlined call increfs and decrefs
# each array argument (the scratch tuple's nine each time) with atomic instructions, calls between them keep
# numba's pruning pass from removing the pairs, and that was half the walker's time (perf and gdb on a bout);
# without it the bouts' steps per second rose 1.8x with the same numbers bit for bit.
_HOT = {**_JIT, "_nrt": False}


@njit(**_HOT)
def _gauss_solve(A, n):
    """A[:n, n] <- A[:n, :n]^-1 A[:n, n] by Gaussian elimination with partial pivoting; False if singular."""
    for c in range(n):
        piv, best = c, abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > best:
                piv, best = r, abs(A[r, c])
        if not best > 1e-300:
            return False
        if piv != c:
            for j in range(c, n + 1):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] * inv
            if f != 0.0:
                for j in range(c + 1, n + 1):
                    A[r, j] -= f * A[c, j]
    for c in range(n - 1, -1, -1):
        s = A[c, n]
        for j in range(c + 1, n):
            s -= A[c, j] * A[j, n]
        A[c, n] = s / A[c, c]
    return True


@njit(**_JIT)
def _workspace_dyn():
    """Scratch of the right-hand side: (M|f of the massive tree, x of it, constraint Jacobian, its
    Jdot v, KKT system, accelerations, multipliers + locked forces, f over all coordinates, constraint points)."""
    return (np.empty((NVD, NVD + 1)), np.empty(2 * NVD), np.empty((3 * NPK, NQ)), np.empty(3 * NPK),
            np.empty((KKT_MAX, KKT_MAX + 1)), np.empty(NQ), np.empty(NQ + 4), np.empty(NQ), np.empty((NPK, 3)))


@njit(**_HOT)
def _kkt(mode, q, v, Mf, Jk, bk, A, f, stab, target, Pk):
    """Fill A with the phase's constrained system (free coordinates, then constraint rows); its size."""
    nf, nc = NFREE[mode], NCONS[mode]
    for a in range(nf):
        i = FREE[mode, a]
        for b in range(nf):
            j = FREE[mode, b]
            A[a, b] = Mf[i, j] if (i < NVD and j < NVD) else 0.0
        A[a, nf + nc] = f[i]
    if nc > 0:
        kin_point_jacobians_into(q, Jk)
        kin_point_bias_into(q, v, bk)
        if stab > 0.0:
            kin_points_into(q, Pk)
        for c in range(nc):
            ra, rb = CONS_A[mode, c], CONS_B[mode, c]
            for a in range(nf):
                i = FREE[mode, a]
                jc = Jk[ra, i] - (Jk[rb, i] if rb >= 0 else 0.0)
                A[a, nf + c] = -jc
                A[nf + c, a] = jc
            for c2 in range(nc):
                A[nf + c, nf + c2] = 0.0
            rhs = -(bk[ra] - (bk[rb] if rb >= 0 else 0.0))
            if stab > 0.0:  # Baumgarte: phi'' + 2 a phi' + a^2 phi = 0 on the constraint
                jv = 0.0
                for i in range(NQ):
                    jv += (Jk[ra, i] - (Jk[rb, i] if rb >= 0 else 0.0)) * v[i]
                pa = Pk[ra // 3, ra % 3] - (Pk[rb // 3, rb % 3] if rb >= 0 else 0.0)
                phi = pa - target[c]
                rhs -= 2.0 * stab * jv + stab * stab * phi
            A[nf + c, nf + nc] = rhs
    return nf + nc


@njit(**_HOT)
def _accel(t, y, p, mode, W, tau, qb, vb):
    """Accelerations (W[5]), multipliers then the generalized force holding each locked
    coordinate (W[6]: [lambda (NCONS), Q over coordinates 0..NQ-1 from index 4]), efforts tau.
    False if the constrained system is singular."""
    Mf, x6, Jk, bk, A, acc, lam, f, Pk = W
    for i in range(NQ):
        qb[i] = y[i]
        vb[i] = y[NQ + i]
    for i in range(NVD):
        x6[i] = y[i]
        x6[NVD + i] = y[NQ + i]
    dyn_dynamics_into(x6, Mf)
    control(t, qb, vb, p, mode, tau)
    for i in range(NQ):
        f[i] = Mf[i, NVD] if i < NVD else 0.0
    for a in range(NA):
        f[ACT[a]] += tau[a]
    n = _kkt(mode, qb, vb, Mf, Jk, bk, A, f, STABILIZATION, p[I_TOE:I_TOE + 4], Pk)
    if not _gauss_solve(A, n):
        return False
    nf, nc = NFREE[mode], NCONS[mode]
    for i in range(NQ):
        acc[i] = 0.0
    for a in range(nf):
        acc[FREE[mode, a]] = A[a, n]
    for c in range(4):
        lam[c] = A[nf + c, n] if c < nc else 0.0
    for i in range(NQ):  # generalized force on coordinate i that the rest of the equations leave: M qdd - f
        s = -f[i]
        if i < NVD:
            for j in range(NVD):
                s += Mf[i, j] * acc[j]
        for c in range(nc):
            ra, rb = CONS_A[mode, c], CONS_B[mode, c]
            s -= (Jk[ra, i] - (Jk[rb, i] if rb >= 0 else 0.0)) * lam[c]
        lam[4 + i] = s
    return True


@njit(inline="always", **_HOT)
def rhs_into(t, y, p, out, r, W, tau, qb, vb):
    """out[r] <- dy/dt in the phase p[I_MODE] (inlined into _stages)."""
    mode = int(p[I_MODE])
    if not _accel(t, y, p, mode, W, tau, qb, vb):
        for i in range(out.shape[1]):
            out[r, i] = np.nan
        return
    acc = W[5]
    for i in range(NQ):
        out[r, i] = y[NQ + i]
        out[r, NQ + i] = acc[i]
    for a in range(NA):
        pw = tau[a] * y[NQ + ACT[a]]
        out[r, 2 * NQ + a] = max(0.0, pw)
        out[r, 2 * NQ + NA + a] = pw


@njit(**_HOT)
def _forces(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F):
    """Everything the guards read at state y: accelerations and multipliers (in W), points Pd,
    and F = [ground reaction on the robot, total (3)]; False if singular."""
    if not _accel(t, y, p, mode, W, tau, qb, vb):
        return False
    _reaction(W, qb, vb, Pd, Jd, bd, F)
    return True


@njit(**_HOT)
def _reaction(W, qb, vb, Pd, Jd, bd, F):
    """Points Pd and the ground reaction F at [qb, vb] with the accelerations already in W[5]."""
    acc = W[5]
    dyn_points_into(qb[:NVD], Pd)
    mass_point_jacobians_into(qb[:NVD], Jd)
    mass_point_bias_into(qb[:NVD], vb[:NVD], bd)
    for c in range(3):
        F[c] = 0.0
    for k in range(NMASS):
        for c in range(3):
            a = bd[3 * k + c]
            for j in range(NVD):
                a += Jd[3 * k + c, j] * acc[j]
            F[c] += MASSES[k] * a
    F[2] += TOTAL_MASS * GRAVITY


@njit(**_HOT)
def _guard_values(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, g):
    if not _forces(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F):
        for k in range(NG):
            g[k] = np.nan
        return False
    guards(mode, qb, vb, Pd, W[6], F, tau, p, g)
    return True


@njit(**_HOT)
def _kinematic_guard_values(y, p, mode, W, tau, qb, vb, Pd, F, g):
    """The guards at state y from positions and velocities alone: right for the guards that do not
    read forces (FORCE_GUARD false); the others' values are stale."""
    for i in range(NQ):
        qb[i] = y[i]
        vb[i] = y[NQ + i]
    dyn_points_into(qb[:NVD], Pd)
    guards(mode, qb, vb, Pd, W[6], F, tau, p, g)


@njit(**_HOT)
def _is_active(mode, k, struck, passed, cleared):
    """Guard k in its phase, and by ACTIVATION: 0 always, 1 after the strike, 2 once the swing foot
    cleared the ground (before the strike), 3 before the swing ankle passed, 4 after it passed
    and before the foot cleared the ground."""
    if not ACTIVE[mode, k]:
        return False
    a = ACTIVATION[k]
    if a == 1:
        return struck
    if a == 2:
        return cleared and not struck
    if a == 3:
        return not (passed or struck)
    if a == 4:
        return passed and not (cleared or struck)
    return True


@njit(**_HOT)
def _locate(t, R, h, ga, gb, p, mode, k, tol_th, ys, ws):
    """theta in (0, 1] where guard k reaches zero on the step's dense output (Illinois)."""
    W, tau, qb, vb, Pd, Jd, bd, F, gs = ws
    a, b, fa, fb = 0.0, 1.0, ga, gb
    side = 0
    for _ in range(100):
        if b - a <= tol_th:
            break
        th = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not (a < th < b):
            th = 0.5 * (a + b)
        _rk_dense(R, th, ys)
        if FORCE_GUARD[k]:
            _guard_values(t + th * h, ys, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, gs)
        else:
            _kinematic_guard_values(ys, p, mode, W, tau, qb, vb, Pd, F, gs)
        fs = gs[k]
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
def _impulse(mode, qn, pimp, W, vout):
    """Post-impact velocities vout (NQ) in phase ``mode`` on the tree at qn for the generalized
    momentum pimp (NVD; none on the massless coordinates): [M_FF -J_F^T; J_F 0] [v; Lambda] =
    [p_F; 0], the impulses Lambda into W[6][:NCONS]. False if singular."""
    _, x6, Jk, bk, A, acc, lam, f, Pk = W
    Mf = np.empty((NVD, NVD))
    dyn_mass_matrix_into(qn[:NVD], Mf)  # not the fused dynamics: that is inlined where it runs every stage
    for i in range(NQ):
        f[i] = pimp[i] if i < NVD else 0.0
    nf, nc = NFREE[mode], NCONS[mode]
    for a in range(nf):
        i = FREE[mode, a]
        for b in range(nf):
            j = FREE[mode, b]
            A[a, b] = Mf[i, j] if (i < NVD and j < NVD) else 0.0
        A[a, nf + nc] = f[i]
    if nc > 0:
        kin_point_jacobians_into(qn, Jk)
        for c in range(nc):
            ra, rb = CONS_A[mode, c], CONS_B[mode, c]
            for a in range(nf):
                i = FREE[mode, a]
                jc = Jk[ra, i] - (Jk[rb, i] if rb >= 0 else 0.0)
                A[a, nf + c] = -jc
                A[nf + c, a] = jc
            for c2 in range(nc):
                A[nf + c, nf + c2] = 0.0
            A[nf + c, nf + nc] = 0.0
    n = nf + nc
    if not _gauss_solve(A, n):
        return False
    for i in range(NQ):
        vout[i] = 0.0
    for a in range(nf):
        vout[FREE[mode, a]] = A[a, n]
    for c in range(4):
        lam[c] = A[nf + c, n] if c < nc else 0.0
    return True


@njit(**_JIT)
def _kinetic(q6, v, W):
    Mf = np.empty((NVD, NVD))
    dyn_mass_matrix_into(q6, Mf)
    e = 0.0
    for i in range(NVD):
        s = 0.0
        for j in range(NVD):
            s += Mf[i, j] * v[j]
        e += 0.5 * v[i] * s
    return e


@njit(**_JIT)
def _add_lateral_impulse(imp, Pd, Jd, pm):
    """pm += the generalized impulse of imp (N s) on the pelvis along its axis (toward its left), from the
    dynamics-plant points Pd and the mass points' Jacobians Jd at the same configuration."""
    if imp == 0.0:
        return
    pr, pl = PELVIS_ROWS[0], PELVIS_ROWS[1]
    e = np.zeros(3)
    nrm = 0.0
    for c in range(3):
        e[c] = Pd[pl, c] - Pd[pr, c]
        nrm += e[c] * e[c]
    nrm = np.sqrt(nrm)
    for c in range(3):
        for j in range(NVD):
            pm[j] += imp * e[c] / nrm * 0.5 * (Jd[c, j] + Jd[3 + c, j])  # mass points 0, 1: the pelvis


@njit(**_JIT)
def _lateral_push(y, imp, ws, mode):
    """The lateral impulse imp (N s) on the pelvis in single support (phase ``mode``: foot flat or on the
    toe) at state y: v jumps to the constrained impact's solution for M v + J_pelvis^T imp e."""
    W, tau, qb, vb, Pd, Jd, bd, F, gs = ws
    pm = _momentum(y, qb, vb)
    dyn_points_into(qb[:NVD], Pd)
    mass_point_jacobians_into(qb[:NVD], Jd)
    _add_lateral_impulse(imp, Pd, Jd, pm)
    return _velocity_jump(y, pm, W, mode)


@njit(**_JIT)
def _momentum(y, qb, vb):
    """The generalized momentum M(q) v of the massive tree at state y (qb, vb <- its q, v)."""
    for i in range(NQ):
        qb[i] = y[i]
        vb[i] = y[NQ + i]
    Mf = np.empty((NVD, NVD))
    dyn_mass_matrix_into(qb[:NVD], Mf)
    pm = np.zeros(NVD)
    for i in range(NVD):
        s = 0.0
        for j in range(NVD):
            s += Mf[i, j] * vb[j]
        pm[i] = s
    return pm


@njit(**_JIT)
def _velocity_jump(y, pm, W, mode):
    """v of y <- phase ``mode``'s constrained impact for the generalized momentum pm."""
    qn = y[:NQ].copy()
    vn = np.empty(NQ)
    ok = _impulse(mode, qn, pm, W, vn)
    for i in range(NQ):
        y[NQ + i] = vn[i]
    return ok


@njit(**_JIT)
def _strike(y, p, ws, ys, Jd_old, T, hold_trailing):
    """The strike at the pre-impact state y: the new tree's coordinates and the impact on the
    open chain (the leading foot sticks, and the trailing toe stays), into ys.
    Returns (phase after it, kinetic energy lost, ok)."""
    W, tau, qb, vb, Pd, Jd, bd, F, gs = ws
    for i in range(NQ):
        qb[i] = y[i]
        vb[i] = y[NQ + i]
    dyn_points_into(qb[:NVD], Pd)
    mass_point_jacobians_into(qb[:NVD], Jd_old)
    ke0 = _kinetic(qb[:NVD], vb[:NVD], W)
    qn = ys[:NQ]
    strike_coordinates(qb, Pd, p, qn, T)  # also sets p[I_TOE:I_TOE + 4], the trailing toe's place
    mass_point_jacobians_into(qn[:NVD], Jd)
    dyn_points_into(qn[:NVD], Pd)
    pm = np.zeros(NVD)  # generalized momentum of the pre-impact motion on the new tree
    for k in range(NMASS):
        po, pn = k, MIRROR[k]
        vo = np.zeros(3)
        for c in range(3):
            s = 0.0
            for j in range(NVD):
                s += Jd_old[3 * po + c, j] * vb[j]
            vo[c] = s
        for c in range(3):
            u = T[c, 0] * vo[0] + T[c, 1] * vo[1] + T[c, 2] * vo[2]
            for j in range(NVD):
                pm[j] += MASSES[k] * Jd[3 * pn + c, j] * u
    if p[I_PUSH_AT_TOE_OFF] == 0.0:
        _add_lateral_impulse(p[I_IMPULSE], Pd, Jd, pm)
    vn = ys[NQ:2 * NQ]
    # Every strike enters double support: the trailing toe is held through the impact too (its
    # massless foot, pressed by the ankle's push-off torque, follows the ground). Its vertical
    # impulse is W[6][2] (it may come out pulling; double support then ends by the toe-off
    # guard as soon as the toe's force is not positive).
    mode = _PHASE[DS] if hold_trailing else _PHASE[SS1]
    if not _impulse(mode, qn, pm, W, vn):
        return mode, np.nan, False
    ke1 = _kinetic(qn[:NVD], vn[:NVD], W)
    return mode, ke0 - ke1, True


@njit(**_JIT)
def _heel_down(y, ws):
    """The stance heel lands again (SS2 -> SS1): inelastic, the foot's pitch rate to zero."""
    W, tau, qb, vb, Pd, Jd, bd, F, gs = ws
    pm = _momentum(y, qb, vb)
    y[0] = 0.0
    return _velocity_jump(y, pm, W, _PHASE[SS1])  # into foot flat (SS1)


@njit(**_JIT)
def _workspace(n_trace):
    return ((_workspace_dyn(), np.empty(NA), np.empty(NQ), np.empty(NQ), np.empty((NPD, 3)),
             np.empty((3 * NMASS, NVD)), np.empty(3 * NMASS), np.empty(3), np.empty(NG)),
            np.empty((16, NY)), np.empty((8, NY)), np.empty((6, NY)), np.empty((2, NG)), np.empty(NG, np.bool_),
            np.empty((3 * NMASS, NVD)), np.empty((3, 3)), np.empty((max(n_trace, 1), 2 + NY)), np.zeros(4))


@njit(**_JIT)
def _trace_row(t, mode, y, trace, info):
    k = int(info[1])
    if k < trace.shape[0]:
        trace[k, 0] = t
        trace[k, 1] = mode
        for i in range(NY):
            trace[k, 2 + i] = y[i]
        info[1] = k + 1


@njit(**_JIT)
def _swing_start(g, p):
    """Where the swing leg's guards start (at mid-stance, guard values g): (passed, cleared), also into p.
    The swing ankle may be min_strike_distance ahead already, and its sole clear of the ground too."""
    passed = g[PASSED_GUARD] <= 0.0
    cleared = passed and g[CLEARS_GUARD] <= 0.0
    p[I_PASSED] = 1.0 if passed else 0.0
    p[I_CLEARED] = 1.0 if cleared else 0.0
    return passed, cleared


@njit(**_JIT)
def _start_fall(g, falls, mode, struck, passed, cleared):
    """The first guard k with falls[k] (SWING_START_FALL, PHASE_START_FALL) active now and <= 0 (g), else -1.
    A guard is armed only once positive, so one that starts inside its region would never fire: where the swing
    leg's abduction is set (by a jump, which can land the swing foot inside the stance foot) and, with
    p[I_PHASE_START_FALLS], where any phase starts (a centre of pressure already off the foot at toe-off would
    otherwise walk on)."""
    for k in range(NG):
        if falls[k] and _is_active(mode, k, struck, passed, cleared) and g[k] <= 0.0:
            return k
    return -1


@njit(**_JIT)
def _step(x, p, settings, record, x_next, wsall, tracing, half):
    """One step from the section state x to the next; returns (status, reason, steps).

    Two sections: mid-stance (x has N_MID_STATE numbers; the swing hip's abduction is set from u at
    the start) and the strike (x has N_STRIKE_STATE numbers, the state just before the impact: the
    step begins with the impact and ends at the next strike, before its impact; the swing hip's
    abduction is set at the mid-stance within the step). With ``half`` the step ends at the other
    section instead (x_next has its length): from mid-stance at the strike, before the impact; from
    the strike at the mid-stance, before the swing abduction is set. Two halves with the same p make
    one whole step from mid-stance.
    """
    ws, K, R, V, G, armed, Jd_old, T, trace, info = wsall
    W, tau, qb, vb, Pd, Jd, bd, F, gs = ws
    y, ytmp, y1, ye = V[0], V[1], V[2], V[3]
    g0, g1 = G[0], G[1]
    tol, h, h_max, h_min, t_max, budget = settings[0], settings[1], settings[2], settings[3], settings[4], settings[5]
    record[:] = np.nan
    if x_next.shape[0] == x.shape[0]:
        for i in range(x.shape[0]):
            x_next[i] = x[i]
    else:
        x_next[:] = np.nan
    at_strike = x.shape[0] >= N_STRIKE_STATE  # (one more number: the period of the step that ended there)
    start_state(x, p, y)
    for i in range(2 * NQ, NY):
        y[i] = 0.0
    mode = _PHASE[SS1]
    p[I_MODE] = mode
    p[I_STRUCK] = 0.0
    struck = False
    passed, cleared = False, False
    p[I_CLEARED], p[I_PASSED] = 0.0, 0.0
    t = 0.0
    t_mode = np.zeros(3)
    t_enter = 0.0
    heel_rose, ds_entered = 0.0, 0.0
    length, width, loss = np.nan, np.nan, np.nan
    if at_strike:  # the step begins with the impact at x
        for i in range(NY):
            ytmp[i] = y[i]
        mode, loss, ok = _strike(ytmp, p, ws, y1, Jd_old, T, True)
        if not ok:
            return SOLVER_FAILURE, R_SINGULAR, 0
        for i in range(2 * NQ):
            y[i] = y1[i]
        struck = True
        p[I_STRUCK] = 1.0
        p[I_MODE] = mode
        if mode == DS:
            ds_entered = 1.0
    if not _guard_values(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, g0):
        return SOLVER_FAILURE, R_SINGULAR, 0
    if mode == SS1 and g0[HEEL_GUARD] <= 0.0:  # the heel is unloaded already: start on the toe
        mode = _PHASE[SS2]
        p[I_MODE] = mode
        heel_rose = 1.0
        _guard_values(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, g0)
    if not at_strike:
        passed, cleared = _swing_start(g0, p)
        fall = _start_fall(g0, SWING_START_FALL, mode, struck, passed, cleared)
        if fall >= 0:
            return FALL, fall, 0
    if p[I_PHASE_START_FALLS] != 0.0:
        fall = _start_fall(g0, PHASE_START_FALL, mode, struck, passed, cleared)
        if fall >= 0:
            return FALL, fall, 0
    for k in range(NG):
        armed[k] = g0[k] > 0.0
    _stages(t, y, 0.0, p, K, _ROWS[0], _ROWS[1], ytmp, y1, W, tau, qb, vb)
    if tracing:
        info[1] = 0.0
        _trace_row(t, mode, y, trace, info)
    steps = 0
    rejected = False
    while True:
        if steps >= budget:
            return SOLVER_FAILURE, R_BUDGET, steps
        if t >= t_max:
            return FALL, R_STALL, steps
        h = min(h, h_max, t_max - t)
        code, e, h = _rk_attempt(t, y, h, h_min, tol, p, K, ytmp, y1, W, tau, qb, vb)
        if code < 0:
            return SOLVER_FAILURE, code, steps
        if code == 1:
            rejected = rejected or e > 1.0
            continue
        steps += 1
        if steps == 2:
            info[0] = h
        # the step's last stage (FSAL) was f(t + h, y1): W holds its accelerations, multipliers
        # and efforts, so the guards at y1 need only the points and the ground reaction
        for i in range(NQ):
            qb[i] = y1[i]
            vb[i] = y1[NQ + i]
        if REACTION_IN_MODE[mode]:
            _reaction(W, qb, vb, Pd, Jd, bd, F)
        else:  # no active guard reads F (its stale value is not used: guards are re-armed after an event)
            dyn_points_into(qb[:NVD], Pd)
        guards(mode, qb, vb, Pd, W[6], F, tau, p, g1)
        first, th_first = -1, 1.0
        have_dense = False
        for k in range(NG):
            if armed[k] and _is_active(mode, k, struck, passed, cleared) and g1[k] <= 0.0:
                if not have_dense:
                    _rk_dense_coefficients(t, y, y1, h, p, K, R, ytmp, W, tau, qb, vb)
                    have_dense = True
                th = _locate(t, R, h, g0[k], g1[k], p, mode, k, 1e-13, ye, ws)
                if first < 0 or th < th_first:
                    first, th_first = k, th
        if first < 0:
            t += h
            y[:] = y1
            K[0, :] = K[FSAL, :]
            if tracing:
                _trace_row(t, mode, y, trace, info)
            for k in range(NG):
                armed[k] = armed[k] or g1[k] > 0.0
            g0[:] = g1
            h = _rk_next_h(h, e, rejected)
            rejected = False
            continue
        # the event: reach it by a step of exactly that length
        s_first = th_first * h
        _rk_step(t, y, s_first, p, K, ytmp, ye, W, tau, qb, vb)
        t += s_first
        y[:] = ye
        if tracing:
            _trace_row(t, mode, y, trace, info)
        _guard_values(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, g1)
        for k in range(NG):  # a fall that coincides with the event is still a fall
            if IS_FALL[k] and armed[k] and _is_active(mode, k, struck, passed, cleared) and g1[k] <= 0.0:
                return FALL, k, steps
        act = ACTION[first]
        t_mode[mode] += t - t_enter
        t_enter = t
        if act == A_FALL:
            return FALL, first, steps
        if act == A_STRIKE and p[I_PUSH_AT_TOE_OFF] == 2.0 and p[I_IMPULSE] != 0.0:
            # the lateral impulse an instant before the impact (in single support): the strike
            # section's state, and so a decision there, includes it. This tree's pelvis axis is the
            # next one's mirrored, so -imp here is the push imp at the strike or at toe-off would be.
            if not _lateral_push(y, -p[I_IMPULSE], ws, mode):
                return SOLVER_FAILURE, R_SINGULAR, steps
        if act == A_END and at_strike and not half:  # mid-stance within the step: the swing hip's abduction is set
            y[5] = p[I_PHI_HA]
            struck = False
            p[I_STRUCK] = 0.0
            if not _guard_values(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, g0):
                return SOLVER_FAILURE, R_SINGULAR, steps
            passed, cleared = _swing_start(g0, p)
            fall = _start_fall(g0, SWING_START_FALL, mode, struck, passed, cleared)
            if fall >= 0:
                return FALL, fall, steps
        elif act == A_END or (act == A_STRIKE and (at_strike or half)):  # the next section: the step ends
            if act == A_END and mode != SS1:
                return FALL, NG + N_STRIKE_CHECKS, steps  # mid-stance on the toe: no section state
            if act == A_STRIKE:
                for i in range(NQ):
                    qb[i] = y[i]
                dyn_points_into(qb[:NVD], Pd)
                length, width = step_geometry(Pd)
            section_state(y, x_next)  # (its length says which section)
            if x_next.shape[0] > N_STRIKE_STATE:  # the strike's state carries the step's period (a sensor)
                x_next[N_STRIKE_STATE] = t
            record[0], record[1], record[2], record[3], record[4] = t, length, width, length / t, loss
            record[5], record[6], record[7] = t_mode[0], t_mode[1], t_mode[2]
            record[8], record[9] = heel_rose, ds_entered
            for a in range(NA):
                record[N_REC_FIXED + a] = y[2 * NQ + a]
            return STEP, 0, steps
        elif act == A_PASSED:
            for i in range(NQ):
                qb[i] = y[i]
            dyn_points_into(qb[:NVD], Pd)
            check = strike_check(qb, Pd, p)
            if check > 0:
                return FALL, NG + check - 1, steps
            passed = True
            p[I_PASSED] = 1.0
        elif act == A_CLEARS:
            cleared = True
            p[I_CLEARED] = 1.0
        elif act == A_STRIKE:
            for i in range(NQ):
                qb[i] = y[i]
            dyn_points_into(qb[:NVD], Pd)
            length, width = step_geometry(Pd)
            for i in range(NY):
                ytmp[i] = y[i]
            mode, loss, ok = _strike(ytmp, p, ws, y1, Jd_old, T, True)
            if not ok:
                return SOLVER_FAILURE, R_SINGULAR, steps
            for i in range(2 * NQ):
                y[i] = y1[i]
            struck = True
            p[I_STRUCK] = 1.0
            if mode == DS:
                ds_entered = 1.0
        elif act == A_TO_SS2:
            mode = _PHASE[SS2]
            heel_rose = 1.0
        elif act == A_TO_SS1:  # toe-off: the trailing foot becomes the swing foot, held to its leg
            mode = _PHASE[SS1]
            y[NQ + C1_INDEX] = 0.0
            y[NQ + C2_INDEX] = 0.0
            if p[I_PUSH_AT_TOE_OFF] == 1.0 and p[I_IMPULSE] != 0.0:
                if not _lateral_push(y, p[I_IMPULSE], ws, mode):
                    return SOLVER_FAILURE, R_SINGULAR, steps
        elif act == A_HEEL_DOWN:
            mode = _PHASE[SS1]
            if not _heel_down(y, ws):
                return SOLVER_FAILURE, R_SINGULAR, steps
        p[I_MODE] = mode
        if tracing:
            _trace_row(t, mode, y, trace, info)
        if not _guard_values(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, g0):
            return SOLVER_FAILURE, R_SINGULAR, steps
        if passed and not cleared and g0[CLEARS_GUARD] <= 0.0:  # passed with the sole already clear
            cleared = True
            p[I_CLEARED] = 1.0
        if mode == SS1 and g0[HEEL_GUARD] <= 0.0:  # lands (or leaves double support) with the heel unloaded
            mode = _PHASE[SS2]
            heel_rose = 1.0
            p[I_MODE] = mode
            _guard_values(t, y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, g0)
        if p[I_PHASE_START_FALLS] != 0.0:
            fall = _start_fall(g0, PHASE_START_FALL, mode, struck, passed, cleared)
            if fall >= 0:
                return FALL, fall, steps
        for k in range(NG):
            armed[k] = g0[k] > 0.0
        _stages(t, y, 0.0, p, K, _ROWS[0], _ROWS[1], ytmp, y1, W, tau, qb, vb)
        rejected = False


@njit(**_JIT)
def step(x, p, settings, record):
    x_next = np.empty(x.shape[0])
    wsall = _workspace(0)
    status, reason, steps = _step(x, p, settings, record, x_next, wsall, False, False)
    return x_next, status, reason, steps


@njit(**_JIT)
def bout(x0, p_head, u_base, x_star, u_star, K, lo, hi, input_index, W, settings, records):
    """The closed loop over the disturbance rows W, one per step, in compiled code: each step's
    inputs are u_base with u[input_index[j]] = clip(u*_j - K_j (x - x*), lo_j, hi_j), x the
    section state. p_head: the kernels' constants. Returns (steps completed, status of the last
    step, its reason, final state); records[k] = step k's record.
    """
    nc, nu, nw = p_head.shape[0], u_base.shape[0], W.shape[1]
    p = np.zeros(nc + nu + nw + N_SCRATCH_P)
    p[:nc] = p_head
    wsall = _workspace(0)
    x = x0.copy()
    x_next = np.empty_like(x)
    for k in range(W.shape[0]):
        _policy_into(p, nc, x, x_star, u_star, K, lo, hi, input_index, u_base)
        for i in range(nw):
            p[nc + nu + i] = W[k, i]
        for i in range(nc + nu + nw, p.shape[0]):
            p[i] = 0.0
        status, reason, _ = _step(x, p, settings, records[k], x_next, wsall, False, False)
        x, x_next = x_next, x
        if status != STEP:
            return k, status, reason, x
    return W.shape[0], STEP, 0, x


@njit(**_JIT)
def half_step(x, p, settings, record):
    """Half a step (``_step`` with ``half``): from mid-stance to the strike, before the impact, or from
    the strike to the mid-stance; x_next has the other section's length."""
    x_next = np.empty(N_STRIKE_STATE if x.shape[0] == N_MID_STATE else N_MID_STATE)
    wsall = _workspace(0)
    status, reason, steps = _step(x, p, settings, record, x_next, wsall, False, True)
    return x_next, status, reason, steps


@njit(**_JIT)
def _join_records(ra, rb, out):
    """One step's record from its halves: mid-stance to the strike (ra), the strike to mid-stance (rb)."""
    out[0] = ra[0] + rb[0]
    out[1], out[2] = ra[1], ra[2]  # the step's length and width, at its strike
    out[3] = ra[1] / out[0]
    out[4] = rb[4]  # the impact's loss
    for i in range(5, 8):
        out[i] = ra[i] + rb[i]
    out[8] = max(ra[8], rb[8])
    out[9] = rb[9]
    for i in range(N_REC_FIXED, out.shape[0]):
        out[i] = ra[i] + rb[i]


@njit(**_JIT)
def _decide(p, nc, z, n, off, u_star, K, lo, hi, input_index, rows):
    """u[input_index[j]] = clip(u*_j - K_j[off:off + n] z) into p for the controller rows j in rows (z: the
    deviations from the fixed point)."""
    for j in rows:
        u = u_star[j]
        for i in range(n):
            u -= K[j, off + i] * z[i]
        p[nc + input_index[j]] = min(hi[j], max(lo[j], u))


@njit(**_JIT)
def bout_per_input(x0, p_head, u_base, x_star, u_star, K, lo, hi, input_index, at_strike, strike_group, mid_group, W,
               settings, records):
    """The closed loop with each input decided at its own time (section ``per_input``): every step runs from
    mid-stance to the strike and from the strike to mid-stance. x = [x_mid, c_strike, x_strike, c_mid]: the
    mid-stance state, the robot's strike-decided inputs in force there (strike_group), the state just before the
    impact, the mid-stance-decided inputs in force there (mid_group). At mid-stance the controller rows j with
    at_strike[j] False are set from [x_mid, c_strike] (K's first columns), at the strike the others from
    [x_strike, c_mid] (its last); each input holds until it is decided again. x0's carried inputs start the bout.
    Returns (steps completed, status of the last half step, its reason, final mid-stance state)."""
    nc, nu, nw = p_head.shape[0], u_base.shape[0], W.shape[1]
    p = np.zeros(nc + nu + nw + N_SCRATCH_P)
    p[:nc] = p_head
    for i in range(nu):
        p[nc + i] = u_base[i]
    nm, ns, ngs, ngm = N_MID_STATE, N_STRIKE_STATE, strike_group.shape[0], mid_group.shape[0]
    off_s = nm + ngs
    for i in range(ngs):
        p[nc + strike_group[i]] = x0[nm + i]
    for i in range(ngm):
        p[nc + mid_group[i]] = x0[off_s + ns + i]
    mid_rows = np.flatnonzero(~at_strike)
    strike_rows = np.flatnonzero(at_strike)
    wsall = _workspace(0)
    xm, xm_next, xs = x0[:nm].copy(), np.empty(nm), np.empty(ns)
    za, zb = np.empty(off_s), np.empty(ns + ngm)
    ra, rb = np.empty(records.shape[1]), np.empty(records.shape[1])
    for k in range(W.shape[0]):
        for i in range(nm):
            za[i] = xm[i] - x_star[i]
        for i in range(ngs):
            za[nm + i] = p[nc + strike_group[i]] - x_star[nm + i]
        _decide(p, nc, za, off_s, 0, u_star, K, lo, hi, input_index, mid_rows)
        for i in range(nw):
            p[nc + nu + i] = W[k, i]
        for i in range(nc + nu + nw, p.shape[0]):
            p[i] = 0.0
        status, reason, _ = _step(xm, p, settings, ra, xs, wsall, False, True)
        if status != STEP:
            return k, status, reason, xm
        for i in range(ns):
            zb[i] = xs[i] - x_star[off_s + i]
        for i in range(ngm):
            zb[ns + i] = p[nc + mid_group[i]] - x_star[off_s + ns + i]
        _decide(p, nc, zb, ns + ngm, off_s, u_star, K, lo, hi, input_index, strike_rows)
        for i in range(nc + nu + nw, p.shape[0]):
            p[i] = 0.0
        status, reason, _ = _step(xs, p, settings, rb, xm_next, wsall, False, True)
        if status != STEP:
            return k, status, reason, xm
        _join_records(ra, rb, records[k])
        xm, xm_next = xm_next, xm
    return W.shape[0], STEP, 0, xm


@njit(**_JIT)
def step_trace(x, p, settings, record, max_rows):
    """step, with a row [t, phase, y] at the start, after every accepted integrator step and at every event."""
    x_next = np.empty(x.shape[0])
    wsall = _workspace(max_rows)
    status, reason, steps = _step(x, p, settings, record, x_next, wsall, True, False)
    info = wsall[-1]
    return x_next, status, reason, wsall[-2][:int(info[1])].copy()


@njit(**_JIT)
def step_probe(x, p, settings):
    wsall = _workspace(0)
    status, _, _ = _step(x, p, settings, np.empty(N_REC_FIXED + NA), np.empty(x.shape[0]), wsall, False, False)
    return status, wsall[-1][0]


@njit(**_JIT)
def trace_quantities(trace, p, out):
    """Per trace row [t, phase, y]: out = [accelerations (NQ), multipliers + locked forces (NQ + 4),
    ground reaction (3), efforts (NA), guard values (NG)] (for tests and plots). p[I_MODE] is changed."""
    wsall = _workspace(0)
    W, tau, qb, vb, Pd, Jd, bd, F, gs = wsall[0]
    y = np.empty(NY)
    for k in range(trace.shape[0]):
        mode = int(trace[k, 1])
        for i in range(NY):
            y[i] = trace[k, 2 + i]
        p[I_MODE] = mode
        _guard_values(trace[k, 0], y, p, mode, W, tau, qb, vb, Pd, Jd, bd, F, gs)
        o = 0
        for i in range(NQ):
            out[k, o + i] = W[5][i]
        o += NQ
        for i in range(NQ + 4):
            out[k, o + i] = W[6][i]
        o += NQ + 4
        for c in range(3):
            out[k, o + c] = F[c]
        o += 3
        for a in range(NA):
            out[k, o + a] = tau[a]
        o += NA
        for j in range(NG):
            out[k, o + j] = gs[j]


@njit(**_JIT)
def strike_map(y, p, out, T, hold_trailing):
    """The strike alone at a pre-impact state y (2 NQ): out <- [q, v] after it, T <- the map of old-world
    vectors into the new world; hold_trailing=False: the leading foot alone sticks (single contact).
    Returns (phase, kinetic energy lost, ok)."""
    wsall = _workspace(0)
    ws = wsall[0]
    yy = np.zeros(NY)
    yy[:2 * NQ] = y[:2 * NQ]
    return _strike(yy, p, ws, out, wsall[6], T, hold_trailing)
