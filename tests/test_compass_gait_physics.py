"""Physics invariants of the compass gait as built in ``plants/`` and stepped by the Drake engine.

These tests check physics (conservation laws, impulse balance, guard geometry, outcome
classification), not recorded trajectories:

* energy is conserved within an unactuated swing (integrated independently with SciPy),
  and across one engine step the only energy changes are the impact loss and the
  potential energy gained by re-rooting the plant at the lower (new stance) foot;
* across the strike, angular momentum about the striking foot is conserved, the striking
  foot ends at rest, the ground impulse pushes up and the trailing foot lifts off;
* the strike guard is positive after a reset, crosses zero at the strike, has the same
  zero set as Drake's ``CompassGait::FootCollision``, and moves with the ground height;
* falls, stalls and solver failures are reported as distinct outcomes.

Coordinates: x = [stance, hip, stance_rate, hip_rate] (hip = swing - stance), taken just
after the strike and the leg swap. Units: rad, rad/s, m, s, J.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plants import Outcome, check_step_map, make_robot
from plants.engines import make_step_map
from plants.engines.drake import PlantModel

ROBOT = make_robot("compass_gait")
MODEL = PlantModel(ROBOT)
PAR = ROBOT.params
SLOPE = PAR.slope
M_TOTAL = PAR.mass_hip + 2 * PAR.mass_leg  # kg
ZERO_U = np.zeros(1)
ZERO_W = np.zeros(1)
# Close to the passive fixed point (found by Newton in test_golden_compass_gait.py).
X_FP = np.array([-0.21877462, 0.54254924, 1.09286681, -0.71673222])
STRIKE = [g.kind for g in ROBOT.guards_spec].index("strike")


# ---- helpers -----------------------------------------------------------------------------
def rhs(t, x, tau=ZERO_U):
    q, v = x[:2], x[2:]
    return np.concatenate([MODEL.qdot(q, v), MODEL.acceleration(q, v, tau)])


def total_energy(x):
    ke, pe = MODEL.energy(x[:2], x[2:])
    return ke + pe


def guards(x, w=0.0, u=0.0):
    q, v = np.asarray(x[:2], float), np.asarray(x[2:], float)
    p = ROBOT.kernel_params(np.array([u]), np.array([w]))
    return ROBOT.guard_values(q, v, MODEL.points(q), p)


def strike_guard(x, w=0.0):
    return guards(x, w)[STRIKE]


def drake_foot_collision(stance, swing, slope=SLOPE):
    """Drake's ``CompassGait::FootCollision`` (examples/compass_gait/compass_gait.cc)."""
    return max(2.0 * slope - stance - swing, swing - stance)


def integrate_to_strike(x0, w=0.0, t_max=2.0):
    """Single-support flight with u = 0 until the strike guard goes positive -> zero."""
    event = lambda t, x: strike_guard(x, w)
    event.terminal, event.direction = True, -1
    sol = solve_ivp(rhs, (0.0, t_max), x0, method="DOP853", rtol=1e-12, atol=1e-12, events=event, dense_output=True)
    assert sol.status == 1 and len(sol.t_events[0]) == 1, "no strike within t_max"
    return sol, float(sol.t_events[0][0]), sol.y_events[0][0]


def impact_plant_at(q):
    ip, ic = MODEL.impact_plant, MODEL.impact_context
    ip.SetPositions(ic, MODEL.E @ q)
    return ip, ic


def swing_foot_jacobian(ip, ic):
    from pydrake.multibody.tree import JacobianWrtVariable

    frame = ip.GetBodyByName("swing_leg").body_frame()
    J = ip.CalcJacobianTranslationalVelocity(
        ic, JacobianWrtVariable.kV, frame, np.zeros(3), ip.world_frame(), ip.world_frame()
    )
    return J[[0, 2]]  # planar: x and z


def swing_foot_world(ip, ic):
    frame = ip.GetBodyByName("swing_leg").body_frame()
    return ip.CalcPointsPositions(ic, frame, np.zeros(3), ip.world_frame())[:, 0]


@pytest.fixture(scope="module")
def step_map():
    return make_step_map(ROBOT, "drake", accuracy=1e-10)


