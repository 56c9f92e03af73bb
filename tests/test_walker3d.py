"""The 3-D walker (plants/walker3d.py): its generated model against Drake, the phases' constraints
and contact forces, the strike (re-rooting, mirror, momentum), energy balance, gaits and falls."""

from __future__ import annotations

import numpy as np
import pytest

from plants import Outcome

from plants.walker3d import Walker3d
from plants.walker3d import model as wm
from plants.engines import make_step_map

TOL = 1e-10  # integrator tolerance of these tests


@pytest.fixture(scope="module")
def walker():
    robot = Walker3d()
    return robot, make_step_map(robot, "compiled", tolerance=TOL)


@pytest.fixture(scope="module")
def gait(walker):
    from studies.walker3d.gait import find_gait

    robot, sm = walker
    x, u, info, r, n, _ = find_gait(sm, robot.x_guess(), robot.u_guess(), robot.targets, 1e-9)
    tr, x_next, info_t, p = sm.trace(x, u, sm.zero_disturbance())
    return x, u, info, tr, p


def _drake(robot, trailing_foot=False):
    plant = robot.build_plant(trailing_foot)
    return plant, plant.CreateDefaultContext()


def _positions(plant, ctx, q, points):
    import numpy as np

    plant.SetPositions(ctx, q)
    return np.array(
        [
            plant.CalcPointsPositions(
                ctx, plant.GetBodyByName(pt.body).body_frame(), np.array(pt.offset), plant.world_frame()
            )[:, 0]
            for pt in points
        ]
    )


def test_generated_dynamics_and_mass_points_match_drake(walker):
    from pydrake.multibody.tree import JacobianWrtVariable

    robot, sm = walker
    plant, ctx = _drake(robot)
    m = sm.module
    rng = np.random.default_rng(0)
    pts = robot.points
    for _ in range(5):
        q, v = rng.normal(size=6) * 0.4, rng.normal(size=6)
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        D = np.empty((6, 7))
        m.dyn_dynamics_into(np.concatenate([q, v]), D)
        M = plant.CalcMassMatrix(ctx)
        rhs = plant.CalcGravityGeneralizedForces(ctx) - plant.CalcBiasTerm(ctx)
        assert np.max(np.abs(D[:, :6] - M)) < 1e-12 * np.max(np.abs(M))
        assert np.max(np.abs(D[:, 6] - rhs)) < 1e-10 * max(1.0, np.max(np.abs(rhs)))
        Ms = sum(
            mass * (J.T @ J)
            for mass, J in (
                (
                    mk,
                    plant.CalcJacobianTranslationalVelocity(
                        ctx,
                        JacobianWrtVariable.kV,
                        plant.GetBodyByName(pts[k].body).body_frame(),
                        np.array(pts[k].offset),
                        plant.world_frame(),
                        plant.world_frame(),
                    ),
                )
                for mk, k in zip(wm.mass_of_points(robot.params), wm.MASS_POINTS)
            )
        )
        assert np.max(np.abs(Ms - M)) < 1e-12 * np.max(np.abs(M))  # the mass points are equimomental


def test_phase_sequence_and_gait_targets(gait, walker):
    robot, _ = walker
    x, u, info, tr, p = gait
    assert info.ok and info.speed == pytest.approx(1.25, rel=1e-6) and info.step_length == pytest.approx(0.70, rel=1e-6)
    assert info.step_width == pytest.approx(0.15, rel=1e-6)
    phases = [int(tr[0, 1])] + [int(b) for a, b in zip(tr[:-1, 1], tr[1:, 1]) if a != b]
    assert phases == [1, 2, 0, 1]  # foot flat -> heel rise -> strike, double support -> toe-off -> mid-stance
    assert info.extras["heel_rose"] == 1.0 and info.extras["time_double_support"] > 0.0


def test_constraints_hold_in_every_phase(gait, walker):
    robot, sm = walker
    x, u, info, tr, p = gait
    kin, kctx = _drake(robot, True)
    pts = robot.points[:3]
    q, v = tr[:, 2:10], tr[:, 10:18]
    ss1, ss2, ds = tr[:, 1] == 1, tr[:, 1] == 2, tr[:, 1] == 0
    assert np.all(v[:, [wm.J1, wm.J2]] == 0.0)  # the abductions are rigid within a step
    assert np.all(q[ss1 | ds, wm.TP] == 0.0) and np.all(v[ss1 | ds, wm.TP] == 0.0)  # foot flat
    assert np.all(q[ss2, wm.TP] >= 0.0)  # on the toe: the heel above the ground
    target = p[robot_slot("I_TOE") : robot_slot("I_TOE") + 3]
    worst = 0.0
    for row in np.flatnonzero(ds):
        P = _positions(kin, kctx, q[row], pts)
        worst = max(worst, np.max(np.abs(P[0] - target)), abs(P[1, 2] - P[2, 2]))
    assert ds.sum() > 5 and worst < 1e-8, f"double-support constraint residual {worst:.2e}"


def robot_slot(name):
    from plants.walker3d import robot as walker3d

    return getattr(walker3d, name)


def test_contact_forces_vanish_where_their_guards_fire(gait, walker):
    robot, sm = walker
    x, u, info, tr, p = gait
    Q = sm.quantities(tr, p)
    weight = 74.0 * 9.81
    ph = tr[:, 1].astype(int)
    heel_rise = np.flatnonzero((ph[:-1] == 1) & (ph[1:] == 2))[0]  # last foot-flat row: the heel's force there
    toe_off = np.flatnonzero((ph[:-1] == 0) & (ph[1:] == 1))[0]
    assert abs(Q["heel_fz"][heel_rise]) < 1e-7 * weight
    assert abs(Q["trailing_toe_fz"][toe_off]) < 1e-7 * weight
    assert np.all(Q["heel_fz"][ph == 1] >= -1e-7 * weight)  # the heel pushes while the foot is flat
    assert np.all(Q["trailing_toe_fz"][ph == 0] >= -1e-7 * weight)  # and the trailing toe in double support
    assert np.all(Q["ground_reaction"][:, 2] > 0.0)


def _mass_state(robot, q, v):
    """Positions and velocities (world) of the mass points at [q, v] of the dynamics tree."""
    from pydrake.multibody.tree import JacobianWrtVariable

    plant, ctx = _drake(robot)
    plant.SetPositions(ctx, q[:6])
    out = []
    for k in wm.MASS_POINTS:
        pt = robot.points[k]
        f = plant.GetBodyByName(pt.body).body_frame()
        r = plant.CalcPointsPositions(ctx, f, np.array(pt.offset), plant.world_frame())[:, 0]
        J = plant.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, f, np.array(pt.offset), plant.world_frame(), plant.world_frame()
        )
        out.append((r, J @ v[:6]))
    return out


def _strike_row(trace):
    """The trace row of the strike (the last single-support row before double support)."""
    return int(np.flatnonzero((trace[:-1, 1] == 2) & (trace[1:, 1] == 0))[0])


def _pre_impact(tr):
    return tr[_strike_row(tr), 2:18]


def test_strike_re_roots_and_mirrors_the_tree(gait, walker):
    robot, sm = walker
    x, u, info, tr, p = gait
    y = _pre_impact(tr)
    post, T, phase, loss, p2 = sm.strike(y, u, sm.zero_disturbance())
    assert phase == 0 and loss > 0.0
    assert np.allclose(T @ T.T, np.eye(3), atol=1e-14) and np.linalg.det(T) == pytest.approx(-1.0)  # a mirror
    assert np.allclose(T[2], [0, 0, 1], atol=1e-15)  # vertical kept
    old = _mass_state(robot, y[:8], y[8:])
    new = _mass_state(robot, post[:8], post[8:])
    mirror = wm.MIRROR_MASS  # the legs change roles; the pelvis' sides swap
    idx = {k: i for i, k in enumerate(wm.MASS_POINTS)}
    origin = None
    for k in wm.MASS_POINTS:
        r_old, r_new = old[idx[k]][0], new[idx[mirror[k]]][0]
        o = r_old - T.T @ r_new  # the new origin in the old world: the same for every body
        origin = o if origin is None else origin
        assert np.max(np.abs(o - origin)) < 1e-12
    # the new origin is the leading toe, on the ground; the trailing toe is where the old stance toe was
    assert abs(origin[2]) < 1e-9
    kin, kctx = _drake(robot, True)
    P = _positions(kin, kctx, post[:8], robot.points[:3])
    assert np.max(np.abs(P[0] - T @ (np.zeros(3) - origin))) < 1e-12
    assert abs(P[1, 2] - P[2, 2]) < 1e-12


def test_single_contact_impact_conserves_angular_momentum_about_the_landing_ankle(gait, walker):
    robot, sm = walker
    x, u, info, tr, p = gait
    y = _pre_impact(tr)
    post, T, phase, loss, _ = sm.strike(y, u, sm.zero_disturbance(), hold_trailing=False)
    assert phase == 1 and loss > 0.0
    masses = wm.mass_of_points(robot.params)
    idx = {k: i for i, k in enumerate(wm.MASS_POINTS)}
    mirror = [idx[wm.MIRROR_MASS[k]] for k in wm.MASS_POINTS]
    old = _mass_state(robot, y[:8], y[8:])
    new = _mass_state(robot, post[:8], post[8:])
    plant, ctx = _drake(robot)
    ankle = _positions(plant, ctx, post[:6], [robot.points[4]])[0]
    ap = post[wm.AP]
    axes = [np.array([0.0, 1.0, 0.0]), np.array([np.cos(ap), 0.0, -np.sin(ap)])]  # the ankle's pitch and roll axes
    H_pre = sum(masses[i] * np.cross(new[mirror[i]][0] - ankle, T @ old[i][1]) for i in range(6))
    H_post = sum(masses[j] * np.cross(new[j][0] - ankle, new[j][1]) for j in range(6))
    for a in axes:
        assert H_post @ a == pytest.approx(H_pre @ a, abs=1e-10 * np.linalg.norm(H_pre))
    # the foot takes an impulse: linear momentum is not conserved, kinetic energy is lost
    assert loss > 0.0


def test_energy_balance_over_a_step(gait, walker):
    robot, sm = walker
    x, u, info, tr, p = gait
    _check_energy_balance(robot, tr, info)


