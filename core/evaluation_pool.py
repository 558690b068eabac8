"""Evaluation episodes in worker processes: ``manipipe run SPEC --workers N``.

Each worker is a ``spawn`` process (as the ablation's: the engines are not fork-safe) that builds
the run's pipeline once from its resolved spec and then runs the episodes it is handed, one
:class:`~manipipe.core.protocols.EvaluationEpisode` at a time. The policies travel as their saved
state (:meth:`~manipipe.core.interfaces.GraspPolicy.save`, written again for every evaluation, so a
learner evaluated during training is shipped as it is at that count); a worker builds each policy
once, as the parent did (the spec's policy, or a baseline by name), and loads the newest state.

Every stream an episode draws from comes from its scenario and the policy's name, so an episode's
record is the same in any worker, in any order, as in the parent process: the numbers do not
depend on N (tested). What differs: episodes finish out of order, so ``metrics.jsonl`` holds each
episode's rows together, in the order episodes finished. A worker ends with the parent, even a
SIGKILLed one; one that dies (out of memory) stops the evaluation with a line naming it, and the
finished episodes stay in the run's evaluation checkpoint for ``--resume``.

Components must come from installed packages (entry points or the built-ins): a worker loads the
registry afresh, so a plugin registered only in the parent's memory is not there.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import InputError

if TYPE_CHECKING:
    from .episode import EpisodeResult
    from .interfaces import GraspPolicy
    from .pipeline import Pipeline
    from .protocols import EvaluationEpisode
    from .spec import ResolvedSpec

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
"""Thread-pool sizes a worker sets (unless the environment already does) to its share of the cores."""


@dataclass(frozen=True)
class ShippedPolicy:
    """A policy as a worker receives it: which one to build, and the file holding its state."""

    name: str
    main: bool
    """The spec's own policy (built with the spec's params) rather than a baseline built by name."""
    path: str
    version: int
    """Increases with every shipment: a worker loads the file again when it changes."""


@dataclass
class _Worker:
    pipeline: Pipeline
    policies: dict[str, tuple[int, GraspPolicy]] = field(default_factory=dict)

    def policy(self, shipped: ShippedPolicy) -> GraspPolicy:
        version, policy = self.policies.get(shipped.name, (-1, None))
        if policy is None:
            policy = self.pipeline.policy if shipped.main else self.pipeline.build_policy(shipped.name)
        if version != shipped.version:
            policy.load(shipped.path)
        self.policies[shipped.name] = (shipped.version, policy)
        return policy


_WORKER: _Worker | None = None


def _start_worker(resolved: ResolvedSpec, parent: int, threads: int) -> None:
    """A worker's set-up: ignore Ctrl-C (the parent handles it), end with the parent, build the pipeline."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from .executors import die_with_parent

    die_with_parent(parent, kernel=False)  # the pool's own threads start workers: watch the parent instead
    for variable in THREAD_VARIABLES:
        os.environ.setdefault(variable, str(threads))
    from .pipeline import Pipeline

    global _WORKER
    _WORKER = _Worker(Pipeline(resolved))


def _run_episode(episode: EvaluationEpisode, shipped: ShippedPolicy) -> EpisodeResult:
    """Run one evaluation episode in this worker."""
    from .protocols import run_evaluation_episode

    assert _WORKER is not None, "the worker was not started"
    return run_evaluation_episode(_WORKER.pipeline, _WORKER.policy(shipped), episode)


class EvaluationPool:
    """``workers`` processes that run evaluation episodes of one resolved spec (an :class:`EpisodeRunner`).

    The processes start on the first :meth:`run` and serve every evaluation of the run (each
    ``train.evaluate_at`` count, each protocol); :meth:`close` ends them.
    """

    def __init__(self, resolved: ResolvedSpec, workers: int) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"--workers {workers!r}: the number of evaluation processes must be an integer >= 1")
        self.resolved = resolved
        self.workers = workers
        self._executor: concurrent.futures.ProcessPoolExecutor | None = None
        self._directory = tempfile.TemporaryDirectory(prefix="manipipe-evaluation-")
        self._version = 0
        self._files: dict[str, Path] = {}

    def _pool(self) -> concurrent.futures.ProcessPoolExecutor:
        if self._executor is None:
            threads = max(1, (os.cpu_count() or 1) // self.workers)
            self._executor = concurrent.futures.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_start_worker, initargs=(self.resolved, os.getpid(), threads))
        return self._executor

    def _ship(self, pipeline: Pipeline, name: str, policy: GraspPolicy) -> ShippedPolicy:
        self._version += 1
        path = Path(self._directory.name) / f"{name}-{self._version}.ckpt"
        policy.save(path)
        earlier = self._files.pop(name, None)
        if earlier is not None:  # the last evaluation's: every worker has finished with it
            earlier.unlink(missing_ok=True)
        self._files[name] = path
        return ShippedPolicy(name=name, main=policy is pipeline.policy, path=str(path), version=self._version)

    def run(self, pipeline: Pipeline, policies: Mapping[str, GraspPolicy],
            episodes: Sequence[EvaluationEpisode]) -> Iterator[tuple[EvaluationEpisode, EpisodeResult]]:
        """Run ``episodes`` in the workers; yield each (episode, result) as it finishes.

        Raises:
            RuntimeError: a worker died (killed by a signal, out of memory); the episodes yielded
                before are kept by the caller.
        """
        if not episodes:
            return
        shipped = {name: self._ship(pipeline, name, policies[name]) for name in {e.policy for e in episodes}}
        pool = self._pool()
        futures = {pool.submit(_run_episode, episode, shipped[episode.policy]): episode for episode in episodes}
        try:
            for future in concurrent.futures.as_completed(futures):
                yield futures[future], future.result()
        except BrokenProcessPool:
            self._executor = None
            raise RuntimeError(f"an evaluation worker process died (killed, or out of memory) with "
                               f"{sum(not f.done() for f in futures)} of {len(futures)} episodes unfinished; the "
                               "finished ones are kept: continue with --resume") from None
        finally:
            for future in futures:
                future.cancel()

    def terminate(self) -> None:
        """Stop the workers at once (an interrupted run: their unfinished episodes are lost, nothing else)."""
        if self._executor is not None:
            processes: dict[int, Any] = getattr(self._executor, "_processes", None) or {}
            for process in list(processes.values()):
                process.terminate()
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None

    def close(self) -> None:
        """End the workers and remove the shipped policies."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None
        self._directory.cleanup()