@pytest.fixture(scope="module")
def flight():
    """(solution, strike time, pre-impact state) from X_FP, integrated independently."""
    return integrate_to_strike(X_FP)


# ---- energy --------------------------------------------------------------------------------
def test_energy_conserved_in_unactuated_swing():
    x0 = ROBOT.x_guess()
    t = np.linspace(0.0, 0.3, 31)
    sol = solve_ivp(rhs, (0.0, 0.3), x0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t)
    assert sol.success
    e = np.array([total_energy(x) for x in sol.y.T])
    ke = np.array([MODEL.energy(x[:2], x[2:])[0] for x in sol.y.T])
    assert np.ptp(ke) > 1.0, "the swing should exchange kinetic and potential energy (a real test)"
    assert np.max(np.abs(e - e[0])) <= 1e-9 * abs(e[0])


def test_energy_before_strike_equals_initial_energy(flight):
    sol, t_strike, x_minus = flight
    assert 0.5 < t_strike < 1.0
    assert abs(total_energy(x_minus) - total_energy(X_FP)) <= 1e-9 * abs(total_energy(X_FP))


def test_impact_loses_kinetic_energy_and_matches_engine(flight, step_map):
    _, t_strike, x_minus = flight
    q, v = x_minus[:2], x_minus[2:]
    v_plus, ke_before, ke_after = MODEL.impact(q, v)
    # The impact plant with the stance foot at rest has the single-support kinetic energy.
    assert ke_before == pytest.approx(MODEL.energy(q, v)[0], rel=1e-12)
    # KE after, recomputed in the single-support plant at the swapped state (the swap relabels legs).
    x_next = MODEL.S @ np.concatenate([q, v_plus])
    assert MODEL.energy(x_next[:2], x_next[2:])[0] == pytest.approx(ke_after, rel=1e-10)
    loss = ke_before - ke_after
    assert loss > 0.1 * ke_before  # a perfectly inelastic strike: a real loss, not round-off

    x1, info = step_map.step(X_FP, ZERO_U, ZERO_W)
    assert info.ok
    assert info.period == pytest.approx(t_strike, abs=1e-9)
    assert info.impact_loss == pytest.approx(loss, rel=1e-8)
    np.testing.assert_allclose(x1, x_next, atol=1e-8)


@pytest.mark.parametrize("w", [0.0, -0.02])
def test_step_energy_balance(step_map, w):
    """E(x_next) - E(x) = -impact loss + M g (tan(slope) L - w).

    The plant is rooted at the stance foot and its potential energy is world-frame: after
    the swap it is re-rooted at the landing foot, which sits tan(slope) * L - w below the
    old stance foot (ramp drop over the step length L, plus the ground-height disturbance).
    """
    x1, info = step_map.step(X_FP, ZERO_U, np.array([w]))
    assert info.ok and info.impact_loss > 0
    drop = np.tan(SLOPE) * info.step_length - w
    expected = -info.impact_loss + M_TOTAL * PAR.gravity * drop
    assert total_energy(x1) - total_energy(X_FP) == pytest.approx(expected, abs=1e-8)
    assert info.positive_work == {"hip": 0.0}  # passive: no actuator work


# ---- impact -------------------------------------------------------------------------------
def test_impact_embedding_matches_single_support_geometry(flight):
    """The impact plant at E q puts the swing foot where the single-support plant does."""
    _, _, x_minus = flight
    ip, ic = impact_plant_at(x_minus[:2])
    np.testing.assert_allclose(swing_foot_world(ip, ic), MODEL.points(x_minus[:2])[0], atol=1e-14)
    assert [ip.GetJointByName(n).velocity_start() for n in ("x", "z", "stance", "hip")] == [0, 1, 2, 3]