def _check_energy_balance(robot, tr, info):
    """Over a traced step the mechanical energy changes by the joints' net work less the impact's
    loss, and phase by phase (away from the strike) by the work alone."""
    plant, ctx = _drake(robot)

    def energy(row):
        plant.SetPositions(ctx, row[2:8])
        plant.SetVelocities(ctx, row[10:16])
        return plant.CalcKineticEnergy(ctx) + plant.CalcPotentialEnergy(ctx)

    na = len(robot.joint_names)
    net = tr[-1, 18 + na : 18 + 2 * na].sum()
    change = energy(tr[-1]) - energy(tr[0])
    assert change == pytest.approx(net - info.impact_loss, abs=1e-6 * (abs(net) + info.impact_loss))
    # and phase by phase, away from the strike: dE = work
    ph = tr[:, 1]
    cuts = [0] + [i + 1 for i in range(len(tr) - 1) if ph[i] != ph[i + 1]] + [len(tr)]
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a < 3:
            continue
        w = tr[b - 1, 18 + na : 18 + 2 * na].sum() - tr[a, 18 + na : 18 + 2 * na].sum()
        assert energy(tr[b - 1]) - energy(tr[a]) == pytest.approx(w, abs=1e-6 * (abs(w) + 1.0))


def test_the_ball_toe_gives_double_support_the_studys_two_degrees_of_freedom(gait, walker):
    """trailing_toe=ball (a variant): the trailing toe rolls as well as pitching and yawing, so double
    support has 2 DOF instead of 1. Every step passes through double support, so the 6-state step map
    keeps one direction more: 2 near-zero multipliers instead of 3. The toe point holds, the toe line
    tilts, energy balances, and the gait meets the same targets."""
    robot, sm = walker
    x, u, info, tr, p = gait
    ball = Walker3d(Walker3d.Params(trailing_toe="ball"))
    assert len(ball.constraints[0]) == 3 and len(robot.constraints[0]) == 4
    bsm = make_step_map(ball, "compiled", tolerance=TOL)
    from studies.walker3d.gait import find_gait, floquet

    xb, ub, ib, *_ = find_gait(bsm, ball.x_guess(), ball.u_guess(), ball.targets, 1e-9)
    assert ib.ok and ib.speed == pytest.approx(1.25, rel=1e-6) and ib.step_length == pytest.approx(0.70, rel=1e-6)
    assert np.sum(floquet(sm, x, u, 1e-6) < 1e-3) == 3 and np.sum(floquet(bsm, xb, ub, 1e-6) < 1e-3) == 2
    trb, _, ib_t, pb = bsm.trace(xb, ub, bsm.zero_disturbance())
    kin, kctx = _drake(ball, True)
    target = pb[robot_slot("I_TOE") : robot_slot("I_TOE") + 3]
    ds = np.flatnonzero(trb[:, 1] == 0)
    P = [_positions(kin, kctx, trb[row, 2:10], ball.points[:3]) for row in ds]
    assert len(ds) > 5 and max(np.max(np.abs(Pr[0] - target)) for Pr in P) < 1e-8
    assert max(abs(Pr[1, 2] - Pr[2, 2]) for Pr in P) > 1e-4  # the toe line rolls off level
    _check_energy_balance(ball, trb, ib_t)


def test_the_gait_is_a_fixed_point_of_the_mirrored_map(gait, walker):
    """Every step is simulated in its stance leg's frame with the world mirrored at each strike,
    so left and right steps are mirror images exactly when the section state repeats."""
    robot, sm = walker
    x, u, info, tr, p = gait
    x1, i1 = sm.step(x, u, sm.zero_disturbance())
    x2, i2 = sm.step(x1, u, sm.zero_disturbance())
    assert np.max(np.abs(x1 - x)) < 1e-8 and np.max(np.abs(x2 - x)) < 1e-8
    assert i1.period == pytest.approx(i2.period, abs=1e-9)


def test_a_step_too_high_for_the_swing_foot_is_a_clearance_fall(gait, walker):
    robot, sm = walker
    x, u, info, tr, p = gait
    _, i = sm.step(x, u, np.array([0.15, 0.0]))  # 15 cm up under the next footfall: the sole never gets above it
    assert i.outcome is Outcome.FALL and i.reason == "swing foot did not clear the ground"


def _landing_speed(robot, sm, trace, p):
    """The swing sole's downward speed (m/s) at a traced step's strike: the strike guard's (the sole's height above
    its patch) rate, by a central difference along the state's velocity."""
    k, nq, eps = _strike_row(trace), sm.module.NQ, 1e-6
    rows = np.array([trace[k], trace[k]])
    rows[0, 2 : 2 + nq] += eps * trace[k, 2 + nq : 2 + 2 * nq]
    rows[1, 2 : 2 + nq] -= eps * trace[k, 2 + nq : 2 + 2 * nq]
    g = sm.quantities(rows, p.copy())["guards"][:, [g.name for g in robot.guards_spec].index("strike")]
    return -(g[0] - g[1]) / (2 * eps)


def test_a_step_down_delays_the_strike_by_its_depth_over_the_soles_landing_speed(gait, walker):
    """The ground-height channel lowers the landing surface by exactly the disturbance: a patch h lower delays the
    strike by h / v_z to first order, v_z the swing sole's downward speed at the nominal strike (the strike guard's
    rate), and a patch h higher hastens it as much. Measured: v_z 0.722 m/s, the delay within 0.011 % of h / v_z at
    0.1 mm and 0.11 % at 1 mm. 1 / v_z is the first term of the gait sensitivity norm of a family decided at the
    strike (1.38 s/m here, 1.15 on the phase-start-falls model), against the study's whole norms of 0.07-0.31."""
    robot, sm = walker
    x, u, info, tr, p = gait
    v_z = _landing_speed(robot, sm, tr, p)
    assert 0.5 < v_z < 1.5, v_z  # m/s: the sole lands, it does not graze or slam
    for h, rel in ((1e-4, 1e-3), (1e-3, 5e-3), (-1e-3, 5e-3)):  # h < 0: a step up
        w = sm.zero_disturbance().copy()
        w[robot.disturbance_names.index("ground_height")] = -h
        tr_h = sm.trace(x, u, w)[0]
        delay = tr_h[_strike_row(tr_h), 0] - tr[_strike_row(tr), 0]
        assert delay == pytest.approx(h / v_z, rel=rel), (h, delay, h / v_z)


def test_the_swing_foot_through_the_stance_foot_is_a_fall_of_the_variant_only(gait, walker):
    """robot.params.foot_collision: the swing ankle passes the stance ankle 0.142 m to its side at mid-stance,
    where the swing abduction is set (1 m of leg: 1 m of sideways travel per radian), so an inward jump of more
    than 0.0416 rad starts the swing foot inside the stance foot's 0.10 m (a fall there), and one a little less
    enters it during the step (the guard, located; the sideways gap narrows by about 1 mm as the swing foot moves
    on); off by default (the spec's falls), and the nominal step is the same either way. The Drake engine agrees."""
    robot, sm = walker
    x, u = gait[0], gait[1]
    on = Walker3d(type(robot.params)(foot_collision=True))
    sm_on = make_step_map(on, "compiled", tolerance=TOL)
    x_off, _ = sm.step(x, u, np.zeros(2))
    x_on, info = sm_on.step(x, u, np.zeros(2))
    assert info.ok and np.array_equal(x_on, x_off)
    reason = "swing foot struck the stance foot"
    drake_on = make_step_map(on, "drake", accuracy=1e-10)
    for jump, falls_on in ((-0.041, False), (-0.0413, True), (-0.043, True), (-0.30, True), (+0.06, False)):
        uu = u.copy()
        uu[robot.input_names.index("hip_abduction")] += jump
        _, i_off = sm.step(x, uu, np.zeros(2))
        _, i_on = sm_on.step(x, uu, np.zeros(2))
        assert i_off.ok or i_off.reason != reason, jump
        assert (i_on.outcome is Outcome.FALL and i_on.reason == reason) == falls_on, (jump, i_on)
        if falls_on and jump > -0.3:
            assert i_off.ok, jump  # without the check the narrow step is walked
    for jump, t_fall in ((-0.0413, (0.02, 0.05)), (-0.043, (0.0, 0.0))):
        uu = u.copy()
        uu[robot.input_names.index("hip_abduction")] += jump
        _, i_d = drake_on.step(x, uu, np.zeros(2))
        assert i_d.reason == reason and t_fall[0] <= i_d.time <= t_fall[1], (jump, i_d)
    # on the strike section the abduction is set at the mid-stance within the step: the same check there
    from studies.walker3d.gait import strike_state

    rs = Walker3d(type(robot.params)(section="strike", foot_collision=True))
    xs = strike_state(sm, x, u)
    uu = u.copy()
    uu[robot.input_names.index("hip_abduction")] -= 0.043
    _, i_s = make_step_map(rs, "compiled", tolerance=TOL).step(xs, uu, np.zeros(2))
    assert i_s.outcome is Outcome.FALL and i_s.reason == reason


def test_a_centre_of_pressure_already_off_the_foot_where_a_phase_starts_is_a_fall_with_phase_start_falls(gait, walker):
    """A guard fires only on crossing into its region. With ankle roll Kp = 150 N m/rad (mid-stance section: the roll
    law acts over the whole step) the centre of pressure is already off the foot when single support starts at
    toe-off and the step was walked; with Kp = 300 it is off at the step's start, and the step was walked too.
    robot.params.phase_start_falls makes each a fall where that phase starts, on both engines; Kp = 100 walks
    either way, and the nominal step is the same with it on."""
    robot, sm = walker
    x, u = gait[0], gait[1]
    roll_kp = robot.input_names.index("ankle_roll_kp")
    gains = {}
    for kp in (100.0, 150.0, 300.0):
        gains[kp] = u.copy()
        gains[kp][roll_kp] = kp
    cop = [gd.name for gd in robot.guards_spec].index("cop_outside_foot")
    tr, _, walked, pt = sm.trace(x, gains[150.0], np.zeros(2))
    assert walked.ok
    g = sm.quantities(tr, pt)["guards"][:, cop]
    phase = tr[:, 1].astype(int)
    toe_off = np.flatnonzero((phase[:-1] == 0) & (phase[1:] == 1))[0] + 1
    assert np.all(g[: np.flatnonzero(phase == 0)[0]] > 0.0) and g[toe_off] <= 0.0  # inside, then off at toe-off
    tr300, _, walked300, pt300 = sm.trace(x, gains[300.0], np.zeros(2))
    assert walked300.ok and sm.quantities(tr300, pt300)["guards"][0, cop] <= 0.0  # off at the step's start
    on = Walker3d(type(robot.params)(phase_start_falls=True))
    reason = "centre of pressure left the foot"
    for engine, kw in (("compiled", {"tolerance": TOL}), ("drake", {"accuracy": 1e-10})):
        sm_on = make_step_map(on, engine, **kw)
        for kp, t_fall in ((150.0, tr[toe_off, 0]), (300.0, 0.0)):
            _, i = sm_on.step(x, gains[kp], np.zeros(2))
            assert i.outcome is Outcome.FALL and i.reason == reason, (engine, kp, i)
            if engine == "drake":  # (the compiled bout records no time for a fall)
                assert i.time == pytest.approx(t_fall, abs=1e-6), kp
        assert sm_on.step(x, gains[100.0], np.zeros(2))[1].ok, engine
    x_off, _ = sm.step(x, u, np.zeros(2))
    x_on, i_on = make_step_map(on, "compiled", tolerance=TOL).step(x, u, np.zeros(2))
    assert i_on.ok and np.array_equal(x_on, x_off)


