"""Where the evaluations of a CMA-ES generation (or a study's trials) run: in process, in local worker
processes, or on a Dask cluster. Every executor maps a module-level function ``fn(spec, task)`` over
tasks and returns the results in task order, so the result does not depend on where they ran.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
from collections.abc import Callable

from plants import make_robot
from plants.engines import make_step_map

log = logging.getLogger(__name__)

_WORKER_CACHE: dict = {}


def worker_step_map(spec):
    """The step map a worker evaluates ``spec`` (an ``EvaluationSpec``-like record: robot, robot_params, engine,
    engine_settings) on: built on the first task and kept for the next ones of the same model."""
    key = (spec.robot, repr(sorted(spec.robot_params.items())), spec.engine, repr(sorted(spec.engine_settings.items())))
    if key not in _WORKER_CACHE:
        _WORKER_CACHE.clear()
        _WORKER_CACHE[key] = make_step_map(
            make_robot(spec.robot, spec.robot_params), spec.engine, **spec.engine_settings
        )
    return _WORKER_CACHE[key]


_WATCHING_PARENT: list[int] = []  # the parent pid this process watches (one watcher, however often it is asked)


def exit_with_parent(poll_s: float = 1.0) -> bool:
    """In a process started by a process pool (``multiprocessing.parent_process()`` is set: loky's CMA-ES workers,
    a Hydra joblib launcher's jobs), end this process when its parent dies: a parent killed outright (SIGKILL, the
    out-of-memory killer, a scheduler's last resort) runs no clean-up, and its pool's workers would otherwise wait
    for work forever (348 MB each for the walker). A daemon thread polls the parent's pid every ``poll_s`` (the
    compiled bouts release the GIL). Returns whether it is watching (not in a top-level process, whose parent, a
    shell, may end on purpose, as under ``nohup``). A launcher worker that runs several jobs starts one watcher.

    The parent's pid is the one the pool gave this process when it started it, not ``os.getppid()`` now: a parent
    killed while its worker is still starting up (importing, before the pool's initializer runs this) has already
    left the worker to another parent (init, or a subreaper), and watching that one would keep the worker forever
    (seen on a loaded machine)."""
    import multiprocessing

    started_by = multiprocessing.parent_process()
    if started_by is None:
        return False
    if _WATCHING_PARENT:
        return True
    parent = started_by.pid
    _WATCHING_PARENT.append(parent)

    def watch():
        while os.getppid() == parent:
            time.sleep(poll_s)
        print(f"legsim: process {os.getpid()}'s parent {parent} has gone; exiting", file=sys.stderr, flush=True)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
    return True


class LocalExecutor:
    """Maps ``fn`` over a generation's tasks: in process (workers = 1) or in worker processes.

    A worker that dies mid-generation costs a re-run of the generation's evaluations on a
    fresh pool (up to ``retries`` times), not the optimization.
    """

    def __init__(self, spec, workers: int, retries: int = 2, fn: Callable = None):
        self.spec, self.workers, self.retries = spec, workers, retries
        self.fn = fn  # a module-level function (spec, task) -> result
        self._pool = None

    def _start(self):
        # loky (joblib's process pool): fresh interpreters, so nothing Drake-owned crosses a
        # fork, and it nests inside Hydra's joblib launcher, where multiprocessing's spawn
        # context cannot start children. Each worker builds one step map and keeps it.
        from joblib.externals.loky import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=exit_with_parent)

    def map(self, candidates: list) -> list:
        if self.workers == 1:
            return [self.fn(self.spec, c) for c in candidates]
        from concurrent.futures.process import BrokenProcessPool

        from joblib.externals.loky.process_executor import TerminatedWorkerError

        for attempt in range(self.retries + 1):
            if self._pool is None:
                self._start()
            try:
                # submit and wait, not Executor.map: map cancels the pending futures when the wait is interrupted
                # (Ctrl-C, SIGTERM's SystemExit), and loky's (3.6.0, in joblib 1.6.0) shutdown(kill_workers=True)
                # then dies setting an exception on a cancelled future (InvalidStateError) before it kills the
                # workers, so the exiting run hung joining them
                futures = [self._pool.submit(self.fn, self.spec, c) for c in candidates]
                return [f.result() for f in futures]
            except (TerminatedWorkerError, BrokenProcessPool) as err:
                log.warning("a CMA-ES worker died (%s); re-running the generation's evaluations", type(err).__name__)
                self._pool.shutdown(wait=False, kill_workers=True)
                self._pool = None
                if attempt == self.retries:
                    raise

    def close(self, interrupted: bool = False):
        """Shut the pool down and kill its workers. ``interrupted``: the run is ending on Ctrl-C or SIGTERM, and
        loky's manager thread may then race the kill (loky 3.6.0: ``KeyError`` on a work item the shutdown has just
        dropped, seen once in CI); its traceback is logged at debug level instead of printed, so an
        interrupted run ends on the resume message alone."""
        if self._pool is None:
            return
        hook = threading.excepthook
        if interrupted:
            threading.excepthook = _quiet_loky_manager(hook)
        try:
            self._pool.shutdown(wait=True, kill_workers=True)
        finally:
            threading.excepthook = hook
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(interrupted=exc_type is not None and issubclass(exc_type, (KeyboardInterrupt, SystemExit)))


def _quiet_loky_manager(hook):
    """A ``threading.excepthook`` that logs, at debug level, an exception ending loky's executor manager thread and
    passes any other thread's to ``hook``."""

    def quiet(args):
        if args.thread is not None and args.thread.name == "ExecutorManagerThread":
            log.debug(
                "loky's manager thread ended on %s during an interrupted shutdown",
                args.exc_type.__name__,
                exc_info=(args.exc_type, args.exc_value, args.exc_traceback),
            )
            return
        hook(args)

    return quiet


