"""Where an ablation's runs execute: a local process pool or Ray, behind one interface.

The sweep (:func:`manipipe.core.ablation.run_ablation`) keeps at most :attr:`CellExecutor.slots`
runs in flight, submits the next when one finishes and records each outcome; the executors differ
only in how a run is submitted and how its end is seen:

- :class:`LocalExecutor`: one fresh process per run (``spawn``: the engines are not thread-safe and
  a run's simulator and torch state die with it). A process that dies without an outcome (killed by a
  signal, out of memory) is a failed run naming the signal. A worker ends with the sweep's process,
  even a SIGKILLed one (:func:`die_with_parent`); a cancelled one stops through Python's own exit.
- :class:`RayExecutor`: each run a Ray task (``num_cpus=1``, no retries) on a local Ray started
  with ``slots`` CPUs (its workers not niced; Ray ends its processes with the sweep's) or on the
  cluster at ``address`` (``auto``: ``RAY_ADDRESS``, else the cluster ``ray start`` last recorded
  on this machine), which must answer within seconds (:func:`reachable_ray_address`: one line,
  exit 2, instead of Ray's minutes of retries). A worker that dies is a failed run with Ray's
  reason. The run directories are written by the workers, so on a cluster of several machines the
  ablation directory must be on a filesystem every node mounts.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from multiprocessing.connection import Connection, wait
from pathlib import Path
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


PR_SET_PDEATHSIG = 1
"""Linux ``prctl`` option: the signal this process gets when its parent ends."""

GRACE_S = 10.0
"""How long a cancelled run may take to stop at its episode's end (writing a checkpoint) before it stops at once."""


def die_with_parent(parent: int, *, kernel: bool = True) -> None:
    """End this process when the process ``parent`` ends, however it ends (SIGKILL included).

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (``kernel``; only where the parent's thread that started this
    process lives as long as the parent, as the sweep's main thread does); elsewhere, or without ``kernel``, a
    daemon thread that checks every half second whether this process's parent is still ``parent``.
    """
    if kernel and sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
                if os.getppid() != parent:  # it ended before the request was made
                    os.kill(os.getpid(), signal.SIGKILL)
                return
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="manipipe-parent-watch", daemon=True).start()


def _stop_at_once(signum: int, frame: Any) -> None:
    del signum, frame
    raise KeyboardInterrupt


def _local_worker(job: Any, connection: Connection, parent: int) -> None:
    """The body of a local worker process: run the job, send its outcome back.

    The process ends with the sweep's (even a SIGKILLed one); SIGINT is left to the sweep, which stops its
    workers itself with SIGTERM (a run stops at its episode's end, writing a checkpoint; a second one stops it
    at once), so the process always ends through Python's own exit and releases what it holds.
    """
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_at_once)
    from .ablation import run_cell

    try:
        outcome = run_cell(job)
    except KeyboardInterrupt:  # stopped outside a run (before it or after its outcome)
        return
    with contextlib.suppress(OSError):  # a cancelled run: the sweep no longer listens
        connection.send(outcome)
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
        process = self._context.Process(target=_local_worker, args=(job, send, os.getpid()),
                                        name=f"manipipe-{job.key}")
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
        """Stop the processes of ``handles`` and wait for them.

        SIGTERM: each run stops at its episode's end and writes a checkpoint; one still running after
        :data:`GRACE_S` gets a second SIGTERM (at once), and only one still there after that a SIGKILL. Each
        exits through Python's own exit, so nothing it held (a semaphore of a learner's replay) is left behind.
        """
        entries = [self._processes.pop(handle) for handle in handles]
        for attempt in range(3):
            running = [process for process, _ in entries if process.is_alive()]
            if not running:
                break
            for process in running:
                with contextlib.suppress(OSError):
                    process.kill() if attempt == 2 else process.terminate()
            deadline = time.monotonic() + GRACE_S
            for process in running:
                process.join(timeout=max(0.0, deadline - time.monotonic()) if attempt < 2 else None)
        for _, receive in entries:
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
        self._local = False
        self._reaper: Any = None
        if self._started:
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                       "configure_logging": False}
            if address is not None and address != "local":
                target = reachable_ray_address(address)
                try:
                    ray.init(address=target, **options)
                except (ConnectionError, TimeoutError, RuntimeError, ValueError) as error:
                    text = str(error).strip().splitlines()
                    raise InputError(f"--address {address}: cannot join the Ray cluster at {target} "
                                     f"({type(error).__name__}: {text[0] if text else ''})") from None
            else:
                # Ray nices its workers to 15; a local Ray's runs get the local pool's priority instead, so the
                # two executors share a busy machine alike (a RAY_worker_niceness the user set is kept).
                os.environ.setdefault("RAY_worker_niceness", "0")
                ray.init(num_cpus=slots or os.cpu_count() or 1, **options)
                self._local = True  # its workers watch their raylet; the reaper ends Ray's agents with us
                self._reaper = _start_reaper(_descendants(os.getpid()))
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.slots = slots or cpus
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)

    def submit(self, job: Any) -> Any:
        """Submit ``job`` as a Ray task; the handle is its object reference."""
        return self._remote.remote(job, self._local)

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
        if self._reaper is not None:  # a clean end: the reaper stands down
            import subprocess

            with contextlib.suppress(OSError, subprocess.TimeoutExpired):
                self._reaper.communicate(b"done", timeout=10)
            self._reaper = None


