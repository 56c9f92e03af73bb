"""Hydra callbacks: every job leaves ``summary.json``; a multirun leaves ``<sweep dir>/index.html``.

Registered in ``conf/config.yaml`` under ``hydra.callbacks``. ``SweepIndex``

- on job start writes the job's ``summary.json`` with status ``running`` (a job that is
  killed stays visible as such);
- on job end rewrites it with the status, the return value, the key results and artifact
  keys (read back from the artifact store, nothing is recomputed) or the error, and in a
  multirun rewrites the sweep's index under a file lock, so the index is complete even
  when a failed job stops Hydra before ``on_multirun_end``;
- on multirun end writes the index once more and prints ``sweep index: <path>``.

A problem in a callback is logged and never fails the job or the sweep. ``ValidateSweep`` is the
exception: on multirun start it composes every job's config as the launcher will and validates each, so a
sweep with one bad job exits (status 2, naming the job and the key) before any job runs, instead of after
the jobs before it (hours, for the walker's tables). It then keeps each job's checked config in the sweep
folder (``<sweep dir>/.legsim/jobs/<num>.yaml``), and each job runs that config
(``run_checked_config``): Hydra composes a job from ``conf/`` only when the job starts, so without it a
YAML edited while a sweep runs would reach the later jobs, unchecked.
"""

from __future__ import annotations

import logging
import shutil
import time
from pathlib import Path
from typing import Any

from hydra.core.utils import JobReturn, JobStatus
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf, open_dict

from pipeline.runs import CHECKED_DIR, error_record, write_summary
from pipeline.store import ArtifactStore, atomic_write_bytes

log = logging.getLogger("pipeline.callbacks")


class _ReadOnlyStore(ArtifactStore):
    """An artifact store that only reads: ``run_study`` over it rebuilds a finished run's artifacts."""

    def get_or_compute(self, stage, key, config, upstream, compute):
        if not self.exists(stage, key):
            raise LookupError(f"{stage} artifact {key} is not in the store {self.root}")
        return self.read(stage, key)


def finished_run(task_cfg: DictConfig):
    """The ``StudyRun`` a finished job produced, read from the store (raises if an artifact is missing)."""
    from pipeline.schema import validate
    from pipeline.orchestration import run_study

    study = validate(task_cfg)
    quiet = logging.getLogger("pipeline")
    was = quiet.disabled
    quiet.disabled = True  # its "cached artifact" lines would read as if the job had run again
    try:
        return run_study(study, _ReadOnlyStore(study.store))
    finally:
        quiet.disabled = was


def _stamp(t: float | None = None) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t))


def _sel(cfg: DictConfig, key: str, default: Any = None) -> Any:
    return OmegaConf.select(cfg, key, default=default)


