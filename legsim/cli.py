"""Command line: ``legsim [overrides]`` (or ``python -m pipeline``) runs a study and writes its HTML report.

Runs are driven by Hydra (``-m`` for multirun sweeps; ``legsim --help`` for its options, ``legsim -sc
install=bash`` for tab completion). The composed config is validated before any simulation; a bad key,
value or option exits with status 2 and a message that names it, the allowed values and the nearest
valid one.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from pipeline.paths import CONF_DIR
from pipeline.schema import check_overrides, validate
from plants import ConfigError

log = logging.getLogger("pipeline")


def _fail(err: Exception) -> None:
    print(f"config error: {err}", file=sys.stderr)
    sys.exit(2)


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def app(cfg: DictConfig) -> float | None:
    from pipeline.callbacks import run_checked_config

    run_checked_config(cfg)  # a sweep's job runs its config as checked at the sweep's start
    try:
        study = validate(cfg)
    except ConfigError as err:
        _fail(err)
    from pipeline.evaluation import capped_counts, capped_text
    from pipeline.executors import exit_with_parent
    from pipeline.orchestration import run_study
    from pipeline.store import ArtifactStore
    from reports import write_report

    exit_with_parent()  # a job in a launcher's worker process ends with the launcher
    hc = HydraConfig.get()
    store = ArtifactStore(study.store)
    run = run_study(study, store)
    path = write_report(run, Path(hc.runtime.output_dir) / study.report_name, overrides=list(hc.overrides.task))
    value = None
    if run.plugin is not None and run.plugin.console is not None:
        lines, value = run.plugin.console(run)
        for line in lines:
            print(f"{line}; artifacts in {store.root.resolve()}")
    if "evaluate" in run.artifacts:
        evaluate = run.artifacts["evaluate"].summary
        held = evaluate.get("held_out")
        capped = capped_counts(evaluate)
        print(
            f"maximum tolerable {study.disturbance.name}: {evaluate['h_mean']:.4g} {evaluate['unit']} "
            f"({run.gains_stage} gains)"
            + (
                f"; on {len(held['patterns'])} held-out patterns {held['h_mean']:.4g} +- {held['h_std']:.2g}"
                if held
                else ""
            )
            + (f" (lower bounds: no fall up to evaluation.max_magnitude on {capped_text(capped)})" if capped else "")
            + f"; artifacts in {store.root.resolve()}"
        )
        value = float(evaluate["h_mean"]) if value is None else value
    print(f"report: {path}")
    return value


def _terminated(signum, frame) -> None:
    """SIGTERM (a scheduler's or a user's kill) ends the run like Ctrl-C: the stages' ``finally`` and ``with``
    blocks shut the worker pools down (without this their processes outlive the run, ~350 MB each for the
    walker); finished artifacts stay in the store, a half-written one never lands (the store writes atomically)."""
    raise SystemExit(128 + signum)


def main() -> None:
    import signal

    try:
        check_overrides([a for a in sys.argv[1:] if not a.startswith("-")])
    except ConfigError as err:
        _fail(err)
    signal.signal(signal.SIGTERM, _terminated)
    try:
        app()
    except KeyboardInterrupt:  # Ctrl-C: the same clean-up as SIGTERM's, and a word instead of a traceback
        print(
            "interrupted: the stages finished so far are in the store (CMA-ES up to its last whole generation); "
            "the same command resumes from them",
            file=sys.stderr,
        )
        sys.exit(130)


if __name__ == "__main__":
    main()