def _start_time(pid: int) -> str | None:
    """When process ``pid`` started (``/proc``'s clock ticks), to tell it from a later process with its number."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _descendants(pid: int) -> list[tuple[int, str]]:
    """The processes under ``pid`` with their start times (Linux ``/proc``; none elsewhere)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").glob("[0-9]*/stat") if Path("/proc/self/stat").exists() else []:
        try:
            parent = int(entry.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(parent, []).append(int(entry.parent.name))
    found, todo = [], list(children.get(pid, []))
    while todo:
        child = todo.pop()
        started = _start_time(child)
        if started is not None:
            found.append((child, started))
        todo.extend(children.get(child, []))
    return found


_REAPER = """
import os, signal, sys
signal.signal(signal.SIGINT, signal.SIG_IGN)
if sys.stdin.buffer.read():
    sys.exit(0)
for item in sys.argv[1:]:
    pid, started = item.split(":")
    try:
        with open(f"/proc/{pid}/stat") as stat:
            same = stat.read().rsplit(")", 1)[1].split()[19] == started
        if same:
            os.kill(int(pid), signal.SIGKILL)
    except (OSError, IndexError):
        pass
"""
"""The reaper's program: it waits for the sweep to end; an end without a word from it (a SIGKILL) kills the processes
of the local Ray it had started (Ray's agents outlive their raylet)."""


def _start_reaper(processes: Sequence[tuple[int, str]]) -> Any:
    """A process that kills ``processes`` (pid, start time) if this one dies without saying so (None: nothing)."""
    if not processes:
        return None
    import subprocess

    return subprocess.Popen([sys.executable, "-c", _REAPER, *[f"{pid}:{started}" for pid, started in processes]],
                            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


_WATCHED: list[int] = []
"""The parent a Ray worker process already watches (a worker runs many tasks)."""


def _ray_task(job: Any, local: bool = False) -> dict[str, Any]:
    """The body of a Ray task: the same :func:`~manipipe.core.ablation.run_cell` a local worker runs.

    On a local Ray (``local``) the worker process ends with its parent, the raylet, which ends with the sweep.
    """
    from .ablation import run_cell

    if local and not _WATCHED:
        _WATCHED.append(os.getppid())
        die_with_parent(_WATCHED[0], kernel=False)  # the raylet starts workers from threads that may end
    return run_cell(job)


RAY_PORT = 6379
"""The port of a Ray cluster's head (GCS) when an address names none."""


def _ray_address_file() -> Path:
    """The file where ``ray start`` records the address of this machine's latest cluster."""
    try:
        from ray._common.utils import get_ray_address_file

        return Path(get_ray_address_file(None))
    except (ImportError, AttributeError, TypeError):
        temp = os.environ.get("RAY_TMPDIR") or (os.environ.get("TMPDIR") if sys.platform.startswith("linux")
                                                 else None) or "/tmp"
        return Path(temp) / "ray" / "ray_current_cluster"


def reachable_ray_address(address: str, *, timeout: float = 3.0) -> str:
    """The Ray address ``address`` means, checked to answer a TCP connection within ``timeout`` seconds.

    ``auto`` resolves as Ray does: ``RAY_ADDRESS``, else the address the latest ``ray start`` on this
    machine recorded. A connection refused or unanswered is one line at once instead of Ray's retries.

    Raises:
        InputError: ``auto`` finds no cluster, the address is malformed, or nothing answers there.
    """
    given, source = address, ""
    if address == "auto":
        from_env = os.environ.get("RAY_ADDRESS", "").strip()
        if from_env and from_env != "auto":
            address, source = from_env, " (from RAY_ADDRESS)"
        else:
            file = _ray_address_file()
            try:
                address = file.read_text(encoding="utf-8").strip()
            except (OSError, UnicodeDecodeError):
                address = ""
            if not address:
                raise InputError("--address auto: no running Ray cluster found (RAY_ADDRESS is not set and no "
                                 f"`ray start` recorded one in {file}); start one with `ray start --head`, give its "
                                 "address, or leave out --address for a local Ray")
            source = f" (from {file})"
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, _, port_text = hostport.rpartition(":") if ":" in hostport else (hostport, "", str(RAY_PORT))
    host = host.strip("[]")
    if not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise InputError(f"--address {given}: {address!r}{source} is not a Ray address (HOST:PORT, or auto)")
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout):
            pass
    except OSError as error:
        reason = "no answer" if isinstance(error, TimeoutError) else (error.strerror or type(error).__name__)
        raise InputError(f"--address {given}: no Ray cluster answers at {host}:{port_text}{source} ({reason}); "
                         "start one with `ray start --head`, or leave out --address for a local Ray") from None
    return address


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
