"""Generated (numba) plant functions against Drake's double-valued MultibodyPlant.

Every generated function of the compass gait's single-support and impact plants and of a
small 3-D chain (non-trivial spatial inertias, axes x, y, z, offset joint frames) is
compared with the corresponding MultibodyPlant call at random states, to 1e-12 relative
to the quantity's size. The cache is checked too: a second load in this process, and a
load in a fresh process, reuse the source and numba's compiled code.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from plants import make_robot
from plants.engines import codegen

ROOT = Path(__file__).resolve().parents[1]
RTOL = 1e-12
N_STATES = 5


# ---- plants and references ------------------------------------------------------------------
def make_chain3():
    """world -x- link0 -y- link1 -z- link2, offset/rotated joint frames, tilted inertias."""
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import FixedOffsetFrame, RevoluteJoint, SpatialInertia, UnitInertia

    plant = MultibodyPlant(0.0)
    parent = plant.world_frame()
    specs = [  # mass kg, com m, box dims m, inertia tilt rpy, joint frame rpy, joint frame offset m
        (1.3, [0.05, -0.02, 0.21], [0.1, 0.15, 0.5], [0.3, -0.2, 0.5], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        (0.8, [-0.03, 0.04, 0.17], [0.08, 0.2, 0.4], [-0.4, 0.1, 0.9], [0.2, -0.1, 0.3], [0.02, 0.05, 0.45]),
        (0.5, [0.01, 0.06, 0.12], [0.12, 0.05, 0.3], [0.7, 0.3, -0.6], [-0.3, 0.25, 0.1], [-0.04, 0.03, 0.38]),
    ]
    for i, (m, com, dims, tilt, rpy, off) in enumerate(specs):
        inertia = (UnitInertia.SolidBox(*dims) * m).ReExpress(RollPitchYaw(tilt).ToRotationMatrix())
        body = plant.AddRigidBody(f"link{i}", SpatialInertia.MakeFromCentralInertia(m, com, inertia))
        frame = (
            parent
            if i == 0
            else plant.AddFrame(FixedOffsetFrame(f"joint{i}_on_parent", parent, RigidTransform(RollPitchYaw(rpy), off)))
        )
        axis = np.eye(3)[i]
        plant.AddJoint(RevoluteJoint(f"joint{i}", frame, body.body_frame(), axis))
        parent = body.body_frame()
    plant.mutable_gravity_field().set_gravity_vector([0.3, -0.2, -9.81])
    plant.Finalize()
    return plant


CHAIN_POINTS = [("link2", (0.03, -0.02, 0.31)), ("link1", (0.0, 0.1, 0.2))]


def reference(plant, points, rows, q, v):
    """The six quantities from double-valued MultibodyPlant calls."""
    from pydrake.multibody.tree import JacobianWrtVariable

    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, v)
    W = plant.world_frame()
    frames = [(plant.GetBodyByName(b).body_frame(), np.reshape(np.array(o, float), (3, 1))) for b, o in points]
    rows = list(rows)
    M, C, G = plant.CalcMassMatrix(ctx), plant.CalcBiasTerm(ctx), plant.CalcGravityGeneralizedForces(ctx)
    return {
        "dynamics": np.hstack([M, (G - C)[:, None]]),
        "mass_matrix": plant.CalcMassMatrix(ctx),
        "bias": plant.CalcBiasTerm(ctx),
        "gravity": plant.CalcGravityGeneralizedForces(ctx),
        "points": np.array([plant.CalcPointsPositions(ctx, f, p, W)[:, 0] for f, p in frames]),
        "point_jacobians": np.vstack(
            [plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, f, p, W, W)[rows] for f, p in frames]
        ),
        "point_bias": np.concatenate(
            [
                plant.CalcBiasTranslationalAcceleration(ctx, JacobianWrtVariable.kV, f, p, W, W)[rows, 0]
                for f, p in frames
            ]
        ),
    }


def args(fn, q, v):
    if fn in codegen.X_FUNCTIONS:
        return (np.concatenate([q, v]),)
    return (q, v) if fn in codegen.QV_FUNCTIONS else (q,)


def call(mod, fn, q, v):
    return getattr(mod, fn)(*args(fn, q, v))


def assert_matches(mod, plant, points, rows, seed):
    rng = np.random.default_rng(seed)
    for _ in range(N_STATES):
        q = rng.uniform(-math.pi, math.pi, plant.num_positions())
        v = rng.normal(scale=3.0, size=plant.num_velocities())
        ref = reference(plant, points, rows, q, v)
        for fn in codegen.FUNCTIONS:
            got = call(mod, fn, q, v)
            assert got.shape == ref[fn].shape, fn
            scale = max(1.0, float(np.max(np.abs(ref[fn]))))
            err = float(np.max(np.abs(got - ref[fn]))) / scale
            assert err <= RTOL, f"{fn} at q={q}, v={v}: relative error {err:.2e}"
            out = np.full(ref[fn].shape, np.nan)  # the allocation-free twin agrees exactly
            getattr(mod, fn + "_into")(*args(fn, q, v), out)
            np.testing.assert_array_equal(out, got)


# ---- fixtures ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("codegen_cache")


@pytest.fixture(scope="module")
def robot():
    return make_robot("compass_gait")


def pts(points):
    return [(p.body, p.offset) for p in points]


# ---- agreement with Drake ------------------------------------------------------------------------
def test_compass_gait_single_support(robot, cache_dir):
    plant = robot.build_single_support_plant()
    mod = codegen.load_plant_functions(plant, robot.guard_points, None, cache_dir, "cg_single")
    assert (mod.NQ, mod.NV) == (2, 2) and mod.QDOT_IS_V
    assert mod.points(np.zeros(2)).shape == (len(robot.guard_points), 3)
    assert_matches(mod, plant, pts(robot.guard_points), (0, 1, 2), seed=1)


def test_compass_gait_impact_rows(robot, cache_dir):
    plant = robot.build_impact_plant()
    mod = codegen.load_plant_functions(plant, robot.impact_points, robot.impact_rows, cache_dir, "cg_impact")
    nr = len(robot.impact_rows)
    assert mod.point_jacobians(np.zeros(mod.NQ)).shape == (len(robot.impact_points) * nr, mod.NV)
    assert_matches(mod, plant, pts(robot.impact_points), robot.impact_rows, seed=2)


def test_chain_3d(cache_dir):
    plant = make_chain3()
    mod = codegen.load_plant_functions(plant, CHAIN_POINTS, None, cache_dir, "chain3")
    assert mod.point_jacobians(np.zeros(3)).shape == (6, 3)
    assert_matches(mod, plant, CHAIN_POINTS, (0, 1, 2), seed=3)
    M = mod.mass_matrix(np.array([0.3, -1.1, 2.0]))
    np.testing.assert_array_equal(M, M.T)  # one triangle is emitted and mirrored


# ---- the cache -----------------------------------------------------------------------------------
def test_second_load_is_a_cache_hit(robot, cache_dir):
    plant = robot.build_single_support_plant()
    first = codegen.load_plant_functions(plant, robot.guard_points, None, cache_dir, "cg_single")
    path = Path(first.CODEGEN_INFO["path"])
    mtime, generated = path.stat().st_mtime_ns, codegen.STATS["generated"]
    again = codegen.load_plant_functions(
        robot.build_single_support_plant(), robot.guard_points, None, cache_dir, "cg_single"
    )
    assert again.CODEGEN_INFO["cache_hit"] and again.CODEGEN_INFO["generate_seconds"] == 0.0
    assert codegen.STATS["generated"] == generated
    assert path.stat().st_mtime_ns == mtime
    assert sorted(p.name for p in Path(cache_dir).glob("cg_single_*.py")) == [path.name]
    assert not list(Path(cache_dir).glob("*.tmp"))


def test_key_follows_the_model(robot):
    a = codegen.model_key(robot.build_single_support_plant(), robot.guard_points)
    assert a == codegen.model_key(robot.build_single_support_plant(), robot.guard_points)
    heavier = make_robot("compass_gait", {"mass_hip": 10.5})
    assert a != codegen.model_key(heavier.build_single_support_plant(), robot.guard_points)
    assert a != codegen.model_key(robot.build_single_support_plant(), robot.guard_points, (0, 2))
    moved = [("swing_leg", (0.0, 0.0, 0.01))] + pts(robot.guard_points)[1:]
    assert a != codegen.model_key(robot.build_single_support_plant(), moved)


def test_fresh_process_reuses_source_and_machine_code(robot, cache_dir):
    codegen.load_plant_functions(
        robot.build_impact_plant(), robot.impact_points, robot.impact_rows, cache_dir, "cg_impact"
    )
    script = textwrap.dedent(f"""
        import json
        from plants import make_robot
        from plants.engines import codegen
        r = make_robot("compass_gait")
        mod = codegen.load_plant_functions(r.build_impact_plant(), r.impact_points, r.impact_rows,
        {str(cache_dir)!r}, "cg_impact")
        fns = [getattr(mod, f) for f in codegen.FUNCTIONS]  # warmed up; each links its *_into
        print(json.dumps({{"hit": mod.CODEGEN_INFO["cache_hit"], "generated": codegen.STATS["generated"],
                           "numba_hits": sum(sum(f.stats.cache_hits.values()) for f in fns),
                           "numba_misses": sum(sum(f.stats.cache_misses.values()) for f in fns)}}))
    """)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert res.returncode == 0, res.stderr
    import json

    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["hit"] and out["generated"] == 0
    assert out["numba_misses"] == 0 and out["numba_hits"] == len(codegen.FUNCTIONS), out


def test_parallel_compile_fills_numba_cache(robot, tmp_path):
    plant = robot.build_single_support_plant()
    mod = codegen.load_plant_functions(plant, robot.guard_points, None, tmp_path, "cg_par", compile_workers=2)
    info = mod.CODEGEN_INFO
    assert not info["cache_hit"] and info["parallel_compile_seconds"] > 0
    # the workers compiled; this process only loaded the machine code from numba's cache
    fns = [getattr(mod, f) for f in codegen.FUNCTIONS]
    assert sum(sum(f.stats.cache_misses.values()) for f in fns) == 0
    assert sum(sum(f.stats.cache_hits.values()) for f in fns) == len(fns)
    assert_matches(mod, plant, pts(robot.guard_points), (0, 1, 2), seed=4)


# ---- the expression walk ------------------------------------------------------------------------
def _compile_plain(exprs, variables):
    """Emit one function of ``exprs`` (a flat list) as plain Python (no numba) and exec it."""
    g = codegen.Graph({x.get_id(): ("q", i) for i, x in enumerate(variables)})
    out = codegen._Output("f", ("q",), (len(exprs),), [((i,), g.add(e)) for i, e in enumerate(exprs)], "test")
    src = codegen._emit_function(g, out, decorator="")
    ns = {"math": math, "np": np}
    exec(src, ns)
    return ns["f"], g


def test_every_supported_kind_evaluates_like_drake():
    import pydrake.symbolic as sym

    x, y, z = (sym.Variable(n) for n in "xyz")
    exprs = [
        x + 2 * y - 3.5 * z + 1.25,
        x * y * z * -2.0,
        x / y,
        (x + y) / (z - 4.0),
        x**2,
        x**3,
        y**-2,
        x**-1,
        sym.pow(y, 0.5),
        sym.pow(y, 1.5),
        sym.pow(y, x),
        sym.sin(x) * sym.cos(y) - sym.tan(z),
        sym.sqrt(y * y + 1),
        sym.abs(x - y),
        sym.exp(-x * x),
        sym.log(y + 3),
        sym.atan2(x, z),
        -sym.sin(x),
        sym.atan(x) + sym.asin(z / 4),
        sym.acos(z / 5) + sym.tanh(x) + sym.sinh(y) - sym.cosh(z),
        sym.max(x, y) - sym.min(x, z),
        sym.Expression(7.0),
    ]
    f, _ = _compile_plain(exprs, [x, y, z])
    for vals in ([0.3, 1.7, -0.4], [-1.2, 0.6, 2.2]):
        env = dict(zip((x, y, z), vals))
        want = np.array([e.Evaluate(env) for e in exprs])
        np.testing.assert_allclose(f(np.array(vals)), want, rtol=1e-14, atol=1e-14)


def test_structurally_equal_nodes_are_shared():
    import pydrake.symbolic as sym

    x, y = sym.Variable("x"), sym.Variable("y")
    a, b = sym.sin(x) * y + 1, sym.sin(x) * y + 1  # separately built: distinct Drake cells
    g = codegen.Graph({x.get_id(): ("q", 0), y.get_id(): ("q", 1)})
    assert g.add(a) == g.add(b)
    n = len(g.nodes)
    g.add(sym.sin(x) * y)  # a sub-expression of both: no new node
    assert len(g.nodes) == n


def test_unsupported_kind_raises():
    import pydrake.symbolic as sym

    x = sym.Variable("x")
    g = codegen.Graph({x.get_id(): ("q", 0)})
    with pytest.raises(codegen.CodegenError, match="IfThenElse"):
        g.add(sym.if_then_else(x > 0, x, -x) + 1)
    with pytest.raises(codegen.CodegenError, match="unexpected variable"):
        g.add(sym.Variable("w") * 2)


def test_bad_arguments():
    plant = make_chain3()
    with pytest.raises(ValueError):
        codegen.model_key(plant, CHAIN_POINTS, (0, 3))
    with pytest.raises(ValueError):
        codegen.model_key(plant, [("link2", (0.0, 1.0))])