def test_impact_conserves_angular_momentum_about_striking_foot(flight):
    _, _, x_minus = flight
    q, v = x_minus[:2], x_minus[2:]
    v_plus, _, _ = MODEL.impact(q, v)
    ip, ic = impact_plant_at(q)
    foot = swing_foot_world(ip, ic)
    J = swing_foot_jacobian(ip, ic)

    ip.SetVelocities(ic, MODEL.E @ v)  # before: the stance foot (base) at rest
    h_before = ip.CalcSpatialMomentumInWorldAboutPoint(ic, foot)
    assert np.linalg.norm(J @ (MODEL.E @ v)) > 0.5, "the swing foot should be moving at the strike"

    # After: the engine returns joint rates; the base (old stance foot) velocity is what
    # puts the striking foot at rest.
    vi = MODEL.E @ v_plus
    vi[:2] = -np.linalg.solve(J[:, :2], J @ vi)
    ip.SetVelocities(ic, vi)
    h_after = ip.CalcSpatialMomentumInWorldAboutPoint(ic, foot)
    assert abs(h_before.rotational()[1]) > 1.0
    np.testing.assert_allclose(h_after.rotational(), h_before.rotational(), atol=1e-10)

    # The same momentum, computed independently in the single-support plant re-rooted at
    # the new stance foot (angular momentum about a point is translation-invariant).
    x_next = MODEL.S @ np.concatenate([q, v_plus])
    MODEL.plant.SetPositions(MODEL.context, x_next[:2])
    MODEL.plant.SetVelocities(MODEL.context, x_next[2:])
    h_new = MODEL.plant.CalcSpatialMomentumInWorldAboutPoint(MODEL.context, np.zeros(3))
    np.testing.assert_allclose(h_new.rotational(), h_before.rotational(), atol=1e-10)

    # The ground impulse (change of linear momentum) pushes up: no pulling on the ground.
    impulse = h_after.translational() - h_before.translational()
    assert impulse[2] > 0
    # And the trailing foot (the old stance foot, the impact plant's base) lifts off the ramp.
    normal = np.array([np.sin(SLOPE), 0.0, np.cos(SLOPE)])
    assert np.array([vi[0], 0.0, vi[1]]) @ normal > 0


def test_striking_foot_at_rest_after_impact(flight):
    """Solve the impulse balance in projection form and compare with the engine's KKT solve."""
    _, _, x_minus = flight
    q, v = x_minus[:2], x_minus[2:]
    ip, ic = impact_plant_at(q)
    vi_minus = MODEL.E @ v
    ip.SetVelocities(ic, vi_minus)
    M = ip.CalcMassMatrix(ic)
    J = swing_foot_jacobian(ip, ic)
    Minv_Jt = np.linalg.solve(M, J.T)
    vi_plus = vi_minus - Minv_Jt @ np.linalg.solve(J @ Minv_Jt, J @ vi_minus)
    assert np.max(np.abs(J @ vi_plus)) < 1e-12  # striking foot at rest
    v_plus, _, _ = MODEL.impact(q, v)
    np.testing.assert_allclose(v_plus, MODEL.E.T @ vi_plus, atol=1e-12)
    # The old stance foot leaves with the base velocity the impact produced.
    assert np.linalg.norm(vi_plus[:2]) > 0.05


# ---- guards --------------------------------------------------------------------------------
def test_strike_guard_positive_after_reset(step_map):
    x1, info = step_map.step(X_FP, ZERO_U, ZERO_W)
    assert info.ok
    assert strike_guard(x1) > 0.1
    assert MODEL.points(x1[:2])[0, 0] < 0, "the new swing foot starts behind the stance foot"
    # Both feet on the ramp right after the strike: stance + swing = 2 slope, swing = stance + hip.
    assert 2 * x1[0] + x1[1] == pytest.approx(2 * SLOPE, abs=1e-9)


