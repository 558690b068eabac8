"""What a benchmark module declares (:class:`Benchmark`) and how the runner times it.

A benchmark module ``benchmarks/bench_*.py`` exposes ``BENCHMARKS: list[Benchmark]`` or a function
``benchmarks() -> list[Benchmark]``. Each benchmark's ``setup`` gets a seeded generator and returns
the function to time (or a :class:`Prepared` with that function and a few facts about its input);
everything expensive that is not under test (building images, states, tables) belongs in ``setup``.

Timing follows :mod:`timeit`'s practice: ``time.perf_counter``, the garbage collector paused while
a sample runs, and an inner loop long enough (``Settings.min_sample_s``) that the timer's
resolution and the loop's own overhead do not matter. Every sample gives one per-call time; the
statistics are taken over samples.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "Benchmark",
    "Prepared",
    "Settings",
    "SetupFunction",
    "Stats",
    "benchmark_with_baseline",
    "format_rate",
    "format_seconds",
    "make_rng",
    "measure",
    "summarize",
]

_MAX_NUMBER = 1_000_000
_MIN_REPEATS_UNDER_BUDGET = 3


def make_rng(seed: int) -> np.random.Generator:
    """A fresh ``np.random.default_rng(seed)``: the only randomness benchmarks may use (no global RNG)."""
    return np.random.default_rng(seed)


@dataclass(frozen=True)
class Prepared:
    """What ``Benchmark.setup`` may return instead of a bare function.

    Attributes:
        func: the function to time; one invocation makes ``Benchmark.batch`` calls of the measured API.
        info: JSON-able facts about the prepared input (sizes found, checks passed), for the report.
    """

    func: Callable[[], object]
    info: Mapping[str, Any] = field(default_factory=dict)


SetupFunction = Callable[[np.random.Generator], Callable[[], object] | Prepared]
"""What ``Benchmark.setup`` is: ``setup(rng) -> func`` or ``-> Prepared``, run untimed."""


@dataclass(frozen=True, kw_only=True)
class Benchmark:
    """One thing to time.

    Attributes:
        name: unique name across all benchmark modules (``[a-z0-9_]`` by convention).
        group: the report's table this row goes in.
        setup: ``setup(rng) -> func`` or ``-> Prepared``; untimed. ``rng`` is
            ``make_rng(seed)``, so a benchmark and its baseline with the same seed and the same
            input-building code see identical inputs.
        params: JSON-able description of the input (sizes, counts, config), shown in the report.
        description: one line saying what is measured.
        baseline: name of the benchmark this one is compared with; the report gives the ratio
            ``median / baseline median`` (above 1: slower than the baseline).
        batch: calls of the measured API per invocation of ``func``; stats are per call.
        throughput_items: items one call processes (1 update, 576000 pixels, ...), or None when a
            throughput means nothing for this benchmark.
        throughput_unit: unit of ``throughput_items / median``, e.g. ``"updates/s"``; the report adds
            an SI prefix (``457M px/s``).
        seed: seed of the generator passed to ``setup``.
    """

    name: str
    group: str
    setup: SetupFunction
    params: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    baseline: str | None = None
    batch: int = 1
    throughput_items: float | None = None
    throughput_unit: str = ""
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.name or not self.group:
            raise ValueError("a benchmark needs a non-empty name and group")
        if self.batch < 1:
            raise ValueError(f"{self.name}: batch must be >= 1, got {self.batch}")
        if self.throughput_items is not None and not (self.throughput_items > 0 and self.throughput_unit):
            raise ValueError(f"{self.name}: throughput_items must be > 0 and come with a throughput_unit")

    def prepare(self) -> Prepared:
        """Run ``setup`` with ``make_rng(seed)`` and return the function to time with its info."""
        made = self.setup(make_rng(self.seed))
        return made if isinstance(made, Prepared) else Prepared(func=made)


def benchmark_with_baseline(
    *,
    name: str,
    baseline_name: str,
    group: str,
    setup: SetupFunction,
    baseline_setup: SetupFunction,
    description: str,
    baseline_description: str,
    params: Mapping[str, Any],
    baseline_params: Mapping[str, Any] | None = None,
    batch: int = 1,
    throughput_items: float | None = None,
    throughput_unit: str = "",
) -> list[Benchmark]:
    """A benchmark and the plain baseline it is compared with, in that order, in one group.

    Both share ``batch`` and the throughput; the first names the second as its ``baseline``.

    Args:
        name: the benchmark's name.
        baseline_name: the baseline's name.
        group: the report table of both.
        setup: the benchmark's setup.
        baseline_setup: the baseline's setup.
        description: what the benchmark measures.
        baseline_description: what the baseline measures.
        params: the benchmark's params.
        baseline_params: the baseline's params (None: the same as ``params``).
        batch: calls of the measured API per invocation, on both sides.
        throughput_items: items one call processes, on both sides (None: no throughput).
        throughput_unit: unit of the throughput.

    Returns:
        ``[benchmark, baseline]``.
    """
    return [
        Benchmark(name=name, group=group, setup=setup, params=params, description=description,
                  baseline=baseline_name, batch=batch, throughput_items=throughput_items,
                  throughput_unit=throughput_unit),
        Benchmark(name=baseline_name, group=group, setup=baseline_setup,
                  params=params if baseline_params is None else baseline_params, description=baseline_description,
                  batch=batch, throughput_items=throughput_items, throughput_unit=throughput_unit),
    ]


@dataclass(frozen=True)
class Settings:
    """How long and how often to time each benchmark.

    Attributes:
        repeats: samples per benchmark (each sample gives one per-call time).
        min_sample_s: the inner loop of a sample runs at least this long (set from the warm-up).
        warmup_s: untimed calls run for at least this long (and at least once) before sampling.
        max_seconds: a time budget per benchmark; sampling stops early when it is spent (after at
            least 3 samples) unless ``enforce_budget`` is False.
        enforce_budget: whether ``max_seconds`` applies (off when the user asks for a repeat count).
    """

    repeats: int = 30
    min_sample_s: float = 0.05
    warmup_s: float = 0.25
    max_seconds: float = 8.0
    enforce_budget: bool = True

    @classmethod
    def full(cls) -> Settings:
        """The defaults of ``make bench``."""
        return cls()

    @classmethod
    def quick(cls) -> Settings:
        """A smoke run (``--quick``): few, short samples; numbers are indicative only."""
        return cls(repeats=5, min_sample_s=0.01, warmup_s=0.02, max_seconds=1.0)


@dataclass(frozen=True)
class Stats:
    """Seconds per call over the samples of one benchmark."""

    median: float
    p90: float
    min: float
    max: float
    mean: float
    stdev: float
    repeats: int
    number: int
    batch: int

    @property
    def calls(self) -> int:
        """How many calls of the measured API the samples made (warm-up excluded)."""
        return self.repeats * self.number * self.batch

    def to_dict(self) -> dict[str, float | int]:
        """A JSON-able dict of the statistics (seconds) and the sampling counts."""
        return {
            "median": self.median,
            "p90": self.p90,
            "min": self.min,
            "max": self.max,
            "mean": self.mean,
            "stdev": self.stdev,
            "repeats": self.repeats,
            "number": self.number,
            "batch": self.batch,
            "calls": self.calls,
        }


def summarize(per_call: Sequence[float], *, number: int, batch: int) -> Stats:
    """Statistics of per-call times (one per sample).

    Args:
        per_call: seconds per call, one value per sample; at least one.
        number: invocations of the timed function per sample.
        batch: calls of the measured API per invocation.

    Returns:
        Median, 90th percentile (linear interpolation), min, max, mean and sample standard deviation.
    """
    values = np.asarray(per_call, dtype=np.float64)
    if values.size == 0:
        raise ValueError("summarize() needs at least one sample")
    return Stats(
        median=float(np.median(values)),
        p90=float(np.percentile(values, 90.0)),
        min=float(values.min()),
        max=float(values.max()),
        mean=float(values.mean()),
        stdev=float(values.std(ddof=1)) if values.size > 1 else 0.0,
        repeats=int(values.size),
        number=number,
        batch=batch,
    )


def _run(func: Callable[[], object], number: int) -> float:
    """Seconds ``number`` back-to-back invocations of ``func`` take, the garbage collector paused."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        start = time.perf_counter()
        for _ in range(number):
            func()
        return time.perf_counter() - start
    finally:
        if was_enabled:
            gc.enable()


