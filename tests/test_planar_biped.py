"""The planar biped's virtual constraints: the Bezier reset, the orbit, the leg swap."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import robot_from_conf
from plants import make_robot
from plants.engines import make_step_map
from plants.engines.drake import PlantModel
from plants.planar_biped.bezier import bernstein
from plants.planar_biped.robot import H0, I_ALPHA0, I_ALPHA1, I_U, N_OUT, PHASE

ROBOT, U_GAIT = robot_from_conf("planar_biped")
MODEL = PlantModel(ROBOT)
ROBOT_DESIGNED = make_robot("planar_biped", vars(replace(ROBOT.params, phase_start="designed")))


def _basis(M, s):
    """The Bernstein basis of degree M at s, from its definition (not the kernel's ``bernstein``, which the reset
    itself uses: outputs built from it would vanish whatever it computed)."""
    return np.array([math.comb(M, k) * s**k * (1.0 - s) ** (M - k) for k in range(M + 1)])


def _basis_rate(M, s):
    """d/ds of ``_basis``, differentiated term by term."""
    return np.array(
        [
            math.comb(M, k)
            * (
                (k * s ** (k - 1) * (1.0 - s) ** (M - k) if k else 0.0)
                - ((M - k) * s**k * (1.0 - s) ** (M - k - 1) if k < M else 0.0)
            )
            for k in range(M + 1)
        ]
    )


def outputs(x, p):
    """(y, ydot) of the virtual constraints at state x with parameters p (after step_start)."""
    q, v = x[:5], x[5:]
    par = ROBOT.params
    M = par.bezier_degree
    th_min, th_max = p[I_U + N_OUT * (M - 1) : I_U + N_OUT * (M - 1) + 2]
    dth = th_max - th_min
    s = (PHASE @ q - th_min) / dth
    b0, b1 = _basis(M, s), _basis_rate(M, s)
    alpha = np.column_stack(
        [
            p[I_ALPHA0 : I_ALPHA0 + N_OUT],
            p[I_ALPHA1 : I_ALPHA1 + N_OUT],
            np.asarray(p[I_U : I_U + N_OUT * (M - 1)]).reshape(N_OUT, M - 1),
        ]
    )
    return H0 @ q - alpha @ b0, H0 @ v - (alpha @ b1) * (PHASE @ v) / dth


def test_the_kernel_bernstein_basis_is_the_definitions():
    M = ROBOT.params.bezier_degree
    for s in (0.0, 0.3, 1.0, -0.1):
        b0, b1, b2 = np.empty(M + 1), np.empty(M + 1), np.empty(M + 1)
        bernstein(M, s, b0, b1, b2)
        e = 1e-5
        np.testing.assert_allclose(b0, _basis(M, s), atol=1e-14)
        np.testing.assert_allclose(b1, _basis_rate(M, s), atol=1e-12)
        np.testing.assert_allclose(b1, (_basis(M, s + e) - _basis(M, s - e)) / (2 * e), atol=1e-8)
        np.testing.assert_allclose(b2, (_basis_rate(M, s + e) - _basis_rate(M, s - e)) / (2 * e), atol=1e-6)


@pytest.fixture(scope="module")
def step_map():
    return make_step_map(ROBOT, "drake", accuracy=1e-10)


def test_bezier_reset_zeroes_outputs_and_rates_after_impact(step_map):
    x1, info = step_map.step(ROBOT.x_guess(), U_GAIT, [0.0])
    assert info.ok
    for x in (ROBOT.x_guess(), x1, x1 + 0.01 * np.random.default_rng(0).standard_normal(10)):
        p = ROBOT.kernel_params(U_GAIT, np.zeros(1))
        ROBOT.step_start(x[:5], x[5:], p)
        y, ydot = outputs(x, p)
        np.testing.assert_allclose(y, 0.0, atol=1e-12)
        np.testing.assert_allclose(ydot, 0.0, atol=1e-10)


@pytest.mark.parametrize("robot", [ROBOT, ROBOT_DESIGNED], ids=["phase_start=impact", "phase_start=designed"])
def test_a_step_that_starts_behind_theta_min_starts_on_the_constraints(robot):
    """After a late strike the step starts behind theta_min (tau < 0 on the designed phase): the reset fits the
    outputs there, and the law follows the re-fitted polynomial (not h_d(0) held still), so the PD law commands
    no torque at the step's start."""
    x = robot.x_guess().copy()
    x[0] -= 0.06  # stance leg further back: tau < 0
    p = robot.kernel_params(U_GAIT, np.zeros(1))
    robot.step_start(x[:5], x[5:], p)
    assert robot.tau(x[:5], U_GAIT) < -0.02
    y, ydot = outputs(x, p)
    np.testing.assert_allclose(y, 0.0, atol=1e-12)
    np.testing.assert_allclose(ydot, 0.0, atol=1e-10)
    tau = np.empty(4)
    robot.control(0.0, x[:5], x[5:], p, MODEL.dynamics(x[:5], x[5:]), tau)
    assert robot.params.law == "pd"
    np.testing.assert_allclose(tau, 0.0, atol=1e-8)


