"""Parity: the compiled engine and the Drake reference agree on every registered robot."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.disturbances import GroundHeight, disturbance_matrix
from pipeline.limit_cycle import fixed_point
from plants import ROBOTS, Outcome, check_step_map, make_robot
from plants.engines import make_step_map

from conftest import robot_from_conf

# Drake's minimum step 1e-14 s (the engine's default 1e-12): past tau = 1 the planar biped's law holds the
# Bezier end value, so the desired rates jump to zero and the PD torques jump (from -125 to +125 N m on the
# hips in this bout's fourth step, a 2 cm step down); at accuracy 1e-12 Drake's error control steps over that
# jump only below 1e-12 s (it failed there; with 1e-14 it takes the step, as the compiled engine does).
TIGHT = {"drake": {"accuracy": 1e-12, "min_step": 1e-14}, "compiled": {"tolerance": 1e-12}}


# A robot with several contact phases (walker3d) runs the Drake reference at accuracy 1e-10:
# its Python phases cost about 2 s a step there (1e-12: several times that).
TIGHT_MULTI_PHASE = {"drake": {"accuracy": 1e-10}, "compiled": {"tolerance": 1e-12}}


def _multi_phase(robot) -> bool:
    """A robot that runs on its own engines: a step of several contact phases."""
    return bool(robot.engines)


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def engines(request):
    if _multi_phase(ROBOTS[request.param]):
        import yaml

        from conftest import CONF

        robot = make_robot(
            request.param, yaml.safe_load((CONF / "robot" / f"{request.param}.yaml").read_text())["params"]
        )
        u = robot.u_guess()
        return robot, {name: make_step_map(robot, name, **s) for name, s in TIGHT_MULTI_PHASE.items()}, u
    robot, u = robot_from_conf(request.param)
    return robot, {name: make_step_map(robot, name, **s) for name, s in TIGHT.items()}, u


@pytest.fixture(scope="module")
def fixed_points(engines):
    robot, maps, u = engines
    out = {}
    x0 = robot.x_guess()
    for name in ("compiled", "drake"):  # the reference starts from the compiled engine's fixed point
        sm = maps[name]
        tol = 1e-10 if _multi_phase(robot) and name == "drake" else 1e-11
        out[name] = fixed_point(sm, x0, u, sm.zero_disturbance(), tolerance=tol, max_iterations=20, fd_step=1e-6)
        x0 = out[name].x
    return out


def test_same_fixed_point(engines, fixed_points):
    d, c = fixed_points["drake"], fixed_points["compiled"]
    assert np.max(np.abs(d.x - c.x)) < 1e-8
    assert abs(d.info.period - c.info.period) < 1e-8
    assert abs(d.info.step_length - c.info.step_length) < 1e-8
    assert d.info.impact_loss == pytest.approx(c.info.impact_loss, rel=1e-8)
    work = d.info.positive_work
    robot, _, u = engines
    if _multi_phase(robot):
        # The work per step is an integral over the step, and the Drake reference's 1e-10 is not accurate to 1e-8 J
        # in it: from the compiled fixed point the walker's hip work was 44.48606453457 J at accuracy 1e-10,
        # 44.48606441136 at 1e-11 and 44.48606441079 at 1e-12 (the compiled engine 44.48606441210 at 1e-12 and
        # 44.48606441082 at 1e-13). So the work is compared on one reference step at 1e-12 from there.
        ref = make_step_map(robot, "drake", accuracy=1e-12)
        _, info = ref.step(c.x, u, ref.zero_disturbance())
        work = info.positive_work
    for j in work:
        assert work[j] == pytest.approx(c.info.positive_work[j], abs=1e-8), j


def _forward_jacobian(f, z0: np.ndarray, h: float) -> np.ndarray:
    """Forward differences: n + 1 steps, not central differences' 2 n. Both engines are differenced the same way
    at the same points, so the scheme's truncation error is the same in both and cancels in their difference; what
    is left is each engine's integration error over h, as with central differences (the Drake reference costs
    seconds a step here)."""
    f0 = f(z0)
    cols = []
    for i in range(len(z0)):
        z = z0.copy()
        z[i] += h
        cols.append((f(z) - f0) / h)
    return np.column_stack(cols)


def test_same_step_map_jacobian(engines, fixed_points):
    robot, maps, u = engines
    x = fixed_points["drake"].x
    J = {}
    for name, sm in maps.items():
        w = np.asarray(sm.zero_disturbance(), float)
        z0 = np.concatenate([x, u, w])  # the step's state, inputs and disturbance in one vector
        nx, nu = len(x), len(u)
        J[name] = _forward_jacobian(lambda z: sm.step(z[:nx], z[nx : nx + nu], z[nx + nu :])[0], z0, 1e-5)
    scale = np.max(np.abs(J["drake"]))
    assert np.max(np.abs(J["drake"] - J["compiled"])) / scale < 1e-6


def test_same_outcome_on_a_seeded_bout(engines, fixed_points):
    robot, maps, u = engines
    x_star = fixed_points["drake"].x
    # the large magnitude must end in a clear fall: at 0.1 m the planar biped's sixth step grazed once (its swing
    # foot passes the stance foot 0.6 mm below the landing height for less than one of the compiled
    # engine's integrator steps: Drake's shorter steps see the scuff, ours do not; guards are checked at
    # step ends in both engines), and there the engines need not agree. So each is inside a range of magnitudes
    # that fall in the same step the same way (planar biped: 0.13 and 0.14 m both scuff in step 5 on the compiled
    # engine), and the bouts are short: the planar biped's Drake reference costs seconds a step here.
    n, big = {"walker3d": (6, 0.12), "planar_biped": (12, 0.135)}.get(robot.name, (30, 0.09))
    unit = GroundHeight().unit_pattern(seed=3, pattern=0, n_steps=n)
    results = {}
    for magnitude in (0.0005, big):
        W = disturbance_matrix(GroundHeight(), robot.disturbance_names, unit, magnitude)
        for name, sm in maps.items():
            K = np.zeros((sm.nu, sm.nx))
            results[name, magnitude] = sm.bout(x_star, x_star, u, K, (-1e9, 1e9), np.arange(sm.nu), W)[:3]
    for magnitude in (0.0005, big):
        assert results["drake", magnitude] == results["compiled", magnitude]
    assert results["compiled", big][1] is Outcome.FALL  # the large one falls, the small one walks
    assert results["compiled", 0.0005][1] is Outcome.STEP


def test_compiled_engine_conforms(engines):
    check_step_map(engines[1]["compiled"], u=engines[2])


def test_compiled_failures_are_typed():
    robot = make_robot("compass_gait")
    x = robot.x_guess()
    sm = make_step_map(robot, "compiled", max_integrator_steps=3)
    assert sm.step(x, [0.0], [0.0])[1].outcome is Outcome.SOLVER_FAILURE
    slow = x.copy()
    slow[2] = 0.3
    _, info = make_step_map(robot, "compiled").step(slow, [0.0], [0.0])
    assert info.outcome is Outcome.FALL and info.reason == "fell_backward"
    _, info = make_step_map(make_robot("compass_gait", {"max_step_time": 0.05}), "compiled").step(x, [0.0], [0.0])
    assert info.outcome is Outcome.FALL and info.reason == "stall"
    _, info = make_step_map(robot, "compiled").step(x, [0.0], [0.05])
    assert info.outcome is Outcome.FALL and info.reason == "tripped"


def test_compiled_zeno_strike_is_a_fall():
    """A strike sooner than zeno_period after the previous one is a Zeno fall, not a step."""
    robot = make_robot("compass_gait")
    sm = make_step_map(robot, "compiled")
    u, w = sm.zero_input(), sm.zero_disturbance()
    x, info = sm.step(robot.x_guess(), u, w)
    assert info.outcome is Outcome.STEP and info.period > 0.1
    _, info = make_step_map(robot, "compiled", zeno_period=10.0 * info.period).step(robot.x_guess(), u, w)
    assert info.outcome is Outcome.FALL and info.reason == "zeno"


@pytest.mark.parametrize("method", ["dp5", "dop853"])
def test_compiled_methods_agree(method):
    """Both integrators give the same step map (to their tolerance) and keep every record field."""
    robot = make_robot("compass_gait")
    ref = make_step_map(robot, "drake", accuracy=1e-12)
    sm = make_step_map(robot, "compiled", method=method, tolerance=1e-11)
    u, w = sm.zero_input(), sm.zero_disturbance()
    x = robot.x_guess()
    (x1, a), (x2, b) = ref.step(x, u, w), sm.step(x, u, w)
    assert a.ok and b.ok
    assert np.max(np.abs(x1 - x2)) < 1e-8
    assert abs(a.period - b.period) < 1e-8
    assert b.impact_loss == pytest.approx(a.impact_loss, rel=1e-8)
    for j in a.positive_work:
        assert b.positive_work[j] == pytest.approx(a.positive_work[j], abs=1e-8)