@pytest.mark.parametrize("w", [[0.08, 0.0], [0.05, 0.0], [-0.08, 0.0]])  # steps up and down at every footfall
def test_large_disturbances_fall_with_a_reason(gait, walker, w):
    robot, sm = walker
    x, u, info, tr, p = gait
    z, steps = x, 0
    for _ in range(20):
        z, i = sm.step(z, u, np.array(w, float))
        if not i.ok:
            break
        steps += 1
    assert i.outcome is Outcome.FALL and i.reason, (steps, i)
    valid = (
        {g.reason for g in robot.guards_spec if g.kind == "fall"}
        | set(robot.strike_fall_reasons)
        | set(robot.extra_fall_reasons)
        | {"stall"}
    )
    assert i.reason in valid


def test_slow_gait_and_wide_steps(walker):
    from studies.walker3d.gait import find_gait
    from plants.walker3d import Walker3dParams

    for params, width in ((dict(gait="slow"), 0.15), (dict(target_step_width=0.20), 0.20)):
        robot = Walker3d(Walker3dParams(**params))
        sm = walker[1]
        sm_robot = sm.robot
        sm.robot = robot  # same model (the targets differ only)
        try:
            x, u, info, r, n, _ = find_gait(sm, robot.x_guess(), robot.u_guess(), robot.targets, 1e-9)
            # a gait: the whole section state comes back after a step (the targets above hold by the search's own
            # residual), stance abduction included (not one of the search's unknowns)
            x_next, again = sm.step(x, u, sm.zero_disturbance())
        finally:
            sm.robot = sm_robot
        assert again.ok and np.max(np.abs(x_next - x)) < 1e-8
        v, L, W = robot.targets
        assert info.speed == pytest.approx(v, rel=1e-6) and info.step_length == pytest.approx(L, rel=1e-6)
        assert info.step_width == pytest.approx(width, rel=1e-6)


def test_the_phase_start_falls_slow_gait_is_found_at_the_presets_engine_tolerance():
    """conf/experiment/walker3d/phase_start_falls.yaml integrates the gait search at 1e-12: with the ankle spring at
    200 N m/rad the slow gait's search at 1e-10 stalled at 2.7e-10, the step map's own noise there."""
    from studies.walker3d.gait import find_gait
    from plants.walker3d import Walker3dParams

    robot = Walker3d(Walker3dParams(gait="slow", ankle_stiffness=200.0, phase_start_falls=True))
    sm = make_step_map(robot, "compiled", tolerance=1e-12)
    x, u, info, r, n, _ = find_gait(sm, robot.x_guess(), robot.u_guess(), robot.targets, 1e-10)
    assert r <= 1e-10 and info.speed == pytest.approx(1.00, rel=1e-9)
    x_next, again = sm.step(x, u, sm.zero_disturbance())
    assert again.ok and np.max(np.abs(x_next - x)) < 1e-10


def test_a_gait_search_stalled_on_the_step_maps_noise_says_to_tighten_the_engine():
    """A step map whose output carries 1e-8 of noise cannot be solved to 1e-10: the error names the engine's
    tolerance, not the guess; a step map with no gait near the guess (every step falls) names the guess."""
    from types import SimpleNamespace

    from pipeline.limit_cycle import LimitCycleError
    from studies.walker3d.gait import find_gait

    robot = Walker3d()
    v, L, W = robot.targets

    class Noisy:
        def __init__(self, falls=False):
            self.falls = falls

        def zero_disturbance(self):
            return np.zeros(2)

        def step(self, x, u, w):
            # deterministic, rough below 1e-9, and never below 5e-9 on all three targets at once
            e = 1e-8 * np.sin(1e9 * (np.sum(x) + np.sum(u)) + np.arange(3))
            info = SimpleNamespace(
                ok=not self.falls,
                reason="a fall" if self.falls else "",
                speed=v + e[0],
                step_length=L + e[1],
                step_width=W + e[2],
            )
            return 0.5 * (x + robot.x_guess()), info  # contracts to the guess: a gait there, within the noise

    with pytest.raises(LimitCycleError, match="tighten engine.settings.tolerance"):
        find_gait(Noisy(), robot.x_guess(), robot.u_guess(), robot.targets, 1e-10)
    with pytest.raises(LimitCycleError, match="give a guess nearer the gait"):
        find_gait(Noisy(falls=True), robot.x_guess(), robot.u_guess(), robot.targets, 1e-10)

    class Edge(Noisy):
        """the targets met at 1 N m more push-off than the guess, beyond a wall of falls at 1e-3 N m more: the
        search is pinned against the wall"""

        def step(self, x, u, w):
            xn, info = super().step(x, u, w)
            ok = u[4] < robot.u_guess()[4] + 1e-3  # push-off torque: more than this falls
            return xn, SimpleNamespace(
                ok=ok,
                reason=None if ok else "swing foot did not clear the ground",
                speed=v + 0.1 - 0.1 * (u[4] - robot.u_guess()[4]),
                step_length=L,
                step_width=W,
            )

    with pytest.raises(
        LimitCycleError,
        match=r"of its steps fell \(most: 'swing foot did not clear the ground', \d+\), "
        r"so it may have stopped at the edge.*studies.walker3d.continuation",
    ):
        find_gait(Edge(), robot.x_guess(), robot.u_guess(), robot.targets, 1e-10)


# ---- once-per-step control: families, LQR, bouts, disturbances ----------- --------------------------
FAMILIES = {
    "step_width": ["hip_abduction"],
    "foot_placement": ["hip_abduction", "hip_flexion_target"],
    "ankle_roll": ["ankle_roll_kp", "ankle_roll_kd"],
    "pushoff": ["pushoff_torque"],
}
SCALE = {
    "hip_abduction": 0.02,
    "hip_flexion_target": 0.05,
    "ankle_roll_kp": 50.0,
    "ankle_roll_kd": 5.0,
    "pushoff_torque": 5.0,
}


@pytest.fixture(scope="module")
def controlled(gait, walker):
    """The gait with the roll law's rest state from the cycle, its linearization on all five inputs,
    and each family's LQR gain (Q = 1, R = 1 in units of the input's scale, as conf/ gives them)."""
    from pipeline.design import lqr_gain
    from pipeline.limit_cycle import linearize

    robot, sm = walker
    x, u, info, tr, p = gait
    ds = np.flatnonzero(tr[:, 1] == 0)[0]
    robot.params.roll_rest_angle, robot.params.roll_rest_rate = tr[ds, 2 + wm.AI], tr[ds, 2 + 8 + wm.AI]
    names = list(robot.input_names)
    scale = np.array([SCALE[n] for n in names])
    lin = linearize(sm, x, u, list(range(5)), 1e-5, scale)
    gains = {}
    for fam, inputs in FAMILIES.items():
        cols = [names.index(i) for i in inputs]
        gains[fam] = (cols, lqr_gain(lin.A, lin.B[:, cols], np.eye(6), np.diag(1.0 / scale[cols] ** 2)))
    yield x, u, lin, gains
    robot.params.roll_rest_angle, robot.params.roll_rest_rate = None, None


def test_lqr_gains_stabilize_the_linear_step_map(controlled):
    x, u, lin, gains = controlled
    assert np.max(np.abs(np.linalg.eigvals(lin.A))) > 1.0  # the uncontrolled gait is (mildly) unstable
    for fam, (cols, K) in gains.items():
        rho = np.max(np.abs(np.linalg.eigvals(lin.A - lin.B[:, cols] @ K)))
        assert rho < 1.0, (fam, rho)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_the_closed_loop_map_is_the_linear_one_near_the_cycle(controlled, walker, family):
    """Each family's Floquet multipliers of the nonlinear closed loop (finite differences of x -> P(x, u(x)))
    equal the linear model's eig(A - B K), all inside the unit circle (no input at its limit)."""
    from pipeline.limit_cycle import jacobian

    robot, sm = walker
    x, u, lin, gains = controlled
    cols, K = gains[family]

    def closed(z):
        uu = u.copy()
        uu[cols] = u[cols] - K @ (z - x)
        return sm.step(z, uu, sm.zero_disturbance())[0]

    J = jacobian(closed, x, 1e-6)
    assert np.max(np.abs(J - (lin.A - lin.B[:, cols] @ K))) < 1e-3 * np.max(np.abs(J))
    assert np.max(np.abs(np.linalg.eigvals(J))) < 1.0


def test_the_compiled_bout_is_the_generic_closed_loop(controlled, walker):
    """Per-input limits, the inputs not controlled at u_base, and the disturbance rows: the compiled bout
    takes the same steps as the step-by-step loop of StepMap.bout."""
    from plants.contract import StepMap

    robot, sm = walker
    x, u, lin, gains = controlled
    cols, K = gains["foot_placement"]
    rng = np.random.default_rng(3)
    W = np.column_stack([0.02 * rng.uniform(-0.5, 0.5, 30), 2.0 * rng.uniform(-1, 1, 30)])
    limits = [(-0.40, 0.25), (0.70, 0.74)]  # the second binds: the law is clipped
    fast = sm.bout(x, x, u[cols], K, limits, cols, W, u_base=u)
    slow = StepMap.bout(sm, x, x, u[cols], K, limits, cols, W, u_base=u)
    assert fast[:3] == slow[:3] and fast[0] > 5
    assert fast[4] == pytest.approx(
        slow[4], rel=1e-6
    )  # the feedback sums in another order: round-off, grown over 30 steps
    assert all(fast[3][j] == pytest.approx(slow[3][j], rel=1e-6, abs=1e-9) for j in robot.joint_names)