def test_strike_guard_crosses_zero_at_strike(flight, step_map):
    sol, t_strike, x_minus = flight
    t = np.linspace(1e-3, t_strike - 1e-4, 400)
    g = np.array([strike_guard(sol.sol(s)) for s in t])
    assert np.all(g > 0), "the strike guard must stay positive until the strike"
    assert strike_guard(sol.sol(t_strike - 1e-4)) > 0
    assert abs(strike_guard(x_minus)) < 1e-10
    # It crosses: continue past the strike without the event.
    after = solve_ivp(rhs, (t_strike, t_strike + 1e-3), x_minus, method="DOP853", rtol=1e-12, atol=1e-12)
    assert strike_guard(after.y[:, -1]) < 0
    # The foot is ahead of the stance foot and on the ramp (z = -tan(slope) x) at the strike.
    foot = MODEL.points(x_minus[:2])[0]
    assert foot[0] > 0.3
    assert foot[2] == pytest.approx(-np.tan(SLOPE) * foot[0], abs=1e-10)
    # Drake's engine strikes at the same instant.
    _, info = step_map.step(X_FP, ZERO_U, ZERO_W)
    assert info.period == pytest.approx(t_strike, abs=1e-9)
    assert info.step_length == pytest.approx(foot[0], abs=1e-8)


def test_strike_guard_zero_set_matches_drake_foot_collision():
    """Same sign everywhere, same zero set (stance + swing = 2 slope with the foot ahead)."""
    grid = np.linspace(-0.6, 0.6, 61)
    checked = 0
    for stance in grid:
        for swing in grid:
            ours = strike_guard(np.array([stance, swing - stance, 0.0, 0.0]))
            theirs = drake_foot_collision(stance, swing)
            # Foot behind (swing > stance): both positive. Foot ahead: compare where a landing
            # can happen (interleg angle > 0.2 rad; 0.54 at the gait's strike), away from the
            # legs-together diagonal where ours is 0 (the feet coincide) and Drake's is >= 0.
            if abs(theirs) > 1e-9 and (swing - stance > 1e-9 or stance - swing > 0.2):
                assert np.sign(ours) == np.sign(theirs), (stance, swing, ours, theirs)
                checked += 1
    assert checked > 3000
    # On Drake's zero set with the foot ahead (swing < stance) our guard is zero too.
    for stance in np.linspace(0.2, 0.5, 12):  # interleg angle 2 (stance - slope) > 0.29 rad
        swing = 2 * SLOPE - stance
        assert abs(strike_guard(np.array([stance, swing - stance, 0.0, 0.0]))) < 1e-14
        for d in (1e-6, -1e-6):  # and changes sign across it like Drake's
            ours = strike_guard(np.array([stance + d, swing - stance, 0.0, 0.0]))
            assert np.sign(ours) == np.sign(drake_foot_collision(stance + d, swing))


def test_ground_height_moves_the_strike(step_map):
    _, nominal = step_map.step(X_FP, ZERO_U, ZERO_W)
    _, higher = step_map.step(X_FP, ZERO_U, np.array([0.01]))
    _, lower = step_map.step(X_FP, ZERO_U, np.array([-0.05]))
    _, slightly_lower = step_map.step(X_FP, ZERO_U, np.array([-0.005]))
    assert nominal.ok and higher.ok and lower.ok and slightly_lower.ok
    assert higher.period < nominal.period  # raised landing patch: earlier strike
    assert nominal.period < slightly_lower.period < lower.period  # lowered: later strike
    assert lower.period > nominal.period + 0.02


def test_raised_patch_beyond_the_foot_clearance_is_a_trip(step_map):
    """A patch higher than the swing foot where the landing patch begins: the foot hits it."""
    x_end, info = step_map.step(X_FP, ZERO_U, np.array([0.05]))
    assert info.outcome is Outcome.FALL and info.reason == "tripped"
    assert x_end[0] + x_end[1] < 0  # the swing foot is ahead of the stance foot
    foot_x = MODEL.points(x_end[:2])[0, 0]
    assert foot_x == pytest.approx(PAR.min_strike_distance, abs=1e-6)


def test_small_raised_ground_outcome_does_not_depend_on_accuracy():
    w = np.array([0.002])
    coarse = make_step_map(ROBOT, "drake", accuracy=1e-8).step(X_FP, ZERO_U, w)[1]
    fine = make_step_map(ROBOT, "drake", accuracy=1e-12).step(X_FP, ZERO_U, w)[1]
    assert coarse.outcome is fine.outcome
    assert coarse.period == pytest.approx(fine.period, abs=1e-6)


