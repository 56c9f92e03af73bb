"""Shared fixtures: composed configs, a temporary artifact store, and cached step maps."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "conf"


def compose(overrides: list[str] | None = None):
    """The composed Hydra config for ``overrides``, as ``python -m pipeline`` would see it."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return hydra_compose("config", overrides=overrides or [], return_hydra_config=False)


def robot_from_conf(name: str):
    """The robot as ``conf/robot/<name>.yaml`` configures it, and its controller's nominal input."""
    import numpy as np
    import yaml

    from pipeline.schema import _controller_robot, group_options
    from plants import make_robot

    robot = make_robot(name, yaml.safe_load((CONF / "robot" / f"{name}.yaml").read_text())["params"])
    option = next(o for o in group_options("controller") if _controller_robot(o) == name)
    controller = yaml.safe_load((CONF / "controller" / f"{option}.yaml").read_text())
    if controller["nominal"] is None:  # u* from the gait search (walker3d): the robot's guess of it
        return robot, robot.u_guess()
    inputs = robot.input_names if controller["inputs"] == "all" else controller["inputs"]
    u = np.zeros(len(robot.input_names))
    u[[robot.input_names.index(i) for i in inputs]] = controller["nominal"]
    return robot, u


@pytest.fixture
def store_dir(tmp_path):
    return tmp_path / "artifacts"


@functools.lru_cache(maxsize=None)
def step_map(engine: str = "compiled", **settings):
    from plants import make_robot
    from plants.engines import make_step_map

    return make_step_map(make_robot("compass_gait"), engine, **settings)


@pytest.fixture(autouse=True, scope="session")
def _codegen_cache(tmp_path_factory):
    """Tests share one generated-code cache unless the developer set LEGSIM_CACHE. Under pytest-xdist every worker
    process uses the same one (beside the workers' own temporary folders), so a robot one worker has compiled the
    other loads from it. Our generated source and numba's cache files are both written to a temporary file and
    renamed into place, so two workers compiling one module at once do the work twice but never read a half-written
    file."""
    if "LEGSIM_CACHE" not in os.environ:
        if os.environ.get("PYTEST_XDIST_WORKER"):
            shared = tmp_path_factory.getbasetemp().parent / "codegen"
            shared.mkdir(exist_ok=True)
            os.environ["LEGSIM_CACHE"] = str(shared)
        else:
            os.environ["LEGSIM_CACHE"] = str(tmp_path_factory.mktemp("codegen"))
    yield