def test_lateral_impulse_acts_at_toe_off_in_both_engines(gait, walker):
    """The impulse (default: at toe-off, the end of double support) moves the walker sideways; the Drake
    engine agrees; applied at the strike instead, the double-support contacts take nearly all of it."""
    robot, sm = walker
    x, u = gait[0], gait[1]
    x0, _ = sm.step(x, u, np.zeros(2))
    x1, info = sm.step(x, u, np.array([0.0, 3.0]))
    assert info.ok and abs(x1[4] - x0[4]) > 0.02  # the ankle roll rate at the next mid-stance
    dk = make_step_map(robot, "drake", accuracy=1e-10)
    xd, info_d = dk.step(x, u, np.array([0.0, 3.0]))
    assert info_d.ok and np.max(np.abs(xd - x1)) < 1e-7
    at_strike = make_step_map(Walker3d(type(robot.params)(lateral_impulse_at="strike")), "compiled", tolerance=TOL)
    xs, _ = at_strike.step(x, u, np.array([0.0, 3.0]))
    assert abs(xs[4] - x0[4]) < 0.2 * abs(x1[4] - x0[4])


@pytest.fixture(scope="module")
def at_strike(gait, walker):
    """The step map on the strike section (just before one heel strike's impact to just before the next)
    and the gait's state there."""
    from studies.walker3d.gait import strike_state

    robot, sm = walker
    rs = Walker3d(type(robot.params)(section="strike"))
    return rs, make_step_map(rs, "compiled", tolerance=TOL), strike_state(sm, gait[0], gait[1])


def test_an_impulse_just_before_the_strike_is_in_the_strike_state(gait, walker, at_strike):
    """lateral_impulse_at=before_strike pushes an instant before the impact, in single support: the strike
    section's state (what a decision there reads) carries it, in its rates only; the whole step from
    mid-stance is its two halves; and it is nearly the push at the strike (the stance toe takes a little)."""
    robot, sm = walker
    x, u = gait[0], gait[1]
    rs, ss, z = at_strike
    imp = np.array([0.0, 3.0])
    before = Walker3d(type(robot.params)(section="strike", lateral_impulse_at="before_strike"))
    sb = make_step_map(before, "compiled", tolerance=TOL)
    z0, _ = sb.step(z, u, np.zeros(2))
    z1, info = sb.step(z, u, imp)
    n = sum(not name.endswith("_rate") for name in rs.strike_state_names)  # angles, then rates
    assert info.ok and np.max(np.abs(z1[:n] - z0[:n])) < 1e-12 and np.max(np.abs(z1[n:] - z0[n:])) > 0.01
    zs, _ = ss.step(z, u, imp)  # at the strike: inside this step's impact, so the state at the next strike moves too
    assert np.max(np.abs(zs[:n] - z0[:n])) > 1e-3
    mid = make_step_map(Walker3d(type(robot.params)(lateral_impulse_at="before_strike")), "compiled", tolerance=TOL)
    x_whole, _ = mid.step(x, u, imp)
    z_half, _ = mid.half_step(x, u, imp)
    x_halves, _ = mid.half_step(z_half, u, np.zeros(2))
    assert np.max(np.abs(x_whole - x_halves)) < 1e-9
    x0, _ = sm.step(x, u, np.zeros(2))
    x_strike, _ = make_step_map(
        Walker3d(type(robot.params)(lateral_impulse_at="strike")), "compiled", tolerance=TOL
    ).step(x, u, imp)
    assert np.linalg.norm(x_whole - x_strike) < 0.1 * np.linalg.norm(x_strike - x0)
    with pytest.raises(ValueError, match="before_strike"):
        make_step_map(Walker3d(type(robot.params)(lateral_impulse_at="before_strike")), "drake")


def test_the_strike_section_walks_the_same_gait(gait, walker, at_strike):
    """The state just before the impact is a fixed point of the strike section's map, whose step has the
    mid-stance step's period, speed, length and work; the two sections' Floquet multipliers agree (the
    four the mid-stance state does not span are ~0)."""
    from studies.walker3d.gait import floquet

    robot, sm = walker
    x, u, info = gait[:3]
    rs, ss, xs = at_strike
    assert len(xs) == len(rs.state_names) == 10
    xn, inf = ss.step(xs, u, ss.zero_disturbance())
    assert inf.ok and np.max(np.abs(xn - xs)) < 1e-8
    for a in ("period", "speed", "step_length", "step_width", "impact_loss"):
        assert getattr(inf, a) == pytest.approx(getattr(info, a), rel=1e-8), a
    # positive work integrates max(0, power): near a sign change of the hip's small late-stance power the
    # integrator's path (its first step) moves it by up to ~2e-4 J of 44 J, on either section
    assert all(
        inf.positive_work[j] == pytest.approx(info.positive_work[j], rel=1e-5, abs=1e-9) for j in robot.joint_names
    )
    m_mid, m_strike = floquet(sm, x, u, 1e-6), floquet(ss, xs, u, 1e-6)
    assert m_mid[0] > 1.0
    assert np.max(np.abs(m_strike[:3] - m_mid[:3])) < 1e-3
    assert (
        np.max(m_strike[3:]) < 0.02
    )  # a nilpotent block (stance abduction <- swing abduction <- u) under finite differences


def test_the_strike_section_is_the_same_walk_half_a_step_on(gait, walker, at_strike):
    """Under disturbances (patch heights, an impulse at toe-off), the strike map's states are the states just
    before the impacts of the mid-stance map's steps. The rows pair up as the strike section's docstring says:
    a step's patch is where it ends, its impulse acts after the impact it starts with."""
    from studies.walker3d.gait import strike_state

    robot, sm = walker
    x, u = gait[:2]
    rs, ss, xa = at_strike
    xm, impulse_before = x.copy(), 0.0
    for w in ([0.01, 2.0], [-0.015, -1.0], [0.005, 0.5]):
        pre = strike_state(sm, xm, u, np.array(w))
        xa, info = ss.step(xa, u, np.array([w[0], impulse_before]))
        assert info.ok and np.max(np.abs(xa - pre)) < 1e-8
        xm, _ = sm.step(xm, u, np.array(w))
        impulse_before = w[1]


def test_the_strike_state_can_carry_the_step_period_as_a_sensor(gait, walker, at_strike):
    """robot.params.period_in_state: the strike state's 11th number is the period of the step that ended at it;
    the walker's own 10 states step as without it, and nothing depends on the period (its column of A is 0)."""
    from pipeline.limit_cycle import linearize

    robot, sm = walker
    u, info = gait[1], gait[2]
    rs, ss, xs = at_strike
    rp = Walker3d(type(robot.params)(section="strike", period_in_state=True))
    sp = make_step_map(rp, "compiled", tolerance=TOL)
    assert (
        rp.state_names[-1] == "step_period" and len(rp.state_names) == 11 and rp.lqr_state_weight("step_period") == 0.0
    )
    w = np.array([0.004, 1.0])
    x10, i10 = ss.step(xs, u, w)
    x11, i11 = sp.step(np.append(xs, 0.3), u, w)  # the period in the state is not read
    assert i11.ok and np.array_equal(x11[:10], x10) and x11[10] == i10.period == i11.period
    z = np.append(xs, info.period)
    assert np.max(np.abs(sp.step(z, u, sp.zero_disturbance())[0] - z)) < 1e-8
    lin = linearize(sp, z, u, [4], 1e-5, [5.0])
    assert np.all(lin.A[:, 10] == 0.0) and np.abs(lin.A[10, :10]).max() > 1e-3  # the period reads the state before


def test_swing_hip_settling_on_a_known_approach():
    """A first-order approach from toe-off: it settles in the 2 % band at toe-off + tc ln 50, never crosses,
    and the trace read from mid-stance gives what the trace read from the strike does."""
    import pandas as pd

    from studies.walker3d.gait import swing_hip_settling

    T, ds, tc, phi, q0 = 0.6, 0.08, 0.07, 0.7, -0.6
    t = np.linspace(0.0, T, 6001)
    q = np.where(t < ds, q0, phi + (q0 - phi) * np.exp(-(t - ds) / tc))
    strike = pd.DataFrame({"t": t, "phase": np.where(t < ds, 0, 1), "q_hip_flexion": q})
    r = swing_hip_settling(strike, phi, T)
    assert r["settled"] == pytest.approx(
        (ds + tc * np.log(50.0)) / T, abs=5e-4
    )  # the excursion is read a sample after toe-off
    assert (
        r["first_on_target"] is None
        and r["overshoot_rad"] <= 0.0
        and r["excursion_rad"] == pytest.approx(1.3, rel=2e-3)
    )
    # the same step from mid-stance: the second half first, then the first half a period on (the strike's
    # post-impact row at the time of the pre-impact one, as in a trace)
    half = len(t) // 2
    mid = pd.DataFrame(
        {
            "t": np.r_[t[half:] - t[half], t[: half + 1] + T - t[half]],
            "phase": np.r_[strike.phase[half:], strike.phase[: half + 1]],
            "q_hip_flexion": np.r_[q[half:], q[: half + 1]],
        }
    )
    assert swing_hip_settling(mid, phi, T)["settled"] == pytest.approx(r["settled"], abs=1e-4)
    assert r["settles"]
    slow = strike.assign(q_hip_flexion=np.where(t < ds, q0, phi + (q0 - phi) * np.exp(-(t - ds) / (5 * tc))))
    assert not swing_hip_settling(slow, phi, T)["settles"]  # 5 tc ln 50 is past the strike


def test_swing_hip_settling_reads_the_same_from_either_section(gait, walker, at_strike):
    """The gait's swing hip crosses its target, overshoots and is back on it at the strike; the trace from
    mid-stance and the trace from the strike give the same settling time."""
    from studies.walker3d.gait import swing_hip_settling

    robot, sm = walker
    x, u, info = gait[:3]
    rs, ss, xs = at_strike
    cols = ["t", "phase", *(f"q_{n}" for n in robot.coordinate_names)]
    import pandas as pd

    reads = [
        swing_hip_settling(
            pd.DataFrame(m.trace(x0, u, m.zero_disturbance())[0][:, : len(cols)], columns=cols), u[0], info.period
        )
        for m, x0 in ((sm, x), (ss, xs))
    ]
    for r in reads:
        assert 0.5 < r["first_on_target"] < r["settled"] < 1.0 and r["overshoot_rad"] > 0.0
        assert abs(r["error_at_strike_rad"]) < 0.02 * r["excursion_rad"]
    assert reads[0]["settled"] == pytest.approx(reads[1]["settled"], abs=0.005)


