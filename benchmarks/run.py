"""Run manipipe's benchmarks and write ``OUT/results.json`` and ``OUT/results.md``.

Usage (from the repository root)::

    .venv/bin/python benchmarks/run.py --out bench-results            # what `make bench` runs
    .venv/bin/python benchmarks/run.py --out /tmp/bench --quick       # smoke run, a few seconds
    .venv/bin/python benchmarks/run.py --filter q_learning --repeats 50
    .venv/bin/python benchmarks/run.py --list

Benchmark modules are the files ``benchmarks/bench_*.py``; each exposes ``BENCHMARKS:
list[Benchmark]`` or a function ``benchmarks() -> list[Benchmark]`` (see ``benchmarks/common.py``)
and may name extra distributions to record in ``PACKAGES``.

Exit status: 0 when every selected benchmark ran; 1 when a module failed to load or a benchmark
raised (the others still run and are written, the failures listed under ``errors``); 2 for a
command-line problem, including a ``--filter`` that selects nothing.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from types import ModuleType
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path[:1]:
    sys.path.insert(0, str(ROOT))  # `benchmarks` is this directory, not torchrl's site-packages namespace

import numpy as np  # noqa: E402

from benchmarks.common import Benchmark, Settings, Stats, format_rate, format_seconds, measure  # noqa: E402
from manipipe.core.rundir import package_versions  # noqa: E402

SCHEMA_VERSION = 1
BASE_PACKAGES = ("manipipe", "numpy")
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")


@dataclass
class Loaded:
    """The benchmarks found, the extra packages their modules name, and what failed to load."""

    benchmarks: list[tuple[str, Benchmark]] = field(default_factory=list)
    packages: list[str] = field(default_factory=list)
    errors: list[dict[str, str]] = field(default_factory=list)


@dataclass
class Result:
    """The outcome of one benchmark: its stats, or the error that stopped it."""

    module: str
    benchmark: Benchmark
    stats: Stats | None = None
    info: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    wall_s: float = 0.0
    ratio: float | None = None

    @property
    def throughput(self) -> float | None:
        """Items per second at the median time, when the benchmark defines a throughput."""
        if self.stats is None or self.benchmark.throughput_items is None or self.stats.median <= 0.0:
            return None
        return self.benchmark.throughput_items / self.stats.median


# ------------------------------------------------------------------------------------------ discovery


def _module_benchmarks(module: ModuleType) -> list[Benchmark]:
    """``module.benchmarks()`` if it defines that function, else ``module.BENCHMARKS``."""
    factory = getattr(module, "benchmarks", None)
    if callable(factory):
        found = factory()
    elif hasattr(module, "BENCHMARKS"):
        found = module.BENCHMARKS
    else:
        raise TypeError("it defines neither BENCHMARKS nor benchmarks()")
    items = list(found)
    wrong = [type(item).__name__ for item in items if not isinstance(item, Benchmark)]
    if wrong:
        raise TypeError(f"expected Benchmark items, got {', '.join(sorted(set(wrong)))}")
    return items


def discover(directory: Path = HERE) -> Loaded:
    """Import every ``bench_*.py`` of ``directory`` (sorted by file name) and collect its benchmarks.

    A module that fails to import, or declares a name another module already uses, is recorded
    in ``errors`` and skipped; so is a benchmark whose ``baseline`` names no known benchmark.
    """
    loaded = Loaded()
    seen: dict[str, str] = {}
    for path in sorted(directory.glob("bench_*.py")):
        module_name = f"benchmarks.{path.stem}"
        try:
            module = importlib.import_module(module_name)
            items = _module_benchmarks(module)
        except Exception as error:
            loaded.errors.append({"module": module_name, "benchmark": "", "error": _describe(error)})
            continue
        for bench in items:
            if bench.name in seen:
                loaded.errors.append({"module": module_name, "benchmark": bench.name,
                                      "error": f"duplicate benchmark name (also in {seen[bench.name]})"})
                continue
            seen[bench.name] = module_name
            loaded.benchmarks.append((module_name, bench))
        loaded.packages.extend(p for p in getattr(module, "PACKAGES", ()) if p not in loaded.packages)
    for module_name, bench in list(loaded.benchmarks):
        if bench.baseline is not None and bench.baseline not in seen:
            loaded.errors.append({"module": module_name, "benchmark": bench.name,
                                  "error": f"unknown baseline {bench.baseline!r}"})
            loaded.benchmarks.remove((module_name, bench))
    return loaded


def select(found: Sequence[tuple[str, Benchmark]], patterns: Iterable[str]) -> list[tuple[str, Benchmark]]:
    """The benchmarks whose ``group/name`` contains any pattern (case-insensitive), plus their baselines.

    With no patterns, all of them. Discovery order is kept.
    """
    wanted = [p.lower() for p in patterns]
    if not wanted:
        return list(found)
    chosen = {b.name for _, b in found if any(p in f"{b.group}/{b.name}".lower() for p in wanted)}
    chosen |= {b.baseline for _, b in found if b.name in chosen and b.baseline is not None}
    return [(m, b) for m, b in found if b.name in chosen]


# -------------------------------------------------------------------------------------------- running


def _describe(error: BaseException) -> str:
    return f"{type(error).__name__}: {error}"


def _error_text(error: dict[str, str]) -> str:
    where = " ".join(p for p in (error["module"], error["benchmark"]) if p)
    return f"{where}: {error['error']}"


def _jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays, tuples and paths turned into plain JSON types."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return value.as_posix()
    return value


def run_one(module: str, bench: Benchmark, settings: Settings) -> Result:
    """Set ``bench`` up and time it; an exception becomes the result's ``error`` (traceback on stderr)."""
    result = Result(module=module, benchmark=bench)
    started = time.perf_counter()
    try:
        prepared = bench.prepare()
        result.info = _jsonable(dict(prepared.info))
        result.stats = measure(prepared.func, settings, batch=bench.batch)
    except Exception as error:
        result.error = _describe(error)
        traceback.print_exc(file=sys.stderr)
    result.wall_s = time.perf_counter() - started
    return result