def measure(func: Callable[[], object], settings: Settings, *, batch: int = 1) -> Stats:
    """Warm ``func`` up, pick the inner-loop count, then take ``settings.repeats`` samples.

    The warm-up runs ``func`` one invocation at a time until ``settings.warmup_s`` has passed
    (at least once); the fastest warm-up invocation sets ``number``, the inner-loop count that makes
    one sample last about ``settings.min_sample_s``.

    Args:
        func: the function to time (no arguments; its result is ignored).
        settings: repeats, sample length, warm-up and budget.
        batch: calls of the measured API per invocation of ``func``.

    Returns:
        The per-call statistics.
    """
    gc.collect()
    started = time.perf_counter()
    fastest = math.inf
    while True:
        fastest = min(fastest, _run(func, 1))
        if time.perf_counter() - started >= settings.warmup_s:
            break
    number = 1 if fastest >= settings.min_sample_s else math.ceil(settings.min_sample_s / max(fastest, 1e-9))
    number = min(number, _MAX_NUMBER)
    per_call: list[float] = []
    for _ in range(settings.repeats):
        per_call.append(_run(func, number) / (number * batch))
        spent = time.perf_counter() - started
        if settings.enforce_budget and spent > settings.max_seconds and len(per_call) >= _MIN_REPEATS_UNDER_BUDGET:
            break
    return summarize(per_call, number=number, batch=batch)


def format_seconds(seconds: float) -> str:
    """A duration with three significant digits in s, ms, µs or ns (``1.23 ms``)."""
    if not math.isfinite(seconds):
        return str(seconds)
    rounded = float(f"{seconds:.3g}")  # round first, so 0.9996 s reads "1 s", not "1e+03 ms"
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs")):
        if abs(rounded) >= scale:
            return f"{rounded / scale:.3g} {unit}"
    return f"{rounded / 1e-9:.3g} ns"


def format_rate(value: float, unit: str) -> str:
    """A rate with an SI prefix and three significant digits (``12.3k updates/s``)."""
    if not math.isfinite(value):
        return f"{value} {unit}"
    rounded = float(f"{value:.3g}")
    for scale, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(rounded) >= scale:
            return f"{rounded / scale:.3g}{prefix} {unit}"
    return f"{rounded:.3g} {unit}"