def test_lqr_and_the_compiled_bout_on_the_strike_section(gait, at_strike):
    """The push-off and ankle-roll families decided at the strike (their section in conf/): LQR on the
    10-state map stabilizes it, the nonlinear closed loop's multipliers are eig(A - B K), and the compiled
    bout takes the generic loop's steps."""
    from pipeline.design import lqr_gain
    from pipeline.evaluation import inert_states
    from pipeline.limit_cycle import jacobian, linearize
    from plants.contract import StepMap

    rs, ss, xs = at_strike
    u = gait[1]
    names = list(rs.input_names)
    scale = np.array([SCALE[n] for n in names])
    lin = linearize(ss, xs, u, list(range(5)), 1e-5, scale)
    for fam in ("pushoff", "ankle_roll"):
        cols = [names.index(i) for i in FAMILIES[fam]]
        K = lqr_gain(lin.A, lin.B[:, cols], np.eye(10), np.diag(1.0 / scale[cols] ** 2))
        rho = np.max(np.abs(np.linalg.eigvals(lin.A - lin.B[:, cols] @ K)))
        assert rho < 1.0, (fam, rho)
    cols = [names.index("pushoff_torque")]
    K = lqr_gain(lin.A, lin.B[:, cols], np.eye(10), np.diag(1.0 / scale[cols] ** 2))
    # Neither push-off nor a disturbance moves the abduction angles (set at mid-stance, by step width only): their
    # gains are inert. With every input the law can move them.
    inert = {n for n, z in zip(rs.state_names, inert_states(lin.A, lin.B[:, cols], lin.W)) if z}
    assert inert == {"stance_abduction", "swing_abduction"}
    assert not inert_states(lin.A, lin.B, lin.W).any()

    def closed(z):
        uu = u.copy()
        uu[cols] = u[cols] - K @ (z - xs)
        return ss.step(z, uu, ss.zero_disturbance())[0]

    J = jacobian(closed, xs, 1e-6)
    lam = np.sort(np.abs(np.linalg.eigvals(J)))[::-1]
    lam_lin = np.sort(np.abs(np.linalg.eigvals(lin.A - lin.B[:, cols] @ K)))[::-1]
    assert lam[0] < 1.0 and abs(lam[0] - lam_lin[0]) < 1e-3
    rng = np.random.default_rng(4)
    W = np.column_stack([0.006 * rng.uniform(-0.5, 0.5, 30), np.zeros(30)])
    limits = [(-150.0, 150.0)]
    fast = ss.bout(xs, xs, u[cols], K, limits, cols, W, u_base=u)
    slow = StepMap.bout(ss, xs, xs, u[cols], K, limits, cols, W, u_base=u)
    assert fast[:3] == slow[:3] and fast[0] > 5
    assert fast[4] == pytest.approx(slow[4], rel=1e-6)


def test_the_gait_sensitivity_norms_first_term_on_the_strike_section_is_the_strikes_delay(gait, walker, at_strike):
    """A step of the strike section runs from one strike to the next, so the norm's first term (the disturbed
    step's own) is the delay of the strike onto the lowered patch, 1 / v_z, whatever the law: the law acts at the
    strike before, on x*. Only the rest, the recovery, is the law's; the norm is the two parts' root sum of squares.
    Measured: the first term 1.3865 s/m under both laws, 1 / v_z 1.3850; the rest 4.00 open loop, 11.86 under
    this LQR gain (Q = 1, R = 1 in the input's scale)."""
    from pipeline.design import lqr_gain
    from pipeline.evaluation import Policy, gait_sensitivity
    from pipeline.limit_cycle import linearize

    robot, sm = walker
    rs, ss, xs = at_strike
    u = gait[1]
    v_z = _landing_speed(robot, sm, gait[3], gait[4])
    names = list(rs.input_names)
    cols = [names.index("pushoff_torque")]
    scale = np.array([SCALE[n] for n in names])
    lin = linearize(ss, xs, u, cols, 1e-5, scale[cols])
    K = lqr_gain(lin.A, lin.B, np.eye(10), np.diag(1.0 / scale[cols] ** 2))
    parts = {}
    for name, gain in (("open loop", np.zeros_like(K)), ("push-off LQR", K)):
        g = gait_sensitivity(ss, Policy(xs, u[cols], gain, ((-150.0, 150.0),), np.array(cols), u))
        assert len(g["period_change_s"]) == g["n_steps"] == 20 and g["step_down_m"] == 0.001
        assert g["first_term"] == pytest.approx(1.0 / v_z, rel=5e-3), (name, g["first_term"], 1.0 / v_z)
        assert g["norm"] == pytest.approx(np.hypot(g["first_term"], g["norm_after_first"]), rel=1e-12)
        parts[name] = g["norm_after_first"]
    assert parts["push-off LQR"] != pytest.approx(parts["open loop"], rel=1e-3), parts  # the recovery is the law's


@pytest.fixture(scope="module")
def per_input_walker(gait, walker):
    """The step map on section per_input (each input at its own time), the roll law's rest state from the cycle, the
    gait's per-input state, and the half steps' linearization on all five inputs."""
    from studies.walker3d import sections

    robot, sm = walker
    x, u, info, tr, p = gait
    ds = np.flatnonzero(tr[:, 1] == 0)[0]
    rs = Walker3d(
        type(robot.params)(section="per_input", roll_rest_angle=tr[ds, 2 + wm.AI], roll_rest_rate=tr[ds, 2 + 8 + wm.AI])
    )
    ss = make_step_map(rs, "compiled", tolerance=TOL)
    xs, half = ss.half_step(x, u, ss.zero_disturbance())
    assert half.ok
    z = rs.per_input_state(x, xs, u)
    scale = np.array([SCALE[n] for n in rs.input_names])
    a, b = sections.half_linearizations(ss, z, u, list(range(5)), 1e-5, scale)
    return rs, ss, z, (a, b), scale


def _per_input_law_step(ss, z, K, z_star, u_star, w, lo=-np.inf, hi=np.inf):
    """One step of the per-input law in Python (the kernel's bout_per_input does this in compiled code): the mid-stance
    inputs from [x_m, c_s], half a step, the strike inputs from [x_s, c_m], the other half. (z', info of each half)."""
    rs = ss.robot
    strike, mid = rs.input_groups()
    nm = len(rs.midstance_state_names)
    na = nm + len(strike)
    lo, hi = np.broadcast_to(lo, len(u_star)), np.broadcast_to(hi, len(u_star))  # per robot input (K's rows here)
    u = u_star.copy()
    u[list(strike)] = z[nm:na]
    u[list(mid)] = np.clip(u_star[list(mid)] - K[list(mid), :na] @ (z[:na] - z_star[:na]), lo[list(mid)], hi[list(mid)])
    xs, ia = ss.half_step(z[:nm], u, w)
    if not ia.ok:
        return None, ia, None
    zb = np.concatenate([xs, u[list(mid)]])
    u[list(strike)] = np.clip(
        u_star[list(strike)] - K[list(strike), na:] @ (zb - z_star[na:]), lo[list(strike)], hi[list(strike)]
    )
    xm, ib = ss.half_step(xs, u, w)
    return (rs.per_input_state(xm, xs, u) if ib.ok else None), ia, ib


def test_the_per_input_section_is_two_half_steps_of_the_same_walk(gait, walker, at_strike, per_input_walker):
    """Section per_input's step is two half steps: mid-stance to just before the impact (the strike section's state),
    then on to mid-stance. On the gait its state is a fixed point with the gait's period; with every gain zero its
    compiled bout walks the mid-stance map's bout under disturbances."""
    robot, sm = walker
    x, u, info = gait[:3]
    rs, ss, z, _, _ = per_input_walker
    _, _, xs_strike = at_strike
    nm = len(rs.midstance_state_names)
    assert len(z) == len(rs.state_names) == 21 and rs.state_names[nm : nm + 3] == (
        "held_ankle_roll_kp",
        "held_ankle_roll_kd",
        "held_pushoff_torque",
    )
    assert np.max(np.abs(z[nm + 3 : nm + 13] - xs_strike)) < 1e-8
    zn, inf = ss.step(z, u, ss.zero_disturbance())
    assert inf.ok and np.max(np.abs(zn - z)) < 1e-8
    for a in ("period", "speed", "step_length", "step_width", "impact_loss"):
        assert getattr(inf, a) == pytest.approx(getattr(info, a), rel=1e-8), a
    rng = np.random.default_rng(5)
    W = np.column_stack([0.01 * rng.uniform(-0.5, 0.5, 15), rng.uniform(-2.0, 2.0, 15)])
    whole = sm.bout_records(x, x, u[:1], np.zeros((1, 6)), [(-1.0, 2.0)], [0], W, u)
    halves = ss.bout_records(z, z, u[:1], np.zeros((1, 21)), [(-1.0, 2.0)], [0], W, u)
    assert whole[0] == halves[0] == 15 and whole[1] == halves[1]
    # a whole step locates the strike inside one integration, the halves start a new one there: 1e-10 per step
    assert np.allclose(halves[3], whole[3], rtol=1e-5, atol=1e-8)


