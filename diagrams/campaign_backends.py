"""Where a campaign's runs execute: the executor seam of :mod:`diagrams.campaign`.

The runner submits ``run_function(run)`` jobs to a ``concurrent.futures.Executor`` and
waits on the returned ``concurrent.futures.Future`` objects; a :class:`Backend` says how
many runs may be in flight, makes the executor, and knows how to stop its workers. The
runner's code path (streaming CSV, ordering, Ctrl+C, SIGTERM) is the same for every
backend:

- :class:`LocalPool` (default): ``workers`` spawned processes
  (``ProcessPoolExecutor``, ``spawn`` start method; no dependency). A dying worker breaks
  the pool: the runs lost with it are rerun one by one in fresh processes.
- :class:`DaskCluster`: a Dask distributed cluster, ``local[:N]`` (a ``LocalCluster`` of
  ``N`` single-threaded worker processes on 127.0.0.1, closed at the end) or the address
  of a running scheduler (``tcp://host:port``; its workers are not ours and are left
  running). Needs the ``campaigns`` extra; each worker machine needs this package
  installed at the same version (the job is ``diagrams.campaign_worker.run_campaign_row``,
  sent by reference).
- :class:`GivenExecutor`: any ``concurrent.futures.Executor`` the caller made and owns.
"""

from __future__ import annotations

import abc
import logging
import multiprocessing
import signal
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from distributed import Client, LocalCluster, WorkerPlugin

from diagrams.campaign_worker import prepare_worker
from models.config.campaign import CampaignError

#: How long to wait for a remote scheduler and its first worker [s].
CONNECT_TIMEOUT_S = 30.0


class Backend(abc.ABC):
    """What the runner needs of an executor: ``slots`` (runs in flight at most, reported
    as the campaign's workers), ``new_executor(size)``, ``lost`` (exception types of a
    future meaning its worker died, the run's fate unknown), ``restartable`` (whether a
    broken executor can be replaced), ``shutdown(executor)`` after the last run,
    ``terminate(executor)`` to stop the workers now (SIGTERM), ``close()``."""

    name = "executor"
    slots = 1
    lost: tuple = ()
    restartable = False

    @abc.abstractmethod
    def new_executor(self, size: int | None = None) -> Executor:
        """A fresh executor with ``size`` workers (``None``: the backend's own)."""

    def shutdown(self, executor: Executor) -> None:
        executor.shutdown(wait=True, cancel_futures=True)

    def terminate(self, executor: Executor) -> None:
        executor.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        """Release what the backend holds (a local pool holds nothing between runs)."""
        return None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalPool(Backend):
    """``workers`` spawned worker processes on this machine."""

    name = "local pool"
    lost = (BrokenProcessPool,)
    restartable = True

    def __init__(self, workers: int):
        if workers < 1:
            raise CampaignError(f"workers = {workers} must be ≥ 1")
        self.slots = int(workers)
        self._context = multiprocessing.get_context("spawn")

    def new_executor(self, size: int | None = None) -> Executor:
        return ProcessPoolExecutor(max_workers=size or self.slots, mp_context=self._context,
                                   initializer=prepare_worker)

    def terminate(self, executor: Executor) -> None:
        """Kill the worker processes now (their runs are abandoned), then reap them.
        (``ProcessPoolExecutor`` has no public way before Python 3.14.)"""
        processes = list(getattr(executor, "_processes", {}).values())
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5.0)
            if process.is_alive():
                process.kill()
                process.join()
        executor.shutdown(wait=False, cancel_futures=True)


class GivenExecutor(Backend):
    """An executor made (and closed) by the caller, ``slots`` runs in flight."""

    def __init__(self, executor: Executor, slots: int):
        self.executor, self.slots = executor, int(slots)

    def new_executor(self, size: int | None = None) -> Executor:
        return self.executor

    def shutdown(self, executor: Executor) -> None:
        pass  # the caller's

    def terminate(self, executor: Executor) -> None:
        pass  # the caller's: its futures are abandoned


class IgnoreInterrupts(WorkerPlugin):
    """Our ``LocalCluster``'s workers ignore SIGINT, as the local pool's do: a Ctrl+C in
    the terminal reaches the whole process group, and the campaign (not each worker)
    decides to let the runs in progress finish. Installed on every worker, also one the
    nanny restarts (``setup`` runs in the worker process's main thread)."""

    name = "singularity-crossing-ignore-interrupts"

    def setup(self, worker):
        signal.signal(signal.SIGINT, signal.SIG_IGN)


#: The loggers whose messages about connections closing a deliberate stop makes noise:
#: Dask's (scheduler, client, nanny, worker heartbeats) and its event loop's.
DASK_LOGGERS = ("distributed", "tornado")


def quiet_dask_logs() -> None:
    """Silence :data:`DASK_LOGGERS` in this process (below CRITICAL): a SIGTERM stops our
    cluster with runs in flight, and its processes then report each connection the stop
    closes, with tracebacks, although nothing failed."""
    for name in DASK_LOGGERS:
        logging.getLogger(name).setLevel(logging.CRITICAL)


class DaskCluster(Backend):
    """A Dask distributed cluster: ``scheduler`` is ``local`` or ``local:N`` (a
    ``LocalCluster`` of ``N`` worker processes, default ``workers``) or a scheduler
    address (``tcp://host:port``). ``slots``: the cluster's worker threads."""

    name = "dask"

    def __init__(self, scheduler: str, *, workers: int = 1):
        self.scheduler, self.cluster = scheduler, None
        if scheduler == "local" or scheduler.startswith("local:"):
            count = scheduler.partition(":")[2]
            try:
                size = int(count) if count else int(workers)
            except ValueError:
                raise CampaignError(f"--scheduler {scheduler}: N of local:N must be an "
                                    "integer") from None
            if size < 1:
                raise CampaignError(f"--scheduler {scheduler}: N must be ≥ 1")
            self.cluster = LocalCluster(n_workers=size, threads_per_worker=1, processes=True,
                                        host="127.0.0.1", dashboard_address=None)
            self.client = Client(self.cluster)
            self.client.register_plugin(IgnoreInterrupts())
        elif "://" in scheduler:
            try:
                self.client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
                self.client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as error:
                raise CampaignError(f"--scheduler {scheduler}: cannot reach a scheduler "
                                    f"with a worker ({type(error).__name__}: {error})"
                                    ) from None
        else:
            raise CampaignError(f"--scheduler {scheduler!r} must be local, local:N or a "
                                "scheduler address such as tcp://host:8786")
        self.slots = max(1, sum(self.client.nthreads().values()))

    def new_executor(self, size: int | None = None) -> Executor:
        return self.client.get_executor(pure=False)

    def shutdown(self, executor: Executor) -> None:
        executor.shutdown(wait=True)

    def terminate(self, executor: Executor) -> None:
        if self.cluster is not None:  # our own cluster: its processes go quiet, then end
            try:
                self.client.run(quiet_dask_logs)
            except Exception:  # a worker already gone: it has nothing left to report
                pass
            quiet_dask_logs()
        executor.shutdown(wait=False)  # cancels the runs in flight
        self.close()  # our LocalCluster's worker processes end with it

    def close(self) -> None:
        client, cluster = getattr(self, "client", None), self.cluster
        self.cluster = None
        if client is not None and client.status not in ("closed", "closing"):
            client.close()
        if cluster is not None:
            cluster.close()