class SweepIndex(Callback):
    """Job summaries (``summary.json``) and the sweep index (``index.html``); see the module docstring."""

    def __init__(self, lock_name: str = ".index.lock") -> None:
        self.lock_name = lock_name
        self._started: dict[str, float] = {}

    # ---- helpers -----------------------------------------------------------------------------
    @staticmethod
    def _job(config: DictConfig) -> dict[str, Any]:
        return {
            "num": _sel(config, "hydra.job.num"),
            "id": _sel(config, "hydra.job.id"),
            "name": _sel(config, "hydra.job.name"),
            "overrides": [str(o) for o in (_sel(config, "hydra.overrides.task") or [])],
        }

    @staticmethod
    def _files(config: DictConfig, run_dir: Path) -> dict[str, str | None]:
        report = str(_sel(config, "report_name", "report.html"))
        log_name = f"{_sel(config, 'hydra.job.name', '')}.log"
        return {
            "report": report if (run_dir / report).is_file() else None,
            "log": log_name if (run_dir / log_name).is_file() else None,
        }

    @staticmethod
    def _sweep_dir(config: DictConfig) -> Path | None:
        if _sel(config, "hydra.mode") != RunMode.MULTIRUN:
            return None
        d = _sel(config, "hydra.sweep.dir")
        return Path(str(d)) if d is not None else None

    def _write_index(self, sweep_dir: Path) -> Path:
        from filelock import FileLock

        from reports.sweep_index import write_index

        sweep_dir.mkdir(parents=True, exist_ok=True)
        with FileLock(str(sweep_dir / self.lock_name)):
            return write_index(sweep_dir)

    # ---- Hydra hooks -------------------------------------------------------------------------
    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            run_dir = Path(str(_sel(config, "hydra.runtime.output_dir")))
            self._started[str(run_dir)] = time.time()
            write_summary(
                run_dir,
                {
                    "status": "running",
                    "job": self._job(config),
                    "return_value": None,
                    "started": _stamp(),
                    "report": None,
                    "log": None,
                    "results": None,
                    "error": None,
                },
            )
        except Exception:  # never fail a job for its summary
            log.warning("could not write the job summary", exc_info=True)

    def on_job_end(self, config: DictConfig, job_return: JobReturn, **kwargs: Any) -> None:
        try:
            run_dir = Path(str(_sel(config, "hydra.runtime.output_dir")))
            t0 = self._started.pop(str(run_dir), None)
            summary: dict[str, Any] = {
                "status": None,
                "job": self._job(config),
                "return_value": None,
                "results": None,
                "error": None,
                "started": _stamp(t0) if t0 else None,
                "ended": _stamp(),
                "wall_time_s": time.time() - t0 if t0 else None,
            }
            if job_return.status == JobStatus.COMPLETED:
                summary["status"] = "completed"
                summary["return_value"] = job_return.return_value
                try:
                    from reports.sweep_index import run_results

                    summary["results"] = run_results(finished_run(job_return.cfg))
                except Exception as err:  # the job ran, but its results cannot be read back
                    log.warning("job %s: results not readable from the store", summary["job"]["num"], exc_info=True)
                    summary["error"] = error_record(err)
            else:
                summary["status"] = "failed"
                err = job_return._return_value  # the exception (``return_value`` would raise it)
                summary["error"] = (
                    error_record(err)
                    if isinstance(err, BaseException)
                    else {"type": "unknown", "message": repr(err), "traceback": ""}
                )
            summary.update(self._files(config, run_dir))
            write_summary(run_dir, summary)
        except Exception:
            log.warning("could not write the job summary", exc_info=True)
            return
        try:
            sweep_dir = self._sweep_dir(config)
            if sweep_dir is not None:
                self._write_index(sweep_dir)
        except Exception:
            log.warning("could not update the sweep index", exc_info=True)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            sweep_dir = self._sweep_dir(config) or Path(str(_sel(config, "hydra.sweep.dir")))
            path = self._write_index(sweep_dir)
        except Exception:
            log.warning("could not write the sweep index", exc_info=True)
            return
        print(f"sweep index: {path.resolve()}")


BASIC_SWEEPER = "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"