def run_order(chosen: Sequence[tuple[str, Benchmark]]) -> list[tuple[str, Benchmark]]:
    """``chosen`` with each baseline moved just before the first benchmark compared with it.

    Then every progress line can show its ratio; the reports keep discovery order.
    """
    by_name = {b.name: (m, b) for m, b in chosen}
    order: list[tuple[str, Benchmark]] = []
    placed: set[str] = set()
    for module, bench in chosen:
        base = bench.baseline
        if base is not None and base in by_name and base not in placed:
            order.append(by_name[base])
            placed.add(base)
        if bench.name not in placed:
            order.append((module, bench))
            placed.add(bench.name)
    return order


def add_ratios(results: Sequence[Result]) -> None:
    """Set each result's ``ratio``: its median over its baseline's median (when both ran)."""
    medians = {r.benchmark.name: r.stats.median for r in results if r.stats is not None}
    for r in results:
        base = r.benchmark.baseline
        if r.stats is not None and base is not None and medians.get(base, 0.0) > 0.0:
            r.ratio = r.stats.median / medians[base]


def progress_line(index: int, total: int, result: Result) -> str:
    """One line per finished benchmark: stats, throughput, ratio and sampling counts."""
    bench = result.benchmark
    label = f"[{index:>{len(str(total))}}/{total}] {bench.group}/{bench.name}"
    if result.stats is None:
        return f"{label:<58} ERROR {result.error}"
    s = result.stats
    parts = [f"median {format_seconds(s.median):>9}", f"p90 {format_seconds(s.p90):>9}",
             f"min {format_seconds(s.min):>9}"]
    if result.throughput is not None:
        parts.append(format_rate(result.throughput, bench.throughput_unit))
    if result.ratio is not None:
        parts.append(f"{result.ratio:.2f}x {bench.baseline}")
    parts.append(f"({s.repeats}x{s.number}{f'x{s.batch}' if s.batch > 1 else ''} calls, {result.wall_s:.1f} s)")
    return f"{label:<58} " + "  ".join(parts)


# ---------------------------------------------------------------------------------------- environment


