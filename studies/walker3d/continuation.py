"""Continue the 3-D walker's gait along a path of robot parameters, each gait search starting from the last one's.

A gait search (``studies.walker3d.gait.find_gait``) from the config's guess converges only near the gait it was
found with; for parameters far from it (a stiff hip, another ankle spring) this walks there in steps and prints,
per step, the gait's work per step and the ``x_guess`` / ``u_guess`` a config needs to start from it:

    python -m studies.walker3d.continuation --set hip_kp=150,300,600,800 --set hip_kd=20,30,60,80 -- \\
        +experiment=walker3d/ball_toe

Each ``--set name=v1,v2,...`` gives one robot parameter's values along the path (all the same length); the
arguments after ``--`` are the usual config overrides. A step that does not converge ends the walk with its error.
"""

from __future__ import annotations

import argparse
import sys


def parse_path(sets: list[str]) -> list[dict[str, float]]:
    """``["hip_kp=1,2", "hip_kd=3,4"]`` -> ``[{"hip_kp": 1, "hip_kd": 3}, {"hip_kp": 2, "hip_kd": 4}]``."""
    columns = {}
    for s in sets:
        name, sep, values = s.partition("=")
        if not sep or not values:
            raise SystemExit(f"--set {s!r}: expected name=v1,v2,... (e.g. hip_kp=150,300,600)")
        try:
            columns[name.strip()] = [float(v) for v in values.split(",")]
        except ValueError:
            raise SystemExit(f"--set {s!r}: the values must be numbers") from None
    lengths = {len(v) for v in columns.values()}
    if len(lengths) != 1:
        raise SystemExit(f"--set: every parameter needs as many values as the others, got {sorted(lengths)}")
    return [dict(zip(columns, row)) for row in zip(*columns.values())]


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    i = argv.index("--") if "--" in argv else len(argv)
    parser = argparse.ArgumentParser(
        prog="python -m studies.walker3d.continuation", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--set", action="append", default=[], metavar="NAME=V1,V2,...", required=True)
    parser.add_argument(
        "--tolerance", type=float, default=1e-10, help="the gait search's residual (limit_cycle.tolerance)"
    )
    args = parser.parse_args(argv[:i])
    path = parse_path(args.set)

    from pipeline.orchestration import StageContext
    from pipeline.schema import _compose, check_overrides, validate
    from plants import ConfigError

    from .gait import _midstance_step_map, find_gait

    overrides = ["robot=walker3d", "design=lqr", *argv[i + 1 :]]
    try:  # the same checks and messages as python -m pipeline's
        check_overrides(overrides)
        study = validate(_compose(overrides))
    except ConfigError as err:
        raise SystemExit(f"error: {err}") from None
    robot_params = type(study.robot_params)
    for name in path[0]:
        if name not in robot_params.__dataclass_fields__:
            raise SystemExit(f"--set {name}: not a walker3d robot parameter (robot.params.*)")
    sm = _midstance_step_map(StageContext(study, store=None))
    robot = sm.robot
    x, u = robot.x_guess(), robot.u_guess()
    for values in path:
        for name, v in values.items():
            setattr(robot.params, name, v)
        label = " ".join(f"{k}={v:g}" for k, v in values.items())
        try:
            x, u, info, residual, steps, _ = find_gait(sm, x, u, robot.targets, args.tolerance)
        except Exception as err:  # noqa: BLE001 - the walk ends here; say where and why
            print(f"{label}: no gait ({err})", flush=True)
            return 1
        w = info.positive_work
        print(
            f"{label}: positive work per step {sum(w.values()):.1f} J (hip {w['hip']:.1f}, ankles "
            f"{w['ankle_pitch'] + w['trailing_ankle_pitch']:.1f}), impact loss {info.impact_loss:.1f} J, "
            f"phi_hf {u[0]:.4f} rad, tau_p {u[4]:+.2f} N m (residual {residual:.1e}, {steps} steps)\n"
            f"  robot.params.x_guess=[{','.join(f'{v:.9g}' for v in x)}]\n"
            f"  robot.params.u_guess=[{','.join(f'{v:.9g}' for v in u)}]",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