class DaskExecutor(LocalExecutor):
    """Evaluations as tasks on a Dask distributed cluster (``address``) or a LocalCluster.

    The evaluation spec is sent once, as the result of a task (``_spec_task``) every evaluation depends on; each
    worker process builds the compiled step map on its first task and keeps it (``_WORKER_CACHE``). A task whose
    worker dies is re-run by the scheduler (``retries``). Scattered data dies with the workers holding it ("Removing
    worker ...
    caused the cluster to lose scattered data, which can't be recovered"), and
    ``scatter(broadcast=True)`` reaches only the workers already running, so a LocalCluster's second worker can start
    without it. A task's result is computed again instead. Results come back in candidate order, so a run equals
    ``LocalExecutor``'s for the same seed.
    """

    def __init__(
        self,
        spec,
        address: str | None = None,
        n_workers: int = 2,
        threads_per_worker: int = 1,
        retries: int = 2,
        fn: Callable = None,
    ):
        from dask.distributed import Client, LocalCluster

        self.spec, self.retries, self._cluster = spec, retries, None
        self.fn = fn
        if address:
            self.client = Client(address)
        else:
            self._cluster = LocalCluster(
                n_workers=n_workers, threads_per_worker=threads_per_worker, processes=True, dashboard_address=None
            )
            self.client = Client(self._cluster)
        self._spec_future = self.client.submit(_spec_task, spec, pure=False)

    def map(self, candidates: list) -> list:
        futures = self.client.map(
            self.fn, [self._spec_future] * len(candidates), candidates, retries=self.retries, pure=False
        )
        return self.client.gather(futures)

    def close(self, interrupted: bool = False):
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _spec_task(spec):
    """The evaluation spec as a task result, which the Dask scheduler recomputes if every worker holding it dies."""
    return spec


def make_executor(spec, cfg, fn: Callable) -> LocalExecutor:
    """The executor named by the ``executor`` config group, mapping ``fn`` over tasks."""
    if cfg.name == "dask":
        return DaskExecutor(spec, cfg.address, cfg.n_workers, cfg.threads_per_worker, cfg.retries, fn=fn)
    return LocalExecutor(spec, cfg.workers, cfg.retries, fn=fn)
