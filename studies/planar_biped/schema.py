"""The planar biped study's config sections: its gait design (``design.gait``) and its terrain evaluation
(``evaluation.terrain``), declared as data and validated when present (``Study.config_sections``)."""

from __future__ import annotations

from dataclasses import dataclass

from plants.params import Interval, Options, param


@dataclass
class GaitDesignConfig:
    """Gait optimization of a virtual-constraint robot (``studies.planar_biped.gait_design``)."""

    robust: str = param(
        "none",
        "",
        Options(("none", "scaled", "unscaled")),
        "none: the nominal gait; scaled (S) / unscaled (NS) robust gaits",
    )
    optimize: bool = param(
        True,
        "",
        None,
        "false: no optimization, the gait is controller.nominal as given (its cost and "
        "constraints are still reported; design=hzd_given)",
    )
    robust_heights: list[float] = param(
        [0.02, -0.02, 0.04, -0.04], "m", None, "the non-zero ground heights d_j of the robust cost"
    )
    robust_weight: float = param(100.0, "", Interval(0, None), "w_j")
    Q_position: float = param(1.0, "1/rad^2", Interval(0, None), "deviation weight of each position (chosen)")
    Q_velocity: float = param(0.1, "s^2/rad^2", Interval(0, None), "deviation weight of each velocity (chosen)")
    R_torque: float = param(1e-4, "1/(N m)^2", Interval(0, None), "deviation weight of each joint torque (chosen)")
    min_normal_force: float = param(0.0, "N", Interval(0, None), "vertical ground reaction at least this")
    friction: float = param(0.6, "", Interval(0, None, "neither"), "friction use |F_x| / F_z at most this")
    min_phase_rate: float = param(0.05, "rad/s", Interval(0, None), "the phase variable must increase (chosen margin)")
    clearance: float = param(
        0.05, "m", Interval(None, None), "swing-foot height at mid-stance (tau = 0.5) at least this"
    )
    min_knee_bend: float = param(22.0, "deg", Interval(0, 180), "both knees bent at least this throughout")
    min_speed: float = param(0.75, "m/s", Interval(0, None), "average speed at least this")
    min_retraction: float = param(7.0, "deg", Interval(None, None), "swing-leg retraction at least this")
    max_retraction_rate: float = param(
        -0.5, "", Interval(None, None), "dimensionless swing-leg rate at the strike at most this"
    )
    phase_range: str = param(
        "fixed",
        "",
        Options(("free", "fixed")),
        "fixed: theta_min, theta_max (the step's length) held "
        "at the controller's nominal; free: design variables, as the fixed point is in the study",
    )
    phase_bounds: list[float] = param(
        [0.05, 0.6], "rad", None, "a free phase range keeps -theta_min and theta_max in [lo, hi]"
    )
    sample_interval: float = param(0.005, "s", Interval(0, None, "neither"), "trace sampling of a step")
    constraint_points: int = param(
        41, "", Interval(2, None), "phase grid of the path constraints: the midpoints of n equal cells of [0, 1]"
    )
    solver: str = param("snopt", "", Options(("snopt", "ipopt")), "Drake MathematicalProgram solver")
    fd_step: float = param(1e-5, "", Interval(0, None, "neither"), "central-difference step (relative above 1)")
    max_iterations: int = param(300, "", Interval(1, None), "IPOPT iterations")
    tolerance: float = param(1e-4, "", Interval(0, None, "neither"), "IPOPT tol (its scaled optimality)")
    constraint_tolerance: float = param(1e-6, "", Interval(0, None, "neither"), "accepted constraint violation")
    fall_penalty: float = param(1000.0, "", Interval(0, None, "neither"), "cost of a simulated step that falls")
    start: str = param(
        "given",
        "",
        Options(("given", "nominal")),
        "where a robust gait's design starts: given, controller.nominal and the robot's x_guess (as Nominal's "
        "always does); nominal, the Nominal gait's design (an artifact a sweep's Nominal job shares)",
    )
    start_perturbation: float = param(
        0.0,
        "",
        Interval(-0.5, 0.5),
        "the start's Bezier coefficients beta each times 1 + "
        "this (the phase range kept): a sweep over tiny values (1e-12) shows how far "
        "the design's end moves with its start",
    )


@dataclass
class TerrainEvaluationConfig:
    """Steps to fall over random terrains, and periodic efficiency (the planar biped study)."""

    kinds: list[str] = param(
        ["step", "sloped"], "", None, "terrain types: step (one change per step), sloped (changes at random intervals)"
    )
    n_terrains: int = param(50, "", Interval(1, None), "terrains per type")
    max_steps: int = param(10000, "steps", Interval(1, None), "a trial ends here (finished) or at a fall")
    max_change: float = param(0.04, "m", Interval(0, None), "height changes uniform in [-max_change, max_change]")
    min_interval: float = param(0.25, "m", Interval(0, None, "neither"), "sloped: shortest interval between changes")
    max_interval: float = param(0.75, "m", Interval(0, None, "neither"), "sloped: longest interval between changes")
    seed: int = param(0, "", Interval(0, None), "terrain i of a type is the same for every gait and every n_terrains")
    efficiency_changes: list[float] = param(
        [0.03, 0.02, 0.0, -0.02, -0.04], "m", None, "constant step change per step of the efficiency table"
    )
    efficiency_increment: float = param(
        0.005,
        "m",
        Interval(0, None, "neither"),
        "continuation step: the orbit of each step change is followed from the flat one by Newton at every increment",
    )
    efficiency_tolerance: float = param(
        1e-8,
        "",
        Interval(0, None, "neither"),
        "|P(x) - x| accepted for an orbit of the "
        "efficiency table (with 1e-10, Newton stalled at 2e-9 on the starting gait's -4 cm orbit)",
    )
    replay_csv: str | None = param(
        None,
        "",
        None,
        "a lab course to replay (x, height_change or height_change only; studies/planar_biped/terrain.py)",
    )
    engine_tolerance: float | None = param(
        None, "", Interval(0, None, "neither"), "the trials' engine tolerance (null: engine.settings')"
    )
