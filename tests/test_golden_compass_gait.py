"""Golden test: our compass gait (MultibodyPlant + Drake engine) against Drake's own model, run live.

Drake ships a closed-form compass gait, ``pydrake.examples.CompassGait`` (equations of
motion, the ``FootCollision`` witness and the ``CollisionDynamics`` reset, after Goswami
1996). Here it is stepped under Drake's ``Simulator`` with its own witness and reset, and
compared with ``plants.make_robot("compass_gait")`` on the ``drake`` engine: the
continuous dynamics, single steps, the passive fixed point (found independently on each
map by Newton), its period and its Floquet multipliers.

Drake's state is [stance, swing, stancedot, swingdot] with absolute angles; ours is
[stance, hip, stance_rate, hip_rate] with swing = stance + hip. Units: rad, rad/s, s, m, J.
"""

from __future__ import annotations

import numpy as np
import pytest

from plants import make_robot
from plants.engines import make_step_map
from plants.engines.drake import PlantModel
from plants.compass_gait.reference import C, DrakeCompassGaitMap, to_drake

ROBOT = make_robot("compass_gait")
PAR = ROBOT.params
ACCURACY = 1e-12
FD_STEP = 1e-6  # central differences for the Jacobians


def central_jacobian(f, x, h=FD_STEP):
    J = np.zeros((len(x), len(x)))
    for j in range(len(x)):
        e = np.zeros(len(x))
        e[j] = h
        J[:, j] = (f(x + e) - f(x - e)) / (2 * h)
    return J


@pytest.fixture(scope="module")
def ours():
    return make_step_map(ROBOT, "drake", accuracy=ACCURACY)


@pytest.fixture(scope="module")
def drake_map():
    return DrakeCompassGaitMap()


def _our_next(sm, x, u=0.0):
    x1, info = sm.step(x, np.array([u]), np.zeros(1))
    assert info.ok, (info.outcome, info.reason)
    return x1, info


@pytest.fixture(scope="module")
def our_fixed_point(ours):
    """Newton on our map from the robot's guess, central-difference Jacobian each iteration."""
    x = ROBOT.x_guess()
    history = []
    for _ in range(8):
        x1, info = _our_next(ours, x)
        residual = x1 - x
        history.append(np.max(np.abs(residual)))
        if history[-1] < 1e-11:
            break
        J = central_jacobian(lambda y: _our_next(ours, y)[0], x)
        x = x - np.linalg.solve(J - np.eye(4), residual)
    else:
        pytest.fail(f"Newton on our map did not converge: residuals {history}")
    J = central_jacobian(lambda y: _our_next(ours, y)[0], x)
    return {"x": x, "info": info, "residual": history[-1], "history": history, "J": J}


@pytest.fixture(scope="module")
def drake_fixed_point(drake_map):
    """Newton on Drake's map from the robot's guess, with Drake's own Jacobian: independent of
    our engine. The last iterations reuse the Jacobian (chord-Newton)."""
    P = lambda d: drake_map.step(d)[0]
    d = to_drake(ROBOT.x_guess())
    history = []
    for k in range(10):
        d1, period, toe = drake_map.step(d)
        residual = d1 - d
        history.append(np.max(np.abs(residual)))
        if history[-1] < 1e-13:
            break
        if k < 3:
            J = central_jacobian(P, d)
        d = d - np.linalg.solve(J - np.eye(4), residual)
    else:
        pytest.fail(f"Newton on Drake's map did not converge: residuals {history}")
    return {
        "d": d,
        "period": period,
        "toe": toe,
        "residual": history[-1],
        "history": history,
        "J": central_jacobian(P, d),
    }


# ---- the model itself ---------------------------------------------------------------------
def test_parameters_are_drakes_defaults(drake_map):
    mh, m, l, b, g, slope = drake_map.params
    assert (PAR.mass_hip, PAR.mass_leg, PAR.length_leg, PAR.center_of_mass_leg, PAR.gravity, PAR.slope) == (
        mh,
        m,
        l,
        b,
        g,
        slope,
    )


