"""Walking steps per second on one core, at equal achieved accuracy of the step map.

Engines: our compiled engine (whole bouts in compiled code), our Drake engine (Simulator
over Python callbacks) and Drake's own C++ ``pydrake.examples.CompassGait`` under its
Simulator (given its best: integrator target accuracy set, RK3 and RK5 both tried, max step
0.05 s and 0.25 s both tried, run as one continuous simulation with no Python in the loop).
Every engine's bout is compiled / warmed up before it is timed; each engine's figure is its
fastest timed call (calls of tens of milliseconds or more, repeated for the time per
setting). Our compiled engine runs at its defaults (max step 0.25 s) with both of its
integrators, DOP853 and DP5; it and Drake's C++ get the same grid of tolerances / target
accuracies. Achieved accuracy is the largest error of the state after the strike, over several
starts near the limit cycle, against our Drake engine at accuracy 1e-13. Prints one table and
the ratios.

    python benchmarks/steps_per_second.py [--robot compass_gait] [--quick]
    python benchmarks/steps_per_second.py --robot walker3d [--quick]

walker3d (a step with several contact phases, on the walker's own engines) has no
Drake C++ model; its achieved accuracy is measured against the compiled engine at tolerance
1e-13 (which agrees with our Drake reference engine: tests/test_parity.py), and it is timed
over 30-step bouts of its compiled closed loop (``bout``, as the pipeline's evaluations run it;
zero gain) on random ground-height patches of 1 cm range. Our Drake engine is timed over two steps
per setting (it takes seconds a step).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from pipeline.limit_cycle import fixed_point  # noqa: E402
from plants import make_robot  # noqa: E402
from plants.engines import make_step_map  # noqa: E402


def starts_and_references(robot, x_star, n=6, seed=0):
    ref = make_step_map(robot, "drake", accuracy=1e-13)
    rng = np.random.default_rng(seed)
    starts = [
        x_star + 1e-3 * rng.standard_normal(robot.nx) * np.array([1, 1, 5, 5][: robot.nx] if robot.nx == 4 else 1)
        for _ in range(n)
    ]
    refs = []
    for x in starts:
        x1, info = ref.step(x, ref.zero_input(), ref.zero_disturbance())
        assert info.ok, info
        refs.append(x1)
    return starts, refs


def achieved_error(step, starts, refs) -> float:
    return max(float(np.max(np.abs(step(x) - r))) for x, r in zip(starts, refs))


def timed(fn, min_seconds: float, min_repeats: int = 3) -> float:
    """Steps per second of the fastest call of fn (fn returns the steps it took).

    fn is called for at least min_seconds and min_repeats times; the best call counts, as
    timeit advises (on a shared machine the slower calls measure the neighbours). Every
    engine's call is sized to take tens of milliseconds or more, so no engine is timed
    over shorter calls than another.
    """
    best, t_start, n = 0.0, time.perf_counter(), 0
    while n < min_repeats or time.perf_counter() - t_start < min_seconds:
        t0 = time.perf_counter()
        steps = fn()
        best = max(best, steps / (time.perf_counter() - t0))
        n += 1
    return best


def ours(robot, engine, settings, x_star, starts, refs, seconds):
    sm = make_step_map(robot, engine, **settings)
    u, w = sm.zero_input(), sm.zero_disturbance()
    err = achieved_error(lambda x: sm.step(x, u, w)[0], starts, refs)
    n = 5000 if engine == "compiled" else 3  # ~50 ms resp. ~100 ms per timed call
    W = np.zeros((n, sm.nw))
    K = np.zeros((sm.nu, sm.nx))
    sm.bout(x_star, x_star, u, K, (-1e9, 1e9), np.arange(sm.nu), W[:1])  # compile (or load) the bout first
    rate = timed(lambda: sm.bout(x_star, x_star, u, K, (-1e9, 1e9), np.arange(sm.nu), W)[0], seconds)
    return err, rate


def drake_cpp(x_star, integrator, accuracy, starts, refs, seconds, max_step=0.05):
    from pydrake.examples import CompassGait
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

    from plants.compass_gait.reference import DrakeCompassGaitMap, from_drake, to_drake

    m = DrakeCompassGaitMap(accuracy=accuracy, integrator=integrator, max_step=max_step)
    err = achieved_error(lambda x: from_drake(m.step(to_drake(x))[0]), starts, refs)
    # Throughput: one continuous simulation from the fixed point; steps counted by the toe.
    cg = CompassGait()
    sim = Simulator(cg)
    ctx = sim.get_mutable_context()
    ctx.SetAccuracy(accuracy)
    ResetIntegratorFromFlags(sim, integrator, max_step)
    sim.get_mutable_integrator().set_target_accuracy(accuracy)
    cg.get_input_port(0).FixValue(ctx, [0.0])
    ctx.get_mutable_continuous_state_vector().SetFromVector(to_drake(x_star))
    sim.Initialize()
    _, _, advance = m.step(to_drake(x_star))
    t_end = 0.0

    def chunk():  # 40 s of walking (~55 steps, tens of milliseconds) per timed call
        nonlocal t_end
        toe = ctx.get_discrete_state_vector()[0]
        t_end += 40.0
        sim.AdvanceTo(t_end)
        return (ctx.get_discrete_state_vector()[0] - toe) / advance

    return err, timed(chunk, seconds)


def best_at(rows, target):
    ok = [r for r in rows if r["error"] <= target]
    return max(ok, key=lambda r: r["steps_per_s"]) if ok else None


def walker3d(seconds: float) -> None:
    from studies.walker3d.gait import find_gait

    robot = make_robot("walker3d")
    t0 = time.perf_counter()
    ref = make_step_map(robot, "compiled", tolerance=1e-13)
    info = ref.module.BUILD_INFO
    print(
        f"multi-phase compiled engine for walker3d: build (generation + compile, or cache load) "
        f"{time.perf_counter() - t0:.1f} s; "
        f"generation {info['dynamics']['generate_seconds'] + info['constraints']['generate_seconds']:.2f} s (0 = "
        "from the cache)"
    )
    sm = make_step_map(robot, "compiled")  # the engine's default tolerance, as the pipeline's limit-cycle stage
    x, u, gi, r, n, sec = find_gait(sm, robot.x_guess(), robot.u_guess(), robot.targets, 1e-9)
    print(f"gait search from the config's guess: {sec:.2f} s, {n} steps simulated, residual {r:.1e}")
    rng = np.random.default_rng(0)
    w = ref.zero_disturbance()
    starts = [x + 1e-3 * rng.standard_normal(len(x)) * np.array([1, 1, 0, 5, 5, 5]) for _ in range(6)]
    refs = [ref.step(z, u, w)[0] for z in starts]
    # the timed bouts walk on random ground-height patches (1 cm range): on the exact cycle a tolerance can
    # land on a lucky step-size sequence (DP5 at 5e-7 took 35 integrator steps a step there, 3e-7 took 49)
    W_bench = np.zeros((30, len(w)))
    W_bench[:, 0] = np.diff(np.r_[0.0, 0.01 * rng.uniform(-0.5, 0.5, 30)])
    rows = []
    # tolerances 5, 2, 1 per decade (finer than the compass gait's half decades: the walker's figure is
    # quoted at the loosest tolerance that reaches 1e-6, and half decades jump from 1.4e-6 to 4.5e-7)
    for method, tol in [(mt, m * 10.0**-k) for mt in ("dop853", "dp5") for k in range(4, 11) for m in (5.0, 2.0, 1.0)]:
        e = make_step_map(robot, "compiled", tolerance=tol, method=method)
        err = achieved_error(lambda z: e.step(z, u, w)[0], starts, refs)

        def bout(n=30, e=e):  # the closed-loop bout in compiled code (the pipeline's), zero gain, off the cycle
            steps = e.bout(x, x, u, np.zeros((len(u), len(x))), (-1e9, 1e9), np.arange(len(u)), W_bench[:n], u_base=u)[
                0
            ]
            assert steps == n, steps
            return n

        rows.append({"setting": f"{method} tol {tol:g}", "error": err, "steps_per_s": timed(bout, seconds)})
    print(f"\n{'setting':28s} {'achieved error':>15s} {'steps/s':>12s}")
    for r_ in rows:
        print(f"{r_['setting']:28s} {r_['error']:15.2e} {r_['steps_per_s']:12.1f}")
    for target in (1e-6, 1e-8):
        b = best_at(rows, target)
        print(
            f"at achieved accuracy <= {target:g}: "
            + (f"{b['steps_per_s']:.0f} steps/s ({b['setting']}, error {b['error']:.1e})" if b else "not reached")
        )
    drake_rows = []
    for acc in (1e-6, 1e-8):  # our Drake reference engine (Python phases): a few steps per setting
        d = make_step_map(robot, "drake", accuracy=acc)
        err = achieved_error(lambda z: d.step(z, u, w)[0], starts[:2], refs[:2])
        drake_rows.append(
            {
                "setting": f"runge_kutta5 acc {acc:g}",
                "error": err,
                "steps_per_s": timed(lambda: (d.step(x, u, w), 1)[1], 0.0, 2),
            }
        )
    for r_ in drake_rows:
        print(f"drake (ours, MultibodyPlant)  {r_['setting']:28s} {r_['error']:15.2e} {r_['steps_per_s']:12.2f}")
    for target in (1e-6, 1e-8):
        b, d = best_at(rows, target), best_at(drake_rows, target)
        if b and d:
            print(
                f"at <= {target:g}: compiled {b['steps_per_s']:.0f} steps/s, Drake engine {d['steps_per_s']:.2f} "
                "steps/s: "
                f"{b['steps_per_s'] / d['steps_per_s']:.0f}x"
            )


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="compass_gait")
    ap.add_argument("--quick", action="store_true", help="shorter timings (0.3 s per setting)")
    args = ap.parse_args()
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    except (AttributeError, OSError):
        pass
    seconds = 0.3 if args.quick else 1.5
    if args.robot == "walker3d":
        walker3d(seconds)
        return
    robot = make_robot(args.robot)
    t0 = time.perf_counter()
    compiled = make_step_map(robot, "compiled", tolerance=1e-12)
    info = compiled.module.BUILD_INFO
    print(
        f"compiled engine for {robot.name}: build (generation + compile, or cache load) "
        f"{time.perf_counter() - t0:.1f} s; "
        f"generation {info['single_support']['generate_seconds'] + info['impact']['generate_seconds']:.2f} s "
        f"(0 = from the cache); first step {info['seconds_to_first_step']:.2f} s"
    )
    fp = fixed_point(compiled, robot.x_guess(), compiled.zero_input(), compiled.zero_disturbance(), 1e-11, 20, 1e-6)
    starts, refs = starts_and_references(robot, fp.x)

    rows = []
    # the same grid of tolerances (half decades) for our compiled engine and Drake's C++ CompassGait
    grid = [m * 10.0**-k for k in range(5, 12) for m in (3.0, 1.0)][1:]
    for method in ("dop853", "dp5"):  # max_step etc. at the engine's defaults
        for tol in grid:
            err, rate = ours(robot, "compiled", {"tolerance": tol, "method": method}, fp.x, starts, refs, seconds)
            rows.append(
                {"engine": "compiled (ours)", "setting": f"{method} tol {tol:g}", "error": err, "steps_per_s": rate}
            )
    for integ in ("runge_kutta3", "runge_kutta5"):
        for acc in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
            err, rate = ours(robot, "drake", {"accuracy": acc, "integrator": integ}, fp.x, starts, refs, seconds)
            rows.append(
                {
                    "engine": "drake (ours, MultibodyPlant)",
                    "setting": f"{integ} acc {acc:g}",
                    "error": err,
                    "steps_per_s": rate,
                }
            )
    if robot.name == "compass_gait":
        for max_step in (0.05, 0.25):  # Drake's usual max step and ours; the fastest that is accurate enough counts
            for integ in ("runge_kutta3", "runge_kutta5"):
                for acc in grid:
                    err, rate = drake_cpp(fp.x, integ, acc, starts, refs, seconds, max_step)
                    rows.append(
                        {
                            "engine": "Drake C++ CompassGait",
                            "setting": f"{integ} acc {acc:g} h<={max_step:g}",
                            "error": err,
                            "steps_per_s": rate,
                        }
                    )

    print(f"\n{'engine':30s} {'setting':28s} {'achieved error':>15s} {'steps/s':>12s}")
    for r in rows:
        print(f"{r['engine']:30s} {r['setting']:28s} {r['error']:15.2e} {r['steps_per_s']:12.1f}")
    engines = list(dict.fromkeys(r["engine"] for r in rows))
    for target in (1e-6, 1e-8):
        print(f"\nat achieved accuracy <= {target:g} (fastest setting of each engine):")
        best = {e: best_at([r for r in rows if r["engine"] == e], target) for e in engines}
        for e, b in best.items():
            print(
                f"  {e:30s} "
                + (
                    f"{b['steps_per_s']:10.1f} steps/s  ({b['setting']}, error {b['error']:.1e})"
                    if b
                    else "not reached"
                )
            )
        c = best.get("compiled (ours)")
        for e, b in best.items():
            if c and b and e != "compiled (ours)":
                print(f"  compiled / {e}: {c['steps_per_s'] / b['steps_per_s']:.1f}x")


if __name__ == "__main__":
    main()
