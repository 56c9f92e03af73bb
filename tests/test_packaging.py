"""The project as a user gets it: the ``legsim`` command from any folder, its tab completion, the configs inside an
installed wheel, and a new robot added as a folder and two YAML files, touching nothing else."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path


from conftest import ROOT

LEGSIM = str(Path(sys.executable).parent / "legsim")


def _tracked_copy(dest: Path) -> Path:
    """The checkout's tracked files (as they are in the working tree) copied to ``dest``, as a git repository."""
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True, check=True).stdout
    for f in files.splitlines():
        src, dst = ROOT / f, dest / f
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():  # legsim/conf -> ../conf
            dst.symlink_to(os.readlink(src))
        elif src.is_file():
            shutil.copy2(src, dst)
    git = ["git", "-C", str(dest), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git[:3], "init", "-q"], check=True)
    subprocess.run([*git, "add", "-A"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "copy"], check=True)
    return dest


def test_legsim_runs_the_default_study_from_an_empty_folder(tmp_path):
    out = subprocess.run([LEGSIM], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "maximum tolerable ground_height" in out.stdout
    reports = list((tmp_path / "outputs").glob("*/*/report.html"))
    assert len(reports) == 1 and (reports[0].parent / "legsim.log").is_file()
    summary = json.loads((reports[0].parent / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["results"]["robot"] == "compass_gait"


def test_tab_completion_offers_the_config_groups():
    env = {**os.environ, "COMP_LINE": "legsim rob"}
    out = subprocess.run([LEGSIM, "-sc", "query=bash"], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0 and "robot=" in out.stdout.split()
    script = subprocess.run([LEGSIM, "-sc", "install=bash"], capture_output=True, text=True, timeout=120).stdout
    assert "complete" in script and "legsim" in script


def test_an_installed_wheel_carries_the_configs(tmp_path):
    """``pip install`` of the wheel (not the checkout) finds the configs it carries as ``legsim/conf``. Built from a
    copy, so that the checkout gets no build folder."""
    source = _tracked_copy(tmp_path / "source")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "wheel"), str(source)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    wheel = next((tmp_path / "wheel").glob("legsim-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {
        "legsim/conf/config.yaml",
        "legsim/conf/experiment/walker3d/lqr.yaml",
        "legsim/conf/terrain/lab_course.csv",
        "studies/walker3d/__init__.py",
        "plants/walker3d/engine_loop.py",
    } <= names
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    probe = "from pipeline.paths import conf_dir; import pipeline; print(conf_dir()); print(pipeline.__file__)"
    out = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(site)},
        check=True,
    ).stdout.split()
    assert out == [str(site / "legsim" / "conf"), str(site / "pipeline" / "__init__.py")]


def test_a_new_robot_is_a_folder_and_two_yaml_files(tmp_path):
    """A toy one-phase robot (a compass gait with a hip spring, tests/data/toy_walker.py) added to a copy of the
    checkout as plants/toy_walker/ with its conf/robot/ and conf/controller/ files runs the default chain through
    the command line, and the copy's change is those three files alone."""
    copy = _tracked_copy(tmp_path / "copy")
    (copy / "plants" / "toy_walker").mkdir()
    shutil.copy(ROOT / "tests" / "data" / "toy_walker.py", copy / "plants" / "toy_walker" / "__init__.py")
    (copy / "conf" / "robot" / "toy_walker.yaml").write_text("name: toy_walker\nparams:\n  hip_spring: 1.0\n")
    (copy / "conf" / "controller" / "toy_hip_torque.yaml").write_text(
        "name: toy_hip_torque\nrobot: toy_walker\ninputs: [hip_torque]\nnominal: [0.0]\nlimits: [-5.0, 5.0]\n"
    )
    run = tmp_path / "run"
    run.mkdir()
    env = {**os.environ, "PYTHONPATH": str(copy)}
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline",
            "robot=toy_walker",
            "controller=toy_hip_torque",
            "evaluation=quick",
            "design.cmaes.max_generations=2",
        ],
        cwd=run,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert "maximum tolerable ground_height" in out.stdout
    for stage in ("limit_cycle", "linearize", "lqr", "cmaes", "evaluate"):
        assert len(list((run / "artifacts" / stage).glob("*.parquet"))) == 1, stage
    assert len(list((run / "outputs").glob("*/*/report.html"))) == 1
    status = subprocess.run(
        ["git", "-C", str(copy), "status", "--porcelain", "--untracked-files=all"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\n")
    assert sorted(line[3:] for line in status if line) == [
        "conf/controller/toy_hip_torque.yaml",
        "conf/robot/toy_walker.yaml",
        "plants/toy_walker/__init__.py",
    ]
