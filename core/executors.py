"""Where an ablation's runs execute: a local process pool or Ray, behind one interface.

The sweep (:func:`manipipe.core.ablation.run_ablation`) keeps at most :attr:`CellExecutor.slots`
runs in flight, submits the next when one finishes and records each outcome; the executors differ
only in how a run is submitted and how its end is seen:

- :class:`LocalExecutor`: one fresh process per run (``spawn``: the engines are not thread-safe and
  a run's simulator and torch state die with it). A process that dies without an outcome (killed by a
  signal, out of memory) is a failed run naming the signal.
- :class:`RayExecutor`: each run a Ray task (``num_cpus=1``, no retries) on a local Ray started
  with ``slots`` CPUs (its workers not niced) or on the cluster at ``address`` (``auto`` joins the
  one this machine is part of). A worker that dies is a failed run with Ray's reason. The run
  directories are written by the workers, so on a cluster of several machines the ablation
  directory must be on a filesystem every node mounts.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Sequence
from multiprocessing.connection import Connection, wait
from typing import Any, Protocol

from .errors import InputError

EXECUTORS = ("local", "ray")


class CellExecutor(Protocol):
    """Runs :class:`~manipipe.core.ablation.CellJob` s and reports each one's outcome."""

    slots: int
    """How many runs the sweep keeps in flight."""

    def submit(self, job: Any) -> Any:
        """Start ``job``; returns a handle for :meth:`wait`."""

    def wait(self, handles: Sequence[Any], timeout: float) -> list[tuple[Any, dict[str, Any]]]:
        """The handles among ``handles`` that finished (within ``timeout`` seconds), each with its outcome."""

    def cancel(self, handles: Sequence[Any]) -> None:
        """Stop the runs of ``handles`` (an interrupted sweep)."""

    def close(self) -> None:
        """Release the workers."""


def _signal_name(code: int) -> str:
    try:
        return signal.Signals(code).name
    except ValueError:
        return f"signal {code}"


def _local_worker(job: Any, connection: Connection) -> None:
    """The body of a local worker process: run the job, send its outcome back."""
    from .ablation import run_cell

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep's process stops its workers itself
    connection.send(run_cell(job))
    connection.close()


class LocalExecutor:
    """One spawned process per run, at most ``slots`` at once."""

    def __init__(self, slots: int) -> None:
        self.slots = slots
        self._context = multiprocessing.get_context("spawn")
        self._processes: dict[int, tuple[Any, Connection]] = {}
        self._next = 0

    def submit(self, job: Any) -> int:
        """Start a process for ``job``; the handle is a number."""
        receive, send = self._context.Pipe(duplex=False)
        process = self._context.Process(target=_local_worker, args=(job, send), name=f"manipipe-{job.key}")
        process.start()
        send.close()
        handle = self._next
        self._next += 1
        self._processes[handle] = (process, receive)
        return handle

    def wait(self, handles: Sequence[int], timeout: float) -> list[tuple[int, dict[str, Any]]]:
        """Finished runs: an outcome sent back, or the process gone without one (a failed run)."""
        watched: dict[Any, int] = {self._processes[h][1]: h for h in handles}
        watched.update({self._processes[h][0].sentinel: h for h in handles})
        ready = wait(list(watched), timeout=timeout)
        finished: list[tuple[int, dict[str, Any]]] = []
        for handle in dict.fromkeys(watched[item] for item in ready):
            process, receive = self._processes[handle]
            outcome: dict[str, Any] | None = None
            if receive.poll():
                try:
                    outcome = receive.recv()
                except (EOFError, OSError):
                    outcome = None
            process.join(timeout=None if outcome is not None else 5.0)
            if outcome is None:
                if process.is_alive():
                    continue
                code = process.exitcode
                reason = (f"worker process killed by {_signal_name(-code)}" if code is not None and code < 0
                          else f"worker process exited with code {code} without a result")
                outcome = {"status": "failed", "reason": reason, "summary": None, "wall_time_s": None}
            receive.close()
            del self._processes[handle]
            finished.append((handle, outcome))
        return finished

    def cancel(self, handles: Sequence[int]) -> None:
        """Terminate the processes of ``handles`` and wait for them."""
        for handle in handles:
            process, receive = self._processes.pop(handle)
            process.terminate()
            process.join(timeout=10.0)
            if process.is_alive():
                process.kill()
                process.join()
            receive.close()

    def close(self) -> None:
        """Stop whatever is still running."""
        self.cancel(list(self._processes))


class RayExecutor:
    """Each run a Ray task with one CPU and no retries."""

    def __init__(self, slots: int | None, address: str | None) -> None:
        try:
            import ray
        except ImportError:
            raise InputError("--executor ray needs Ray: pip install 'manipipe[ray]'") from None
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                       "configure_logging": False}
            if address is not None:
                ray.init(address=address, **options)
            else:
                # Ray nices its workers to 15; a local Ray's runs get the local pool's priority instead, so the
                # two executors share a busy machine alike (a RAY_worker_niceness the user set is kept).
                os.environ.setdefault("RAY_worker_niceness", "0")
                ray.init(num_cpus=slots or os.cpu_count() or 1, **options)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.slots = slots or cpus
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)

    def submit(self, job: Any) -> Any:
        """Submit ``job`` as a Ray task; the handle is its object reference."""
        return self._remote.remote(job)

    def wait(self, handles: Sequence[Any], timeout: float) -> list[tuple[Any, dict[str, Any]]]:
        """Finished tasks with their outcomes; a task Ray reports as failed is a failed run with Ray's reason."""
        ready, _ = self._ray.wait(list(handles), num_returns=len(handles), timeout=timeout)
        finished = []
        for handle in ready:
            try:
                outcome = self._ray.get(handle)
            except self._ray.exceptions.RayError as error:
                text = str(error).strip().splitlines()
                reason = f"{type(error).__name__}: {text[0] if text else ''}".strip().rstrip(":")
                outcome = {"status": "failed", "reason": reason, "summary": None, "wall_time_s": None}
            finished.append((handle, outcome))
        return finished

    def cancel(self, handles: Sequence[Any]) -> None:
        """Cancel the tasks of ``handles`` (their workers are killed)."""
        for handle in handles:
            self._ray.cancel(handle, force=True)

    def close(self) -> None:
        """Shut down the Ray this executor started (a joined cluster is left running)."""
        if self._started:
            self._ray.shutdown()


def _ray_task(job: Any) -> dict[str, Any]:
    """The body of a Ray task: the same :func:`~manipipe.core.ablation.run_cell` a local worker runs."""
    from .ablation import run_cell

    return run_cell(job)


def make_executor(name: str, *, workers: int | None, address: str | None) -> CellExecutor:
    """The executor ``name`` with ``workers`` slots (default: this machine's cores, or the Ray cluster's CPUs).

    Raises:
        InputError: an unknown name, a non-positive worker count, ``address`` without Ray, Ray not installed.
    """
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    if name == "local":
        if address is not None:
            raise InputError("--address joins a Ray cluster: use it with --executor ray")
        return LocalExecutor(workers or os.cpu_count() or 1)
    if name == "ray":
        return RayExecutor(workers, address)
    raise InputError(f"unknown executor {name!r}; executors: {', '.join(EXECUTORS)}")