def sweep_jobs(config: DictConfig, loader) -> list[list[str]]:
    """The overrides of each job of the multirun ``config`` (the master config, with its hydra node), expanded as
    Hydra's basic sweeper expands them (``BasicSweeper.sweep``: its ``hydra.sweeper.params``, an experiment
    preset's, then the command line's, a later value of a key replacing an earlier one)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    given = _sel(config, "hydra.sweeper.params")
    params = [f"{k}={v}" for k, v in (OmegaConf.to_container(given) if given is not None else {}).items()]
    task = OmegaConf.to_container(config.hydra.overrides.task, resolve=False)
    overrides = OverridesParser.create(config_loader=loader).parse_overrides(params + list(task))
    return [job for batch in BasicSweeper.split_arguments(overrides, None) for job in batch]


class ValidateSweep(Callback):
    """Before a multirun's first job: every job's config, composed as its launcher will compose it, validated by
    ``pipeline.schema.validate``; the first bad one ends the sweep with its job number, overrides and the
    schema's message (exit status 2, as a single run's bad config does). When all are good, each is written to
    ``<sweep dir>/.legsim/jobs/<num>.yaml`` with its overrides, for the job to run (``run_checked_config``).
    Another sweeper than Hydra's basic one (which expands its jobs as it goes) is left to check each job as it
    starts, and its jobs compose from ``conf/`` as Hydra does. Hydra's basic sweeper composes each job once more
    before launching it (``validate_batch_is_legal``, without our schema), so each job is composed twice (this
    check: about 2 s for a sweep of 20 jobs)."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        import sys

        from hydra.core.global_hydra import GlobalHydra

        from pipeline.schema import validate
        from plants import ConfigError

        checked_dir = Path(str(config.hydra.sweep.dir)) / CHECKED_DIR
        if checked_dir.exists():  # an earlier sweep's, in a sweep folder given again
            shutil.rmtree(checked_dir)
        if _sel(config, "hydra.sweeper._target_") != BASIC_SWEEPER:
            return
        t0 = time.perf_counter()
        loader = GlobalHydra.instance().config_loader()
        jobs = sweep_jobs(config, loader)
        checked = []
        for num, overrides in enumerate(jobs):
            cfg = loader.load_sweep_config(master_config=config, sweep_overrides=list(overrides))
            with open_dict(cfg):
                cfg.pop("hydra", None)
            try:
                validate(cfg)
            except ConfigError as err:
                print(
                    f"config error in sweep job {num} ({' '.join(overrides)}): {err}\n"
                    f"no job was run (the {len(jobs)} jobs' configs are checked before the first starts)",
                    file=sys.stderr,
                )
                raise SystemExit(2) from None  # not an Exception: Hydra's callback runner lets it end the sweep
            checked.append((list(overrides), cfg))
        for num, (overrides, cfg) in enumerate(checked):  # only once all are good: a bad sweep leaves no folder
            record = OmegaConf.create({"overrides": overrides, "config": OmegaConf.to_container(cfg, resolve=False)})
            atomic_write_bytes(checked_dir / f"{num}.yaml", OmegaConf.to_yaml(record).encode("utf-8"))
        log.info("checked the configs of the sweep's %d jobs in %.1f s", len(jobs), time.perf_counter() - t0)


_ABSENT = object()


def _leaves(node: Any, prefix: str = "") -> dict[str, Any]:
    """A nested container's leaves by dotted key (lists are leaves)."""
    if isinstance(node, dict) and node:
        return {k: v for key, sub in node.items() for k, v in _leaves(sub, f"{prefix}{key}.").items()}
    return {prefix[:-1]: node}


def run_checked_config(cfg: DictConfig) -> list[str]:
    """In a sweep's job, make ``cfg`` (the task config, in place, so Hydra's job record holds it too) the config
    ``ValidateSweep`` checked for this job when the sweep started; returns the dotted keys where the config
    composed now differed (``conf/`` edited since), empty when it did not or when there is no checked config (a
    single run, another sweeper). A checked config whose overrides are not this job's (another sweep has since
    used the same sweep folder) is not used, and a warning says so."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    hc = HydraConfig.get()
    if hc.mode != RunMode.MULTIRUN or hc.job.get("num") is None:
        return []
    path = Path(str(hc.sweep.dir)) / CHECKED_DIR / f"{hc.job.num}.yaml"
    if not path.is_file():
        return []
    record = OmegaConf.load(path)
    overrides = [str(o) for o in hc.overrides.task]
    if [str(o) for o in record.overrides] != overrides:
        log.warning(
            "job %s: %s was checked for the overrides %s, not this job's %s; running the config composed now",
            hc.job.num,
            path,
            list(record.overrides),
            overrides,
        )
        return []
    now = _leaves(OmegaConf.to_container(cfg, resolve=False))
    then = _leaves(OmegaConf.to_container(record.config, resolve=False))
    changed = sorted(k for k in now.keys() | then.keys() if now.get(k, _ABSENT) != then.get(k, _ABSENT))
    if not changed:
        return []
    with open_dict(cfg):
        for key in list(cfg.keys()):
            cfg.pop(key)
        for key, value in record.config.items():
            cfg[key] = value
    log.warning(
        "job %s: conf/ has changed since the sweep started (%s); this job runs the config checked then (%s)",
        hc.job.num,
        ", ".join(changed),
        path,
    )
    if hc.output_subdir is not None:  # Hydra's record of the job's config: what it ran
        atomic_write_bytes(
            Path(hc.runtime.output_dir) / str(hc.output_subdir) / "config.yaml", OmegaConf.to_yaml(cfg).encode("utf-8")
        )
    return changed