def test_dynamics_and_energy_match_drake_closed_form():
    """Our MultibodyPlant vs Drake's closed-form M, C, G, B at random states and torques."""
    from pydrake.examples import CompassGait

    model = PlantModel(ROBOT)
    cg = CompassGait()
    ctx = cg.CreateDefaultContext()
    rng = np.random.default_rng(20240611)
    for _ in range(50):
        x = rng.uniform([-0.6, -1.2, -3.0, -4.0], [0.6, 1.2, 3.0, 4.0])
        tau = rng.uniform(-5.0, 5.0)
        ctx.get_mutable_continuous_state_vector().SetFromVector(to_drake(x))
        cg.get_input_port(0).FixValue(ctx, [tau])
        xdot_drake = cg.EvalTimeDerivatives(ctx).CopyToVector()
        vdot = model.acceleration(x[:2], x[2:], np.array([tau]))
        xdot_ours = np.concatenate([model.qdot(x[:2], x[2:]), vdot])
        np.testing.assert_allclose(C @ xdot_ours, xdot_drake, rtol=0, atol=1e-11)
        ke, pe = model.energy(x[:2], x[2:])
        assert ke == pytest.approx(cg.EvalKineticEnergy(ctx), abs=1e-11)
        assert pe == pytest.approx(cg.EvalPotentialEnergy(ctx), abs=1e-11)  # both: stance foot at 0


@pytest.mark.parametrize(
    "x0, u",
    [
        (ROBOT.x_guess(), 0.0),
        (ROBOT.x_guess() + np.array([0.02, -0.03, 0.1, -0.05]), 0.0),
        (ROBOT.x_guess(), 0.5),  # hip torque: same sign convention as Drake's input
    ],
)
def test_one_step_matches_drake(ours, drake_map, x0, u):
    x1, info = _our_next(ours, x0, u)
    d1, period, toe = drake_map.step(to_drake(x0), u)
    np.testing.assert_allclose(to_drake(x1), d1, rtol=0, atol=1e-9)
    assert info.period == pytest.approx(period, abs=1e-9)
    # Drake's toe moves along the ramp; our step length is horizontal.
    assert info.step_length == pytest.approx(toe * np.cos(PAR.slope), abs=1e-9)


# ---- the passive limit cycle --------------------------------------------------------------
def test_fixed_points_agree(our_fixed_point, drake_fixed_point):
    ours_d = to_drake(our_fixed_point["x"])
    drake_d = drake_fixed_point["d"]
    assert our_fixed_point["residual"] < 1e-11
    assert drake_fixed_point["residual"] < 1e-11
    assert np.max(np.abs(ours_d - drake_d)) < 1e-8
    assert our_fixed_point["info"].period == pytest.approx(drake_fixed_point["period"], abs=1e-8)
    assert abs(drake_fixed_point["period"] - 0.7345) < 5e-4
    # A genuine fixed point on the section: both feet on the ramp after the swap.
    assert drake_d[0] + drake_d[1] == pytest.approx(2 * PAR.slope, abs=1e-10)


def test_floquet_multipliers_agree_and_cycle_is_stable(our_fixed_point, drake_fixed_point):
    ev_ours = np.linalg.eigvals(our_fixed_point["J"])  # similarity-invariant: C J C^-1
    ev_drake = np.linalg.eigvals(drake_fixed_point["J"])
    key = lambda ev: sorted(ev, key=lambda z: (round(abs(z), 4), z.imag))
    np.testing.assert_allclose(key(ev_ours), key(ev_drake), atol=1e-5)
    assert np.max(np.abs(ev_drake)) < 1.0  # the passive gait is stable
    # The post-impact state lies on a 3-dimensional section: one multiplier is ~0.
    assert np.min(np.abs(ev_drake)) < 1e-4


def test_fixed_point_energy_balance(our_fixed_point):
    """On the limit cycle the impact loses exactly the potential energy of one step down the ramp."""
    info = our_fixed_point["info"]
    mass = PAR.mass_hip + 2 * PAR.mass_leg
    gained = mass * PAR.gravity * np.tan(PAR.slope) * info.step_length
    assert info.impact_loss == pytest.approx(gained, rel=1e-9)