def test_per_input_lqr_is_the_periodic_optimum_and_the_compiled_loop_is_the_law(gait, per_input_walker):
    """All five inputs each at its own time: the periodic Riccati gain stabilizes the period-2 model, no nearby gain
    of its structure costs less, the nonlinear closed loop's multipliers are the model's, and the compiled bout
    takes the Python loop's steps."""
    from studies.walker3d import sections
    from pipeline.limit_cycle import jacobian

    u = gait[1]
    rs, ss, z, (a, b), scale = per_input_walker
    index = list(range(5))
    m = sections.model(rs, index, a.A, a.B, b.A, b.B)
    Q = np.array([0.0 if n.startswith("held_") else 1.0 for n in rs.state_names])
    R = 1.0 / scale**2
    K = sections.periodic_lqr(m, Q, R)
    assert np.all(K[~sections.mask(rs, index)] == 0.0)
    assert np.abs(sections.closed_loop_multipliers(m, np.zeros_like(K))[0]) > 1.0
    rho = np.abs(sections.closed_loop_multipliers(m, K)[0])
    assert rho < 1.0

    def cost(Kt, n=400):  # sum over the two stages of z'Qz + u'Ru from each unit start z_a, on the linear model
        Ka, Kb = Kt[m.mid_rows, : m.n_a], Kt[m.strike_rows, m.n_a :]
        Qa, Qb, Ra, Rb = np.diag(Q[: m.n_a]), np.diag(Q[m.n_a :]), np.diag(R[m.mid_rows]), np.diag(R[m.strike_rows])
        Za, total = np.eye(m.n_a), 0.0
        for _ in range(n):
            Ua = -Ka @ Za
            Zb = m.Fa @ Za + m.Ga @ Ua
            Ub = -Kb @ Zb
            total += (
                np.trace(Za.T @ Qa @ Za)
                + np.trace(Ua.T @ Ra @ Ua)
                + np.trace(Zb.T @ Qb @ Zb)
                + np.trace(Ub.T @ Rb @ Ub)
            )
            Za = m.Fb @ Zb + m.Gb @ Ub
        return total

    J = cost(K)
    rng = np.random.default_rng(0)
    where = sections.mask(rs, index)
    for _ in range(3):
        D = np.where(where, rng.normal(size=K.shape), 0.0) * 1e-3 * np.abs(K).max()
        assert cost(K + D) > J and cost(K - D) > J
    # the nonlinear closed loop over a whole step, on z_a = [x_m, c_s]
    w0 = ss.zero_disturbance()

    def closed(za):
        zz = z.copy()
        zz[: m.n_a] = za
        zn, ia, ib = _per_input_law_step(ss, zz, K, z, u, w0)
        return zn[: m.n_a]

    lam = np.sort(np.abs(np.linalg.eigvals(jacobian(closed, z[: m.n_a], 1e-6))))[::-1]
    assert abs(lam[0] - rho) < 1e-3
    # the compiled bout (bout_per_input) against the Python loop of the same law, with limits and disturbances
    W = np.column_stack([0.012 * rng.uniform(-0.5, 0.5, 25), rng.uniform(-3.0, 3.0, 25)])
    lo = np.array([0.20, -0.40, -300.0, -30.0, -150.0])  # the robot's input order (conf/controller's limits)
    hi = np.array([1.30, 0.25, 300.0, 30.0, 150.0])
    steps, outcome, reason, rec = ss.bout_records(z, z, u, K, list(zip(lo, hi)), index, W, u)
    zz, periods = z.copy(), []
    for w in W:
        zz, ia, ib = _per_input_law_step(ss, zz, K, z, u, w, lo, hi)
        if zz is None:
            break
        periods.append(ia.period + ib.period)
    assert steps == len(periods) > 5
    assert np.allclose(rec[:, 0], periods, rtol=1e-9)


def test_all_inputs_each_at_its_own_time_through_the_pipeline(tmp_path):
    """controller=all_inputs (section per_input) end to end on tiny budgets: the fixed point on both sections, the
    periodic LQR, CMA-ES searching only the gains of the per-input structure, the evaluation and the report's note."""
    from conftest import compose

    from studies.walker3d import sections
    from pipeline.schema import validate
    from pipeline.orchestration import run_study
    from pipeline.store import ArtifactStore
    from plants import ROBOTS
    from reports.html import build_html

    store = tmp_path / "store"
    study = validate(
        compose(
            [
                "robot=walker3d",
                "controller=all_inputs",
                "design=cmaes",
                "design.cmaes.max_generations=1",
                "design.cmaes.population=4",
                "executor.workers=1",
                "evaluation.n_steps=10",
                f"store={store}",
            ]
        )
    )
    assert study.controller.section == "per_input" and len(study.state_names) == 21
    assert study.design.cmaes.scale_floor == "row_column"  # auto: the per-input law's gains have several units
    assert [q for n, q in zip(study.state_names, study.design.lqr.Q) if n.startswith("held_")] == [0.0] * 5
    run = run_study(study, ArtifactStore(store))
    a = run.artifacts
    assert a["limit_cycle"].summary["residual"] < 1e-8
    assert {"A1", "B1", "W1", "A2", "B2", "W2"} <= set(a["linearize"].table["matrix"])
    assert a["lqr"].summary["closed_loop_max_multiplier"] < 1.0
    K0, K = a["lqr"].matrix("K"), np.asarray(a["cmaes"].summary["K"])
    index = [study.robot_inputs.index(n) for n in study.controller.inputs]
    outside = ~sections.mask(ROBOTS["walker3d"](study.robot_params), index)
    # neither gain lets an input read the other section's state
    assert np.all(K0[outside] == 0.0) and np.all(K[outside] == 0.0) and a["cmaes"].summary["generations"] == 1
    assert a["evaluate"].summary["h_mean"] > 0.0 and np.isfinite(a["evaluate"].summary["gait_sensitivity_norm"])
    # conf/evaluation/walker3d.yaml: the CMA-ES gain and the LQR gain it started from on 20 patterns no design saw
    held, seed = a["evaluate"].summary["held_out"], a["evaluate"].summary["held_out_seed"]
    assert held["patterns"] == seed["patterns"] == list(range(1, 21)) and seed["gains_from"] == "lqr"
    assert min(held["h_per_pattern"]) > 0.0 and min(seed["h_per_pattern"]) > 0.0
    page = build_html(run, [])
    assert "each at its own time" in page and "Linear-model analyses at mid-stance" in page  # the whole step's model


def test_the_tolerance_search_brackets_a_fall(controlled, walker):
    from types import SimpleNamespace

    from pipeline.evaluation import Policy, max_tolerable_disturbance
    from pipeline.registry import DISTURBANCES

    robot, sm = walker
    x, u, lin, gains = controlled
    cols, K = gains["pushoff"]
    cfg = SimpleNamespace(
        seed=0,
        n_steps=15,
        initial_magnitude=0.004,
        growth=2.0,
        bisection_tolerance=0.1,
        max_magnitude=1.0,
        initial_magnitude_by_disturbance={},
    )
    r = max_tolerable_disturbance(
        sm, Policy(x, u[cols], K, [(-150.0, 150.0)], np.array(cols), u), DISTURBANCES["ground_height"], cfg, 0
    )
    assert 0.0 < r.magnitude < r.first_failure < np.inf and not r.capped
    by_m = {m: b for m, b in r.trials}
    assert by_m[r.magnitude].survived and not by_m[r.first_failure].survived and by_m[r.first_failure].reason
    assert r.first_failure - r.magnitude <= 0.1 * r.first_failure
    # started higher on the grid 0.004 * 2^k (conf/evaluation/walker3d.yaml): the same magnitudes from the first fall
    # on, the same result (survival is monotonic on this pattern), the small magnitudes not walked
    walked = {m: b.steps for m, b in r.trials}
    found = {}
    for start in (0.016, 0.512):  # below the tolerance, and above it: halved down to it, each bout a fall
        starts = SimpleNamespace(**{**vars(cfg), "initial_magnitude_by_disturbance": {"ground_height": start}})
        found[start] = s = max_tolerable_disturbance(
            sm, Policy(x, u[cols], K, [(-150.0, 150.0)], np.array(cols), u), DISTURBANCES["ground_height"], starts, 0
        )
        assert (s.magnitude, s.first_failure) == (r.magnitude, r.first_failure), start
        assert s.trials[1][0] == start and all(walked[m] == b.steps for m, b in s.trials if m in walked)
        skipped = set(walked) - {m for m, _ in s.trials}
        assert skipped and max(skipped) < r.magnitude and min(skipped) == cfg.initial_magnitude
    below, above = found[0.016], found[0.512]
    assert [m for m, _ in below.trials] == [m for m, _ in r.trials if m == 0.0 or m >= 0.016]
    assert sum(b.steps for _, b in below.trials) < sum(walked.values())
    assert all(not b.survived and m > r.first_failure for m, b in above.trials if m not in walked)


# every family under both random disturbances, and push-off under each probe: (start, cap) of the search in the
# disturbance's unit (m or N s); a 15-step bout, as above
_SEARCHES = [(f, d) for f in FAMILIES for d in ("ground_height", "lateral_impulse")] + [
    ("pushoff", d) for d in ("step_down", "steps_down", "single_impulse")
]


@pytest.mark.parametrize("family, disturbance", _SEARCHES)
def test_each_familys_tolerance_search_brackets_a_fall_under_each_disturbance(controlled, walker, family, disturbance):
    """Under the LQR gain of each single family (mid-stance), the search ends on a survived magnitude and a fall within
    10 % above it, the bout there ending for a named reason: the tolerance is bracketed by a fall, not capped, for
    each of them under both random disturbances and for push-off under each probe."""
    from types import SimpleNamespace

    from pipeline.evaluation import Policy, max_tolerable_disturbance
    from pipeline.registry import DISTURBANCES

    robot, sm = walker
    x, u, lin, gains = controlled
    cols, K = gains[family]
    d = DISTURBANCES[disturbance]
    start, cap = (0.004, 1.0) if d.unit == "m" else (0.5, 200.0)
    cfg = SimpleNamespace(
        seed=0,
        n_steps=15,
        initial_magnitude=start,
        growth=2.0,
        bisection_tolerance=0.1,
        max_magnitude=cap,
        initial_magnitude_by_disturbance={},
    )
    r = max_tolerable_disturbance(sm, Policy(x, u[cols], K, [(-1e6, 1e6)] * len(cols), np.array(cols), u), d, cfg, 0)
    assert 0.0 < r.magnitude < r.first_failure <= cap and not r.capped, (r.magnitude, r.first_failure)
    assert r.first_failure - r.magnitude <= 0.1 * r.first_failure
    by_m = dict(r.trials)
    assert by_m[r.magnitude].survived and by_m[r.magnitude].steps == cfg.n_steps
    fall = by_m[r.first_failure]
    assert not fall.survived and fall.steps < cfg.n_steps and fall.reason