def test_hip_guard_point_is_the_hip():
    q = np.array([0.3, 0.2])
    np.testing.assert_allclose(
        MODEL.points(q)[1], PAR.length_leg * np.array([np.sin(0.3), 0.0, np.cos(0.3)]), atol=1e-14
    )


def test_every_guard_armed_after_reset(step_map):
    x1, info = step_map.step(X_FP, ZERO_U, ZERO_W)
    assert info.ok
    g = guards(x1)
    assert np.all(g > 0), (
        f"every guard must be armed right after a reset: {dict(zip([s.name for s in ROBOT.guards_spec], g))}"
    )


# ---- outcomes ------------------------------------------------------------------------------
def test_falling_forward_flat_is_hip_too_low(step_map):
    """Stance leg tipping forward with the swing foot far behind: the hip drops below 0.5 m."""
    x_end, info = step_map.step(np.array([0.9, 0.5, 0.5, 0.0]), ZERO_U, ZERO_W)
    assert info.outcome is Outcome.FALL and info.reason == "hip_too_low", info
    assert PAR.length_leg * np.cos(x_end[0]) == pytest.approx(PAR.min_hip_height, abs=1e-6)


def test_slow_stance_leg_falls_backward(step_map):
    x = ROBOT.x_guess().copy()
    x[2] = 0.3  # too slow to vault over the stance foot
    x_end, info = step_map.step(x, ZERO_U, ZERO_W)
    assert info.outcome is Outcome.FALL and info.fell and not info.ok
    assert info.reason == "fell_backward"
    assert 0 < info.time < 1.0
    assert abs(x_end[2]) < 1e-8  # it ended where the stance rate reached zero
    assert x_end[0] < 0  # the hip never got over the stance foot


def test_no_strike_within_max_step_time_is_a_stall():
    robot = make_robot("compass_gait", {"max_step_time": 0.05})
    x_end, info = make_step_map(robot, "drake", accuracy=1e-10).step(X_FP, ZERO_U, ZERO_W)
    assert info.outcome is Outcome.FALL and info.reason == "stall"
    assert info.time == pytest.approx(0.05)


def test_solver_failure_is_not_a_fall():
    sm = make_step_map(ROBOT, "drake", accuracy=1e-10, max_integrator_steps=3)
    _, info = sm.step(X_FP, ZERO_U, ZERO_W)
    assert info.outcome is Outcome.SOLVER_FAILURE
    assert not info.fell and not info.ok
    assert info.reason


def test_check_step_map():
    info = check_step_map(make_step_map(ROBOT, "drake", accuracy=1e-10))
    assert info.ok and 0.7 < info.period < 0.8


def test_step_does_not_depend_on_previous_calls():
    sm = make_step_map(ROBOT, "drake", accuracy=1e-10)
    a, info_a = sm.step(X_FP, ZERO_U, ZERO_W)  # the first call on a fresh map
    for x, w in [(X_FP, 0.0), (ROBOT.x_guess(), -0.03), (X_FP, -0.05)]:
        sm.step(x, ZERO_U, np.array([w]))
        b, info_b = sm.step(X_FP, ZERO_U, ZERO_W)
        assert np.array_equal(a, b) and info_a.period == info_b.period, np.max(np.abs(a - b))


def test_step_contract_fields(step_map):
    """The contract's fields on a normal step."""
    x1, info = step_map.step(ROBOT.x_guess(), step_map.zero_input(), step_map.zero_disturbance())
    x2, info2 = step_map.step(ROBOT.x_guess(), step_map.zero_input(), step_map.zero_disturbance())
    assert step_map.nx == 4 and step_map.nu == 1 and step_map.nw == 1
    assert x1.shape == (4,) and np.all(np.isfinite(x1)) and info.ok and info.reason == ""
    np.testing.assert_allclose(x1, x2, rtol=0, atol=1e-9)
    assert info.period == pytest.approx(info2.period, abs=1e-9)
    assert 0.7 < info.period < 0.8 and info.time == info.period
    assert info.step_length == pytest.approx(info.speed * info.period, rel=1e-12)
    assert 0.4 < info.step_length < 0.7 and info.step_width == 0.0
    assert set(info.positive_work) == set(ROBOT.joint_names)