def test_phase_start_impact_starts_every_step_at_tau_0():
    """With phase_start = impact, step_start moves theta_min to the post-impact theta: a step that begins behind
    the designed theta_min starts at tau = 0 on the constraints, both engines take the same step, and it is not
    the designed-phase step (the option changes the law off the orbit)."""
    robot = ROBOT
    assert robot.params.phase_start == "impact"  # the default (conf/robot/planar_biped.yaml)
    x = ROBOT.x_guess().copy()
    x[0] -= 0.06  # stance leg further back than theta_min
    p = robot.kernel_params(U_GAIT, np.zeros(1))
    robot.step_start(x[:5], x[5:], p)
    M = robot.params.bezier_degree
    assert p[I_U + N_OUT * (M - 1)] == pytest.approx(PHASE @ x[:5], abs=1e-15)
    assert robot.step_tau(x[None, :5], U_GAIT)[0] == 0.0 and robot.tau(x[:5], U_GAIT) < -0.02
    y, ydot = outputs(x, p)
    np.testing.assert_allclose(y, 0.0, atol=1e-12)
    np.testing.assert_allclose(ydot, 0.0, atol=1e-10)
    x_drake, info_d = make_step_map(robot, "drake", accuracy=1e-10).step(x, U_GAIT, [0.0])
    x_comp, info_c = make_step_map(robot, "compiled", tolerance=1e-11).step(x, U_GAIT, [0.0])
    assert info_d.ok and info_c.ok
    np.testing.assert_allclose(x_comp, x_drake, atol=1e-6)
    x_designed, _ = make_step_map(ROBOT_DESIGNED, "compiled", tolerance=1e-11).step(x, U_GAIT, [0.0])
    assert np.max(np.abs(x_designed - x_comp)) > 1e-3


def test_the_phase_range_is_an_input_of_the_gait():
    """theta_min, theta_max come from u: the end of a step on the virtual constraints lies at theta_max of u with
    the outputs at the last Bezier column, and the reset of a gait over another range zeroes its outputs there."""
    u = U_GAIT.copy()
    u[-2:] = (-0.22, 0.25)
    beta = u[:-2].reshape(N_OUT, -1)
    x = ROBOT.pre_impact_state(u, 1.1)
    assert PHASE @ x[:5] == pytest.approx(0.25, abs=1e-12) and PHASE @ x[5:] == pytest.approx(1.1, abs=1e-12)
    np.testing.assert_allclose(H0 @ x[:5], beta[:, -1], atol=1e-12)
    M = ROBOT.params.bezier_degree
    np.testing.assert_allclose(H0 @ x[5:], M * (beta[:, -1] - beta[:, -2]) * 1.1 / 0.47, atol=1e-12)
    assert ROBOT.tau(x[:5], u) == pytest.approx(1.0) and ROBOT.tau(x[:5], U_GAIT) == pytest.approx(
        0.25 / 0.28 / 2 + 0.5
    )
    x0 = ROBOT.x_guess()
    p = ROBOT.kernel_params(u, np.zeros(1))
    ROBOT.step_start(x0[:5], x0[5:], p)
    y, ydot = outputs(x0, p)
    np.testing.assert_allclose(y, 0.0, atol=1e-12)
    np.testing.assert_allclose(ydot, 0.0, atol=1e-10)
    with pytest.raises(ValueError, match="expected 18 numbers"):
        ROBOT.tau(x[:5], u[:-2])