def _cpu_model() -> str:
    cpuinfo = Path("/proc/cpuinfo")
    try:
        for line in cpuinfo.read_text(encoding="utf-8", errors="replace").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def machine_info() -> dict[str, Any]:
    """Python, numpy, CPUs, platform and the thread settings that change timings."""
    info: dict[str, Any] = {
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "numpy": np.__version__,
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu_model": _cpu_model(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "thread_env": {k: os.environ[k] for k in THREAD_VARIABLES if k in os.environ},
    }
    cv2 = sys.modules.get("cv2")
    if cv2 is not None:
        info["opencv_threads"] = int(cv2.getNumThreads())
    return info


def git_state() -> dict[str, Any] | None:
    """The checked-out commit and whether the tree has changes, or None outside a git checkout."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                                capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": bool(status.strip())}


# -------------------------------------------------------------------------------------------- reports


def results_json(results: Sequence[Result], *, settings: Settings, mode: str, args: argparse.Namespace,
                 packages: Sequence[str], errors: Sequence[dict[str, str]], total_s: float) -> dict[str, Any]:
    """The ``results.json`` document."""
    entries = []
    for r in results:
        b = r.benchmark
        entries.append({
            "name": b.name,
            "group": b.group,
            "module": r.module,
            "description": b.description,
            "params": _jsonable(dict(b.params)),
            "unit": "s",
            "stats": r.stats.to_dict() if r.stats is not None else None,
            "throughput": (None if r.throughput is None else
                           {"value": r.throughput, "unit": b.throughput_unit, "items_per_call": b.throughput_items}),
            "baseline": b.baseline,
            "ratio_to_baseline": r.ratio,
            "info": r.info,
            "wall_s": r.wall_s,
            "error": r.error,
        })
    all_errors = [*errors, *({"module": r.module, "benchmark": r.benchmark.name, "error": r.error}
                             for r in results if r.error is not None)]
    return {
        "schema_version": SCHEMA_VERSION,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "mode": mode,
        "settings": {"repeats": settings.repeats, "min_sample_s": settings.min_sample_s,
                     "warmup_s": settings.warmup_s, "max_seconds": settings.max_seconds,
                     "enforce_budget": settings.enforce_budget, "filter": list(args.filter or [])},
        "total_s": total_s,
        "machine": machine_info(),
        "packages": package_versions([*BASE_PACKAGES, *packages]),
        "git": git_state(),
        "benchmarks": entries,
        "errors": all_errors,
    }


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _params_text(params: dict[str, Any]) -> str:
    """``960x600, grid=10x16, k=v, ...``: image size and grid first, then the other params in order."""
    keys = dict(params)
    parts = []
    if "width" in keys and "height" in keys:
        parts.append(f"{keys.pop('width')}x{keys.pop('height')}")
    if "rows" in keys and "cols" in keys:
        parts.append(f"grid={keys.pop('rows')}x{keys.pop('cols')}")
    parts += [f"{k}={v}" for k, v in keys.items()]
    return ", ".join(parts)


def results_markdown(doc: dict[str, Any]) -> str:
    """The ``results.md`` report: a header on the run and machine, then one table per group."""
    machine, settings = doc["machine"], doc["settings"]
    packages = ", ".join(f"{k} {v}" for k, v in doc["packages"].items() if v is not None)
    git = doc["git"]
    lines = [
        "# manipipe benchmarks",
        "",
        f"- run: {doc['created']}, mode **{doc['mode']}** ({settings['repeats']} repeats, samples of "
        f">= {format_seconds(settings['min_sample_s'])}), {doc['total_s']:.1f} s in all",
        f"- machine: {machine['platform']}, {machine['cpu_model']}, {machine['cpu_count']} CPUs"
        + (f" (OpenCV threads: {machine['opencv_threads']})" if "opencv_threads" in machine else ""),
        f"- python {machine['python']}; {packages}",
    ]
    if git is not None:
        lines.append(f"- git: {git['commit'][:12]}{' (uncommitted changes)' if git['dirty'] else ''}")
    if settings["filter"]:
        lines.append(f"- filter: {', '.join(settings['filter'])}")
    lines += [
        "",
        "Times are per call: the median, 90th percentile and minimum over the samples. "
        "*vs baseline* is the row's median divided by its baseline's median (above 1: slower than the plain "
        "baseline).",
    ]
    groups: dict[str, list[dict[str, Any]]] = {}
    for entry in doc["benchmarks"]:
        groups.setdefault(entry["group"], []).append(entry)
    is_baseline = {e["baseline"] for e in doc["benchmarks"] if e["baseline"]}
    for group, entries in groups.items():
        lines += ["", f"## {group}", "",
                  "| benchmark | params | median | p90 | min | throughput | vs baseline |",
                  "|---|---|---:|---:|---:|---:|---:|"]
        for e in entries:
            name, params = f"`{e['name']}`", _cell(_params_text(e["params"]))
            stats = e["stats"]
            if stats is None:
                lines.append(f"| {name} | {params} | error: {_cell(e['error'] or '')} | | | | |")
                continue
            throughput = (format_rate(e["throughput"]["value"], e["throughput"]["unit"])
                          if e["throughput"] else "")
            if e["ratio_to_baseline"] is not None:
                versus = f"{e['ratio_to_baseline']:.2f}x `{e['baseline']}`"
            else:
                versus = "(baseline)" if e["name"] in is_baseline else ""
            lines.append(f"| {name} | {params} | {format_seconds(stats['median'])} | {format_seconds(stats['p90'])} "
                         f"| {format_seconds(stats['min'])} | {throughput} | {versus} |")
        lines.append("")
        lines += [f"- `{e['name']}`: {_cell(e['description'])}" for e in entries if e["description"]]
    if doc["errors"]:
        lines += ["", "## errors", ""]
        lines += [f"- {_cell(_error_text(e))}" for e in doc["errors"]]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------- main


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text}")
    return value


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    parser = argparse.ArgumentParser(description="Run manipipe's benchmarks (benchmarks/bench_*.py).")
    parser.add_argument("--out", type=Path, default=Path("bench-results"),
                        help="directory for results.json and results.md (default: bench-results)")
    parser.add_argument("--filter", action="append", metavar="SUBSTRING",
                        help="run only benchmarks whose group/name contains SUBSTRING (case-insensitive; "
                             "repeatable); their baselines run too")
    parser.add_argument("--repeats", type=_positive_int, metavar="N",
                        help="samples per benchmark, all of them (default: 30, --quick: 5, both cut short by "
                             "a per-benchmark time budget)")
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: 5 short samples and a short warm-up per benchmark")
    parser.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Discover, select, run and report; returns the exit status."""
    args = parse_args(argv)
    settings = Settings.quick() if args.quick else Settings.full()
    if args.repeats is not None:
        settings = replace(settings, repeats=args.repeats, enforce_budget=False)
    mode = "quick" if args.quick else "full"

    loaded = discover()
    for error in loaded.errors:
        print(f"error: {_error_text(error)}", file=sys.stderr)
    chosen = select(loaded.benchmarks, args.filter or [])
    if args.list:
        for module, bench in chosen:
            print(f"{bench.group}/{bench.name}  ({module}){'  vs ' + bench.baseline if bench.baseline else ''}")
        return 1 if loaded.errors else 0
    if not chosen:
        known = ", ".join(b.name for _, b in loaded.benchmarks) or "none"
        print(f"error: no benchmark matches --filter {args.filter}; known: {known}", file=sys.stderr)
        return 2

    print(f"manipipe benchmarks: {len(chosen)} in {mode} mode ({settings.repeats} repeats), "
          f"python {platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} CPUs", flush=True)
    started = time.perf_counter()
    finished: dict[str, Result] = {}
    for index, (module, bench) in enumerate(run_order(chosen), start=1):
        result = run_one(module, bench, settings)
        finished[bench.name] = result
        add_ratios(list(finished.values()))
        print(progress_line(index, len(chosen), result), flush=True)
    results = [finished[b.name] for _, b in chosen]
    total_s = time.perf_counter() - started

    doc = results_json(results, settings=settings, mode=mode, args=args, packages=loaded.packages,
                       errors=loaded.errors, total_s=total_s)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    (out / "results.md").write_text(results_markdown(doc), encoding="utf-8")
    failed = len(doc["errors"])
    print(f"wrote {out / 'results.json'} and {out / 'results.md'} ({total_s:.1f} s"
          f"{f', {failed} error(s)' if failed else ''})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
