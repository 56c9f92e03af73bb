"""The planar biped study's config rules, checked with the rest of the config before any simulation."""

from __future__ import annotations

from plants import ConfigError


def validate(study) -> None:
    """A gait design needs its sections, the planar biped on the compiled engine, a phase range inside its bounds
    and terrains the trials can walk."""
    name = study.design.name
    if study.design.gait is None:
        raise ConfigError(f"design '{name}' needs a 'design.gait' section (see conf/design/hzd_nominal.yaml)")
    if study.robot.name != "planar_biped" or study.engine.name != "compiled":
        raise ConfigError(
            f"design '{name}' optimizes virtual-constraint gaits on the compiled engine: it needs "
            f"robot=planar_biped and engine=compiled, got robot={study.robot.name}, engine={study.engine.name}"
        )
    g = study.design.gait
    bounds = list(g.phase_bounds)
    if len(bounds) != 2 or not (0 < bounds[0] < bounds[1]):
        raise ConfigError(f"'design.gait.phase_bounds' must be [lo, hi] with 0 < lo < hi (rad), got {bounds}")
    lo, hi = bounds
    th = study.controller.nominal[-2:] if study.controller.nominal is not None else []
    if g.phase_range == "free" and len(th) == 2 and not (lo <= -th[0] <= hi and lo <= th[1] <= hi):
        raise ConfigError(
            f"the starting gait's phase range (controller.nominal's theta_min, theta_max = {list(th)}) "
            f"lies outside design.gait.phase_bounds {list(g.phase_bounds)} (-theta_min and theta_max "
            f"must each be in it)"
        )
    t = study.evaluation.terrain
    if t is None:
        raise ConfigError(
            f"design '{name}' is evaluated on terrains: use evaluation=terrain "
            f"(or give an 'evaluation.terrain' section)"
        )
    bad = [k for k in t.kinds if k not in ("step", "sloped")]
    if bad or not t.kinds:
        raise ConfigError(f"'evaluation.terrain.kinds' must list step and/or sloped, got {t.kinds}")
    if t.min_interval > t.max_interval:
        raise ConfigError(
            f"'evaluation.terrain.min_interval' ({t.min_interval}) is above max_interval ({t.max_interval})"
        )
    if t.replay_csv is not None:
        from .terrain import terrain_from_csv

        try:
            terrain_from_csv(t.replay_csv)
        except (OSError, ValueError) as err:
            raise ConfigError(f"'evaluation.terrain.replay_csv': {err}") from err