def test_the_designed_gait_is_a_stable_periodic_orbit(step_map):
    """Found and linearized on the compiled engine; one step of the Drake reference from it comes back to it (the
    search and the Jacobian on the reference cost tens of its steps, seconds each: test_parity compares
    the two engines' fixed points and Jacobians)."""
    from pipeline.limit_cycle import fixed_point, jacobian

    compiled = make_step_map(ROBOT, "compiled", tolerance=1e-12)
    fp = fixed_point(compiled, ROBOT.x_guess(), U_GAIT, np.zeros(1), tolerance=1e-9, max_iterations=10, fd_step=1e-6)
    assert fp.residual < 1e-9
    assert 0.7 < fp.info.speed < 1.0 and 0.4 < fp.info.step_length < 0.5
    A = jacobian(lambda z: compiled.step(z, U_GAIT, np.zeros(1))[0], fp.x, 1e-6)
    assert np.max(np.abs(np.linalg.eigvals(A))) < 1.0
    x1, info = step_map.step(fp.x, U_GAIT, np.zeros(1))
    assert info.ok and np.max(np.abs(x1 - fp.x)) < 1e-8
    # knees bent (the torque's limit is the law's clip: checked on the traced step below)
    assert -fp.x[1] > 0.384 and fp.x[4] > 0.384


def test_leg_swap_mirrors_the_robot():
    """After the swap the new stance foot is where the old swing foot was, the torso is unchanged."""
    q = ROBOT.x_guess()[:5]
    S = ROBOT.leg_swap()[:5, :5]
    q2 = S @ q
    foot, hip = MODEL.points(q)
    foot2, hip2 = MODEL.points(q2)
    # Hip relative to the (new) stance foot: old hip - old swing foot.
    np.testing.assert_allclose(hip2, hip - foot, atol=1e-12)
    np.testing.assert_allclose(foot2, -foot, atol=1e-12)  # the old stance foot, seen from the new one
    assert np.isclose(np.sum(q[:3]), np.sum(q2[:3]))  # torso absolute angle
    np.testing.assert_allclose(S @ S, np.eye(5), atol=1e-15)


def test_trace_follows_the_step_and_its_ground_reaction_obeys_newton():
    """The compiled trace ends where the step does, and its ground reaction is m (a_com + g)."""

    sm = make_step_map(ROBOT, "compiled", tolerance=1e-11)
    x0 = ROBOT.x_guess()
    x1, info = sm.step(x0, U_GAIT, [0.0])
    dt = 0.002
    tr = sm.trace(x0, U_GAIT, [0.0], dt=dt)
    assert tr.info.ok and np.allclose(tr.x_next, x1, atol=1e-12, rtol=0)
    assert tr.t[0] == 0.0 and np.isclose(tr.t[-1], info.period, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.diff(tr.t[:-1]), dt, rtol=1e-9)
    np.testing.assert_allclose(tr.work[-1], list(info.positive_work.values()), rtol=1e-12)
    # the swing foot ends on the ground, info's step length ahead
    assert abs(tr.points[-1, 0, 2]) < 1e-9 and np.isclose(tr.points[-1, 0, 0], info.step_length)
    # Newton on the whole robot: the ground reaction is m (a_com + g), a_com by central differences
    plant = ROBOT.build_single_support_plant()
    ctx = plant.CreateDefaultContext()
    com = []
    for x in tr.x[:-1]:
        plant.SetPositions(ctx, x[:5])
        com.append(plant.CalcCenterOfMassPositionInWorld(ctx)[[0, 2]])
    com = np.array(com)
    acc = (com[2:] - 2 * com[1:-1] + com[:-2]) / dt**2
    mass = plant.CalcTotalMass(ctx)
    expected = mass * (acc + [0.0, ROBOT.params.gravity])
    np.testing.assert_allclose(tr.grf[1:-2], expected, rtol=0, atol=2e-3 * mass * ROBOT.params.gravity)
    # the torques are the law's: within the joint limit, and nonzero
    assert np.all(np.abs(tr.torque) <= ROBOT.params.motor_torque_limit * ROBOT.params.gear_ratio + 1e-9)
    assert np.abs(tr.torque).max() > 1.0
