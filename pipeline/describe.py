"""The configuration reference, written from the schemas' own field declarations (unit, check, meaning).

``python -m pipeline.describe`` prints it as Markdown; ``docs/configuration.md`` is its output (a test keeps
the two the same).
"""

from __future__ import annotations

import dataclasses
import sys
import typing

from plants import ROBOTS
from plants.engines import ENGINES
from plants.params import describe

from . import schema
from .registry import STUDIES

_GROUPS = [
    ("robot", schema.RobotConfig, "the robot (`conf/robot/`); its parameters are `robot.params`, below"),
    ("controller", schema.ControllerConfig, "the once-per-step controller family (`conf/controller/`)"),
    ("disturbance", schema.DisturbanceConfig, "the disturbance (`conf/disturbance/`)"),
    ("design", schema.DesignConfig, "the design method (`conf/design/`)"),
    ("design.lqr", schema.LqrConfig, "discrete LQR"),
    ("design.cmaes", schema.CmaesConfig, "CMA-ES over the gains"),
    ("design.regression", schema.RegressionConfig, "the reduced-order law's regression"),
    ("evaluation", schema.EvaluationConfig, "the tolerance search and the analyses after it (`conf/evaluation/`)"),
    ("engine", schema.EngineConfig, "the engine (`conf/engine/`); its settings are `engine.settings`, below"),
    ("executor", schema.ExecutorConfig, "where a CMA-ES generation is evaluated (`conf/executor/`)"),
    ("limit_cycle", schema.LimitCycleConfig, "the fixed-point search"),
    ("linearize", schema.LinearizeConfig, "the finite-difference linearization"),
]


def _cell(v) -> str:
    return str(v).replace("|", "\\|").replace("\n", " ")


def _table(cls) -> list[str]:
    hints = typing.get_type_hints(cls)
    rows = ["| key | type | default | unit | allowed | meaning |", "|---|---|---|---|---|---|"]
    for (name, default, unit, check, doc), f in zip(describe(cls), dataclasses.fields(cls)):
        tp = getattr(hints[f.name], "__name__", None) or str(hints[f.name]).replace("typing.", "")
        if dataclasses.is_dataclass(default):
            default = "(section)"
        rows.append(f"| `{name}` | {_cell(tp)} | `{_cell(default)}` | {_cell(unit)} | {_cell(check)} | {_cell(doc)} |")
    return rows


def reference() -> str:
    """The whole reference as Markdown."""
    out = [
        "# Configuration reference",
        "",
        "Every key of a composed config, as the schemas declare it (written by `python -m pipeline.describe`).",
        "A config is validated against these before any simulation: an unknown key, a value of the wrong type or",
        "outside its range fails with the key, the value and what is allowed.",
        "",
    ]
    for group, cls, what in _GROUPS:
        out += [f"## `{group}`", "", f"{what[0].upper()}{what[1:]}.", "", *_table(cls), ""]
    for name in ROBOTS:
        out += [f"## `robot.params` of `{name}`", "", *_table(ROBOTS[name].Params), ""]
    for name in ENGINES:
        out += [f"## `engine.settings` of `{name}`", "", *_table(ENGINES[name].Settings), ""]
    for study in STUDIES.values():
        for (group, key), cls in study.config_sections.items():
            out += [f"## `{group}.{key}` ({study.name} study)", "", *_table(cls), ""]
    return "\n".join(out)


def main() -> None:
    sys.stdout.write(reference())


if __name__ == "__main__":
    main()