def test_reduced_order_law_probe_energy_and_sensitivity_stages(tmp_path):
    """The reduced-order push-off law end to end on tiny budgets: the regression reads only its sensor,
    CMA-ES searches only that gain, a deterministic probe (one step down) is the disturbance, and the
    energy stage and the gait sensitivity norm come out."""
    from conftest import compose

    from pipeline.schema import validate
    from pipeline.orchestration import run_study
    from pipeline.store import ArtifactStore

    store = tmp_path / "store"
    study = validate(
        compose(
            [
                "robot=walker3d",
                "controller=pushoff_reduced",
                "design=regression_cmaes",
                "disturbance=step_down",
                "design.cmaes.max_generations=1",
                "design.cmaes.population=4",
                "executor.workers=1",
                "design.regression.n_steps=20",
                "design.regression.patterns=2",
                "evaluation.n_steps=10",
                "~evaluation.engine_settings.compiled",
                "evaluation.energy_levels=3",
                "evaluation.energy_magnitudes=[0.5]",
                f"store={store}",
            ]
        )
    )
    run = run_study(study, ArtifactStore(store))
    a = run.artifacts
    states = list(study.state_names)  # the section state at pushoff_reduced's section (heel strike)
    K_reg = a["regression"].matrix("K")
    assert np.count_nonzero(K_reg) == 1 and K_reg[0, states.index("ankle_roll_rate")] != 0.0
    assert 0.0 < a["regression"].summary["rms_error_relative"] < 1.0 and a["regression"].summary["samples"] >= 20
    K = np.asarray(a["cmaes"].summary["K"])
    assert np.flatnonzero(K[0]).tolist() == [states.index("ankle_roll_rate")] and K.shape[0] == 1
    ev = a["evaluate"].summary
    assert ev["unit"] == "m" and ev["h_mean"] > 0.0 and np.isfinite(ev["gait_sensitivity_norm"])
    # the norm's parts come out of the store with it, and the report shows them
    from reports.html import _sensitivity_parts

    parts = ev["gait_sensitivity"]
    assert parts["norm"] == ev["gait_sensitivity_norm"] and len(parts["period_change_s"]) == 20
    assert parts["first_term"] == pytest.approx(parts["period_change_s"][0] / parts["step_down_m"])
    assert _sensitivity_parts(ev) == f"{parts['first_term']:+.3g} / {parts['norm_after_first']:.3g}"
    assert _sensitivity_parts({"gait_sensitivity_norm": 1.0}) == "-"  # an artifact stored before the parts were
    energy = a["energy"].table
    # three levels from 0 to h, then the magnitude asked for beyond them (a 0.5 m step down: a fall)
    assert sorted(energy["level"].unique()) == [0, 1, 2, 3] and energy["magnitude"].is_monotonic_increasing
    assert energy["magnitude"].iloc[2] == pytest.approx(ev["h_mean"]) and energy["magnitude"].iloc[3] == 0.5
    walked = energy[energy["level"] < 3]
    assert (walked["work_total_J"] > 0).all() and walked["survived"].all() and not energy["survived"].iloc[3]
    assert a["energy"].summary["survived"] == [1.0, 1.0, 1.0, 0.0]
    fell = energy.iloc[3]  # 0.5 m: a bout with no step has no work per step (NaN), not 0 J
    assert (
        int(fell["steps"]) == 0 and np.isnan(fell["work_total_J"]) and np.isnan(a["energy"].summary["total_work_J"][3])
    )
    # The report names searched gains that do nothing: the full-state push-off law's on the abduction angles, which
    # neither push-off nor the disturbance moves; the reduced law searches its sensor's gain only.
    from reports.html import _inert_note

    full_state = validate(compose(["robot=walker3d", "controller=pushoff", "design=cmaes"]))
    assert "stance_abduction, swing_abduction" in _inert_note(a["linearize"], full_state)
    assert _inert_note(a["linearize"], study) == ""
    # Beside the study: a probe (one step down, in m: % of the leg) has no published figure, not the lateral
    # impulse's N s; the regression's error stands beside the study's 19.5 %; the study's reduced law under random
    # ground height is its 1.8 % after CMA-ES
    import html
    import re

    from studies.walker3d.report import _study_comparison
    from studies.walker3d.published import LEG_M, published

    page = _study_comparison(run)
    cells = [
        html.unescape(re.sub(r"<[^>]+>", "", c)).strip() for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", page, re.S)
    ]
    row = dict(zip(cells[: len(cells) // 2], cells[len(cells) // 2 :]))
    assert row["study (% leg length)"] == "-" and row["ours (% leg length)"] == f"{ev['h_mean'] * 100 / LEG_M:.6g}"
    assert row["regression RMS error ours"] == f"{100 * a['regression'].summary['rms_error_relative']:.1f} %"
    assert row["regression RMS error study"] == "about 19.5 %" and row["sensors"] == "ankle_roll_rate"
    assert published("pushoff", "step_down", "cmaes", "normal") is None
    # the traced step of a law decided at heel strike runs from the strike (the caption says so)
    from reports.html import build_html

    page = build_html(run, [])
    assert "One step of the gait, heel strike to heel strike" in page
    # its linear analyses are on the strike section's model, and the heading says so
    assert "Linear-model analyses at heel strike" in page and "Linear-model analyses at mid-stance" not in page
    assert published("pushoff_reduced", "ground_height", "cmaes", "normal") == pytest.approx(0.018 * LEG_M)


def test_a_nominal_outside_the_input_limits_fails_before_the_design_and_keeps_the_gait(tmp_path):
    """The gait's u* comes out of the limit cycle: limits that exclude it (the law clipped below its own nominal)
    stop the run with the input, its u* and limits of the same width about it, before any design; the gait stays."""
    from conftest import compose

    from plants import ConfigError
    from pipeline.schema import validate
    from pipeline.orchestration import run_study
    from pipeline.store import ArtifactStore

    store = tmp_path / "store"
    study = validate(
        compose(
            [
                "robot=walker3d",
                "controller=foot_placement",
                "design=lqr",
                "controller.limits=[[-0.4,0.25],[0.8,1.3]]",
                f"store={store}",
            ]
        )
    )
    with pytest.raises(
        ConfigError,
        match=r"hip_flexion_target u\* = 0.72\d* lies outside \[0.8, 1.3\].*"
        r"controller.limits=\[\[-0.4,0.25\],\[0.4709,0.9709\]\]",
    ):
        run_study(study, ArtifactStore(store))
    assert sorted(p.name for p in store.iterdir()) == ["gait_trace", "limit_cycle"]
    # The same limits as offsets from u* (limits_about: nominal) follow the gait: the law's clip is u* + offsets,
    # u* = 0.7209 rad for hip_flexion_target (the message above: 0.4709 + 0.25), -0.0792 rad for hip_abduction (the
    # gait's 0.15 m step width), and the policy clips there
    from pipeline.orchestration import stage_configs
    from pipeline.stages import law_limits, policy
    from pipeline.store import stage_key

    [lc_path] = (store / "limit_cycle").glob("*.parquet")
    lc = ArtifactStore(store).read("limit_cycle", lc_path.name.removesuffix(".parquet"))
    about = validate(
        compose(
            [
                "robot=walker3d",
                "controller=foot_placement",
                "design=lqr",
                "controller.limits_about=nominal",
                "controller.limits=[[-0.1,0.2],[-0.25,0.25]]",
                f"store={store}",
            ]
        )
    )
    (lo0, hi0), (lo1, hi1) = law_limits(about, lc)
    assert (lo0, hi0) == pytest.approx((-0.1792, 0.1208), abs=1e-4) and (lo1, hi1) == pytest.approx(
        (0.4709, 0.9709), abs=1e-4
    )
    assert policy(about, lc, np.zeros((2, len(about.state_names)))).limits == ((lo0, hi0), (lo1, hi1))
    # the same numbers read as absolute limits are another law: the mode enters the keys of the stages that clip
    same_numbers = validate(
        compose(
            [
                "robot=walker3d",
                "controller=foot_placement",
                "design=lqr",
                f"store={store}",
                "controller.limits=[[-0.1,0.2],[-0.25,0.25]]",
            ]
        )
    )
    a, b = ({n: stage_key(n, c, {}, 1) for n, c in stage_configs(s).items()} for s in (about, same_numbers))
    assert [n for n in a if a[n] != b[n]] == ["regression", "cmaes", "evaluate"]


def test_the_gait_continuation_walks_a_parameter_path_and_prints_each_gaits_guess(capsys):
    """python -m studies.walker3d.continuation: each step's gait search starts from the last gait; each step prints
    its work per step and the x_guess / u_guess a config needs; a path no search can follow ends with its error."""
    import re

    from studies.walker3d.continuation import main, parse_path

    assert parse_path(["hip_kp=150,200", "hip_kd=20,25"]) == [
        {"hip_kp": 150.0, "hip_kd": 20.0},
        {"hip_kp": 200.0, "hip_kd": 25.0},
    ]
    for bad, says in (
        (["hip_kp=1,2", "hip_kd=3"], "as many values"),
        (["hip_kp"], "name=v1,v2"),
        (["hip_kp=a"], "numbers"),
    ):
        with pytest.raises(SystemExit, match=says):
            parse_path(bad)
    assert main(["--set", "hip_kp=150,200", "--set", "hip_kd=20,20"]) == 0
    out = capsys.readouterr().out
    assert out.count("positive work per step") == 2 and "hip_kp=200 hip_kd=20:" in out
    # the first step is the default gait (150 / 20: 75.4 J, docs/walker3d.md); its printed guess is that gait's
    assert "hip_kp=150 hip_kd=20: positive work per step 75.4 J" in out
    x = [float(v) for v in re.findall(r"robot.params.x_guess=\[([^\]]*)\]", out)[0].split(",")]
    assert x == pytest.approx([0.103245, 0.002841, -0.079243, 1.219386, -0.072918, 6.422408], abs=2e-6)
    with pytest.raises(SystemExit, match="not a walker3d robot parameter"):
        main(["--set", "hip_kq=1"])
    with pytest.raises(SystemExit, match="Did you mean 'walker3d/ball_toe'"):  # the overrides checked as the CLI does
        main(["--set", "hip_kp=150", "--", "+experiment=walker3d/ball_tow"])
    assert main(["--set", "hip_kp=150,5000", "--set", "hip_kd=20,20"]) == 1
    assert "hip_kp=5000 hip_kd=20: no gait" in capsys.readouterr().out


def test_the_energy_section_sets_our_pushoff_work_beside_the_studys():
    """The study's 182.8 J (0.15 m steps) and 188.8 J (0.20 m) per step at 2.9 % of the leg: the push-off job's
    energy section sets its own bout at that magnitude beside them, says when it fell, and how to add one."""
    from types import SimpleNamespace

    import pandas as pd
    from conftest import compose

    from pipeline.schema import validate
    from studies.walker3d.report import _study_work_note

    m = 0.029 * 1.09
    art = SimpleNamespace(
        table=pd.DataFrame(
            {"magnitude": [0.0, m], "work_total_J": [80.0, 91.4], "survived": [True, False], "steps": [100, 20]}
        )
    )
    normal = validate(compose(["robot=walker3d", "controller=pushoff", "design=lqr"]))
    note = _study_work_note(art, normal)
    assert "182.8 J" in note and "91.4 J" in note and "0.50x" in note and "fell (steps walked: 20)" in note
    wide = validate(compose(["robot=walker3d", "+experiment=walker3d/wide_steps", "controller=pushoff", "design=lqr"]))
    assert "188.8 J" in _study_work_note(art, wide)
    art.table = art.table.iloc[:1]
    assert "evaluation.energy_magnitudes=[0.0316]" in _study_work_note(art, normal)
    # the study gives that figure for push-off under ground height only
    assert _study_work_note(art, validate(compose(["robot=walker3d", "controller=foot_placement", "design=lqr"]))) == ""
    assert (
        _study_work_note(
            art,
            validate(compose(["robot=walker3d", "controller=pushoff", "design=lqr", "disturbance=lateral_impulse"])),
        )
        == ""
    )


def test_the_energy_section_sets_our_changes_beside_the_studys_energy_findings():
    """The study's Fig. 7 findings (negligible change below 1 % of the leg; with push-off between 2 and 4 %: speed
    1.25 -> 1.54 m/s, steps without heel rise 0 -> over 90 %, work +20 %, all ankle, +60 %): the energy section reads
    the same changes off our levels, at the largest level in that band, against the undisturbed one, leaving out a
    level whose bouts all fell; nothing for a family or setting the study gives none for."""
    from types import SimpleNamespace

    import pandas as pd
    from conftest import compose

    from pipeline.schema import validate
    from studies.walker3d.findings import study_energy_rows

    leg = 1.09
    # % of the leg; the 1.5 % level's bouts all fell (no work: NaN), so the levels' labels and positions part there
    pct = [0.0, 0.5, 1.0, 1.5, 2.5, 4.5]
    art = SimpleNamespace(
        table=pd.DataFrame(
            {
                "level": range(6),
                "magnitude": [p / 100 * leg for p in pct],
                "work_hip_J": [30.0, 30.3, 28.8, np.nan, 31.5, 33.0],
                "work_stance_ankle_J": [50.0, 50.0, 50.0, np.nan, 75.0, 90.0],
                "work_swing_ankle_J": [0.0] * 3 + [np.nan, 0.0, 0.0],
                "speed_mps": [1.25, 1.25, 1.26, np.nan, 1.40, 1.6],
                "no_heel_rise": [0.0, 0.0, 0.0, np.nan, 0.62, 1.0],
            }
        )
    )
    art.table["work_total_J"] = art.table[["work_hip_J", "work_stance_ankle_J", "work_swing_ankle_J"]].sum(
        axis=1, min_count=1
    )
    rows = {
        r["finding"]: r
        for r in study_energy_rows(art, validate(compose(["robot=walker3d", "controller=pushoff", "design=lqr"])))
    }
    assert rows["total work per step up to 1 % of the leg"]["ours"] == "-1.5% at 1.00 % (the largest change there)"
    assert rows["speed"]["ours"] == "1.250 -> 1.400 m/s at 2.50 % of the leg"
    assert rows["steps without heel rise"]["ours"] == "0% -> 62% at 2.50 % of the leg"
    assert rows["total work per step"]["ours"] == "+33.1% at 2.50 % of the leg (80.0 -> 106.5 J)"
    assert rows["ankle work per step"]["ours"].startswith("+50.0%") and rows["hip work per step"]["ours"].startswith(
        "+5.0%"
    )
    assert rows["ankle work per step"]["study"] == "about +60%" and rows["speed"]["study"].startswith(
        "1.25 -> about 1.54"
    )
    # another family: the small-disturbance finding only; the lateral impulse, the slow gait: nothing
    other = study_energy_rows(art, validate(compose(["robot=walker3d", "controller=foot_placement", "design=lqr"])))
    assert [r["finding"] for r in other] == ["total work per step up to 1 % of the leg"]
    for extra in (["disturbance=lateral_impulse"], ["robot.params.gait=slow"]):
        assert (
            study_energy_rows(art, validate(compose(["robot=walker3d", "controller=pushoff", "design=lqr", *extra])))
            == []
        )


def test_probes_are_deterministic_and_scaled():
    from pipeline.registry import DISTURBANCES

    down, stairs, push = DISTURBANCES["step_down"], DISTURBANCES["steps_down"], DISTURBANCES["single_impulse"]
    up = DISTURBANCES["step_up"]
    assert list(down.sequence(down.unit_pattern(0, 3, 4), 0.02)) == [-0.02, 0.0, 0.0, 0.0]
    assert list(up.sequence(up.unit_pattern(0, 3, 4), 0.02)) == [0.02, 0.0, 0.0, 0.0]
    assert list(stairs.sequence(stairs.unit_pattern(5, 0, 3), 0.01)) == [-0.01, -0.01, -0.01]
    assert list(push.sequence(push.unit_pattern(0, 0, 3), 4.0)) == [4.0, 0.0, 0.0]
    assert (down.channel, up.channel, stairs.channel, push.channel) == ("ground_height",) * 3 + ("lateral_impulse",)


def test_linear_analyses_and_bout_length_convergence(tmp_path):
    """The linear-model analyses (alignment, centre-of-mass controllability, linear range) and the
    convergence stage (tolerance per bout length and pattern) on a tiny budget."""
    from conftest import compose

    from pipeline.schema import validate
    from pipeline.orchestration import run_study
    from pipeline.store import ArtifactStore

    store = tmp_path / "store"
    study = validate(
        compose(
            [
                "robot=walker3d",
                "controller=foot_placement",
                "design=lqr",
                "evaluation.n_steps=10",
                "~evaluation.engine_settings.compiled",
                "evaluation.convergence_steps=[1,5]",
                "evaluation.convergence_patterns=2",
                f"store={store}",
            ]
        )
    )
    a = run_study(study, ArtifactStore(store)).artifacts
    la = a["linear_analysis"].summary
    assert set(la["alignment"]) == {
        f"{i}|{d}" for i in ("hip_abduction", "hip_flexion_target") for d in ("ground_height", "lateral_impulse")
    }
    assert all(0.0 <= v <= 1.0 + 1e-12 for v in la["alignment"].values())
    assert 1.0 <= la["controllability_condition"] < np.inf
    # the figures from the stored linear model, by name: B's and W's columns on the centre-of-mass rows (angles
    # weighted 13.5 against rates), and [B, AB, A^2 B] on those rows

    t = a["linearize"].table
    names = {m: list(dict.fromkeys(t[t["matrix"] == m]["col"])) for m in ("B", "W")}
    A, B, W = (a["linearize"].matrix(m) for m in ("A", "B", "W"))
    rows = [list(study.state_names).index(n) for n in ("ankle_roll", "ankle_pitch_rate", "ankle_roll_rate")]
    wt = np.array([13.5, 1.0, 1.0])[:, None]
    for key, value in la["alignment"].items():
        i, d = key.split("|")
        b, w = wt[:, 0] * B[rows, names["B"].index(i)], wt[:, 0] * W[rows, names["W"].index(d)]
        assert value == pytest.approx(abs(b @ w) / (np.linalg.norm(b) * np.linalg.norm(w)), rel=1e-9)
    C = wt * np.hstack([B, A @ B, A @ A @ B])[rows]
    assert la["controllability_condition"] == pytest.approx(np.linalg.cond(C), rel=1e-9)
    assert all(
        0.0 < v < 1.0 for v in la["linear_range"].values()
    )  # rad: beyond a hundredth of the scale, below a radian
    conv = a["convergence"].table
    assert sorted(set(zip(conv["n_steps"], conv["pattern"]))) == [(1, 0), (1, 1), (5, 0), (5, 1)]
    assert (conv["h"] > 0).all() and a["convergence"].summary["n_steps"] == [1, 5]


def test_the_studys_percent_of_leg_is_of_the_hip_to_sole_leg():
    """Spec section 1: "% leg length" is of 1.09 m (7.8 % = 0.085 m, 1.5 % = 0.016 m); our model's hip to sole is "
    "the same."""
    from studies.walker3d.published import LEG_M, percent_of_leg, published

    p = Walker3d().params
    assert LEG_M == pytest.approx(p.leg_length + p.sole_to_ankle)
    assert published("pushoff", "ground_height", "cmaes", "normal") == pytest.approx(0.085, abs=5e-4)
    assert published("foot_placement", "ground_height", "lqr", "normal") == pytest.approx(0.016, abs=5e-4)
    assert percent_of_leg(0.085) == pytest.approx(7.8, abs=0.01)
    assert published("pushoff", "lateral_impulse", "cmaes", "normal") == 6.3  # N s, as given


def test_an_undisturbed_loop_that_is_not_linearly_stable_leaves_the_designed_gait(controlled, walker):
    """undisturbed_departure: the LQR gain keeps the gait (period within 1e-4 s over the bout); the closed loop's step
    periods after a step down are the same in the compiled bout and stepped from Python (closed_loop_periods' two
    paths); foot placement's gain scaled up so that a multiplier passes 1 leaves the gait from integration error alone,
    as the evaluate stage reports."""
    from pipeline.evaluation import Policy, closed_loop_periods, departure_text, undisturbed_departure

    robot, sm = walker
    x, u, lin, gains = controlled
    cols, K = gains["foot_placement"]
    law = Policy(x, u[cols], K, [(-0.40, 0.25), (0.20, 1.30)], np.array(cols), u)
    kept = undisturbed_departure(sm, law, 60)
    assert not kept["left_gait"] and kept["steps"] == 60 and kept["max_period_change_s"] < 1e-5, kept
    assert departure_text(kept).startswith("keeps the designed gait")

    class Stepped:  # the step map without its compiled closed loop: closed_loop_periods steps it from Python
        def __init__(self, inner):
            self.inner, self.robot = inner, inner.robot

        def __getattr__(self, name):
            if name == "bout_records":
                raise AttributeError(name)
            return getattr(self.inner, name)

    W = np.zeros((5, sm.nw))
    W[0, robot.disturbance_names.index("ground_height")] = -0.001
    (p_bout, t_bout), (p_py, t_py) = closed_loop_periods(sm, law, W), closed_loop_periods(Stepped(sm), law, W)
    np.testing.assert_allclose(p_py, p_bout, atol=1e-9)
    assert t_py == pytest.approx(t_bout, abs=1e-9)

    # scaled up 15-fold, foot placement's gain has a multiplier of about 1.2; from x* only the engine's residual
    # (about 1e-11 here, the fixed point being this engine's) excites it, so it takes a longer bout to show
    c = 15.0
    eig = np.linalg.eigvals(lin.A - lin.B[:, cols] @ (c * K))
    assert np.max(np.abs(eig)) > 1.1
    left = undisturbed_departure(sm, Policy(x, u[cols], c * K, law.limits, law.input_index, u), 200)
    assert left["left_gait"], left
    assert departure_text(left).startswith(("leaves the designed gait", "falls undisturbed"))
