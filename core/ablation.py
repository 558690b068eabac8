"""``manipipe ablate``: the cells of a spec's ``ablate:`` section, each x seed an ordinary run.

A plan (:func:`plan_ablation`) expands the axes (``grid``: every combination; ``zip``: the i-th
values together), leaves out the excluded combinations and validates every cell as a complete spec
before anything runs: a bad value is one line naming the file, line and column where the value is
written (``ablate.axes[2].values[1]``, down to a field inside a whole block; the ``-o`` override
that gave it), once however many cells it is in (naming them compactly); a bad axis path is one
line at that axis's ``path``; every axis's problems come out in one pass.

A sweep (:func:`run_ablation`) runs each cell x seed as ``manipipe run`` would (its own run
directory under ``ABLATION_DIR/runs/``) on an executor (:mod:`.executors`: a local process pool or
Ray), keeps one progress bar, prints a line per finished run and one per finished cell (its main
success metric over the seeds). ``ablation.json`` is rewritten
(atomically) after every finished run, so ``--resume`` reruns only the missing and failed ones; a
run left half-done continues from its own checkpoints. The tables (:mod:`.ablation_report`) are
made from the runs' summaries alone, in cell order: the same spec and seeds give the same tables
whatever the executor or the number of workers.
"""

from __future__ import annotations

import contextlib
import copy
import datetime as dt
import gc
import itertools
import json
import os
import re
import shlex
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import InputError, SourceLocation, SpecError, SpecProblem
from .rundir import atomic_write_text, make_directory
from .spec import AblateSpec, Assignment, ResolvedSpec, _apply_overrides, _choose_locator, dotted_path, resolve_spec
from .yaml_loader import LoadedYaml, format_path, load_yaml_file, set_by_path, split_path

ABLATION_FILE = "ablation.json"
"""The sweep's state and results (its plan, every run's status, reason and metrics)."""

FORMAT_VERSION = 1


@dataclass(frozen=True)
class AblationCell:
    """One combination of axis values."""

    index: int
    values: dict[str, Any]
    """Axis path -> the value this cell gives it."""
    labels: dict[str, str]
    """Axis path -> the value's short name."""
    positions: dict[str, int]
    """Axis path -> the value's index in the axis."""

    @property
    def name(self) -> str:
        """``path=label, ...``: how tables and progress lines name the cell."""
        return ", ".join(f"{path}={label}" for path, label in self.labels.items())

    @property
    def slug(self) -> str:
        """The cell's part of its run directories' names (letters, digits, ``.``, ``_``, ``-``)."""
        text = "_".join(self.labels.values())
        text = re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-.") or "cell"
        return f"{self.index:02d}-{text[:48]}"

    def overrides(self) -> list[str]:
        """``-o`` texts that give the cell's values (JSON values: a block travels whole)."""
        return [f"{path}={json.dumps(value)}" for path, value in self.values.items()]


@dataclass(frozen=True)
class CellJob:
    """One cell x seed, as plain data a worker process or a Ray task receives."""

    key: str
    cell: int
    seed: int
    spec_file: str
    overrides: tuple[str, ...]
    """The sweep's ``-o`` overrides, then the cell's values, ``ablate=null`` and ``seed=N``."""
    block: tuple[str, ...]
    run_dir: str
    log_file: str
    demonstrations: str | None = None
    """``manipipe run --demonstrations``: the folder the runs record their demonstration phase in or replay it from."""


@dataclass
class AblationPlan:
    """The validated cells and seeds of an ablation, and how to run each."""

    spec_file: str
    overrides: tuple[str, ...]
    block: tuple[str, ...]
    base: ResolvedSpec
    ablate: AblateSpec
    cells: list[AblationCell]
    seeds: list[int]
    main_policy: dict[int, str] = field(default_factory=dict)
    """Cell index -> the name of that cell's main policy (an axis may swap it)."""

    def jobs(self, directory: Path, demonstrations: Path | None = None) -> list[CellJob]:
        """Every cell x seed in cell order, its run directory under ``directory/runs``."""
        jobs = []
        for cell in self.cells:
            for seed in self.seeds:
                key = f"{cell.slug}-seed{seed}"
                jobs.append(CellJob(
                    key=key, cell=cell.index, seed=seed, spec_file=self.spec_file,
                    overrides=(*self.overrides, *cell.overrides(), "ablate=null", f"seed={seed}"),
                    block=self.block, run_dir=str(directory / "runs" / key),
                    log_file=str(directory / "logs" / f"{key}.log"),
                    demonstrations=None if demonstrations is None else str(demonstrations)))
        return jobs

    def identity(self) -> dict[str, Any]:
        """What a resumed sweep must share with the one it continues."""
        return {"spec": self.base.spec.model_dump(mode="json"), "overrides": list(self.overrides),
                "block": list(self.block)}


def value_label(value: Any) -> str:
    """A short name for an axis value: a block's plugin name, a scalar as written, else compact JSON."""
    if isinstance(value, dict) and isinstance(value.get("plugin"), str):
        return str(value["plugin"])
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (int, float, str)) or value is None:
        return str(value).lower() if value is None else str(value)
    return json.dumps(value, separators=(",", ":"))[:40]


def _axis_label(labels: list[str] | None, values: list[Any], index: int) -> str:
    """The axis's own label for value ``index``, else its :func:`value_label`, told from its twins.

    Blocks of the same plugin (an axis over one component's params) would share a label: each then
    also names its params that differ from a twin's, e.g. ``ariadne (feedback: none)``.
    """
    if labels is not None:
        return labels[index]
    value, label = values[index], value_label(values[index])
    twins = [other for k, other in enumerate(values) if k != index and value_label(other) == label]
    if not twins or not isinstance(value, dict):
        return label
    raw = value.get("params")
    params: dict[str, Any] = raw if isinstance(raw, dict) else {}
    differing = [f"{key}: {value_label(item)}" for key, item in params.items()
                 if any(not isinstance(twin, dict) or not isinstance(twin.get("params"), dict)
                        or twin["params"].get(key, _MISSING) != item for twin in twins)]
    return f"{label} ({', '.join(differing)})" if differing else label


_MISSING = object()
"""A param a twin block does not set (never equal to a value)."""


def _cells_phrase(cells: Sequence[AblationCell], affected: Sequence[int]) -> str:
    """The cells ``affected`` (indices into ``cells``) named compactly: one by name, a set by what they share."""
    chosen = [cells[i] for i in sorted(set(affected))]
    if len(chosen) == 1:
        return f"cell {chosen[0].name}"
    if len(chosen) == len(cells):
        return f"all {len(cells)} cells"
    varying = [path for path in chosen[0].positions if len({cell.positions[path] for cell in cells}) > 1]
    shared = {path: chosen[0].positions[path] for path in varying
              if all(cell.positions[path] == chosen[0].positions[path] for cell in chosen)}
    matching = [cell for cell in cells if all(cell.positions[p] == i for p, i in shared.items())]
    if shared and len(matching) == len(chosen):
        named = ", ".join(f"{path}={chosen[0].labels[path]}" for path in shared)
        return f"the {len(chosen)} cells with {named}"
    return f"{len(chosen)} cells: {chosen[0].name} and {len(chosen) - 1} more"


@dataclass
class _Problems:
    """Problems of many cells, each distinct one kept once with the cells it occurs in."""

    cells: Sequence[AblationCell]
    found: dict[tuple[SourceLocation, str, str, str | None], list[int]] = field(default_factory=dict)

    def add(self, location: SourceLocation, field_name: str, message: str, cell: int | None,
            phrase: str | None = "in") -> None:
        """One problem; ``phrase`` introduces the cells it occurs in (None: every cell's, said once)."""
        self.found.setdefault((location, field_name, message, phrase), [])
        if cell is not None:
            self.found[(location, field_name, message, phrase)].append(cell)

    def problems(self) -> list[SpecProblem]:
        """Each distinct problem once, naming its cells unless it is the same in every cell; in file order."""
        out = []
        for (location, field_name, message, phrase), affected in self.found.items():
            if affected and not (phrase is None and len(set(affected)) == len(self.cells)):
                message = f"{message} ({phrase or 'in'} {_cells_phrase(self.cells, affected)})"
            out.append(SpecProblem(location, field_name, message))
        return sorted(out, key=lambda p: (p.location.file, p.location.line, p.location.column))


Locate = Callable[..., SourceLocation]


def _present(data: Any, path: Sequence[str | int]) -> bool:
    """Whether ``path`` names something in ``data`` (the spec as written, with its overrides)."""
    for part in path:
        if isinstance(data, dict) and str(part) in data:
            data = data[str(part)]
        elif isinstance(data, list) and isinstance(part, int) and 0 <= part < len(data):
            data = data[part]
        else:
            return False
    return True


def _cell_problems(collected: _Problems, cell: AblationCell, ablate: AblateSpec, problems: list[SpecProblem],
                   locate: Locate, *, data: dict[str, Any], broken: set[int]) -> None:
    """``problems`` of one cell named as the user wrote them, added to ``collected``.

    A value's own problem is located at the value (``ablate.axes[I].values[J]``, down to a field inside a
    block; at the ``-o`` override when one gave the values); a problem of an axis's path itself (an
    unknown key on the way to it) at the axis's ``path``; anything else where it is written, naming the cell.
    """
    for problem in problems:
        field_path = problem.field
        unknown_key = problem.message.startswith("unknown key")
        for index, axis in enumerate(ablate.axes):
            if index in broken:
                continue
            axis_path = dotted_path(axis.path)
            written = format_path(axis_path)
            inside = field_path == written or field_path.startswith((written + ".", written + "["))
            above = written.startswith((field_path + ".", field_path + "["))
            made = above and not _present(data, split_path(field_path) or ())  # the path made it: a path's own
            if made or (unknown_key and (above or field_path == written)):
                collected.add(locate(("ablate", "axes", index, "path")), format_path(("ablate", "axes", index, "path")),
                              f"{field_path}: {problem.message}", cell.index, None)
                break
            if inside:
                source = ("ablate", "axes", index, "values", cell.positions[axis.path])
                full = split_path(field_path) or ()
                rest = tuple(full[len(axis_path):]) if full[:len(axis_path)] == axis_path else None
                location = problem.location
                if rest is not None:
                    where = locate(source + rest, unknown_key)
                    if where.file != location.file:  # the values came from an -o override
                        location = where
                collected.add(location, format_path(source) + field_path[len(written):], problem.message,
                              cell.index, f"as {field_path} of")
                break
        else:
            collected.add(problem.location, problem.field, problem.message, cell.index, "in")


def _path_problems(data: dict[str, Any], ablate: AblateSpec, locate: Locate) -> tuple[set[int], list[SpecProblem]]:
    """The axes whose path cannot be set in the spec (it crosses a value, an index out of range), one problem each."""
    broken: set[int] = set()
    problems = []
    for index, axis in enumerate(ablate.axes):
        message = set_by_path(copy.deepcopy(data), dotted_path(axis.path), copy.deepcopy(axis.values[0]))
        if message:
            broken.add(index)
            problems.append(SpecProblem(locate(("ablate", "axes", index, "path")),
                                        format_path(("ablate", "axes", index, "path")), f"{axis.path}: {message}"))
    return broken, problems


def _exclusions(locate: Locate, ablate: AblateSpec) -> tuple[list[dict[str, int]], list[SpecProblem]]:
    """Each ``exclude`` entry as axis path -> value index, and a problem per key or value that names nothing."""
    axes = {axis.path: axis for axis in ablate.axes}
    entries: list[dict[str, int]] = []
    problems: list[SpecProblem] = []
    for number, entry in enumerate(ablate.exclude):
        chosen: dict[str, int] = {}
        for path, wanted in entry.items():
            where = ("ablate", "exclude", number, path)
            axis = axes.get(path)
            if axis is None:
                problems.append(SpecProblem(locate(where, True), f"ablate.exclude[{number}].{path}",
                                            f"{path!r} is not an axis; axes: {', '.join(axes)}"))
                continue
            labels = [_axis_label(axis.labels, axis.values, i) for i in range(len(axis.values))]
            matches = [i for i, value in enumerate(axis.values) if value == wanted or labels[i] == str(wanted)]
            if not matches:
                problems.append(SpecProblem(locate(where, False), f"ablate.exclude[{number}].{path}",
                                            f"{wanted!r} is not a value of axis {path}; values: {', '.join(labels)}"))
                continue
            chosen[path] = matches[0]
        entries.append(chosen)
    return entries, problems


def expand_cells(loaded: LoadedYaml, ablate: AblateSpec, *, locate: Locate | None = None) -> list[AblationCell]:
    """The cells of ``ablate`` in order (grid: the last axis varies fastest), excluded ones left out.

    Args:
        loaded: the spec file.
        ablate: its validated ``ablate`` section.
        locate: ``locate(path, prefer_key)``, where a spec path is written (default: in ``loaded``; the
            ``-o`` overrides' locator when they changed the section).

    Raises:
        SpecError: an ``exclude`` entry names no axis or value, or every cell is excluded.
    """
    if locate is None:
        def locate(path: tuple[str | int, ...], prefer_key: bool) -> SourceLocation:
            return loaded.locate(path, prefer_key=prefer_key)
    exclusions, problems = _exclusions(locate, ablate)
    if problems:
        raise SpecError(problems)
    sizes = [range(len(axis.values)) for axis in ablate.axes]
    combos: Iterable[tuple[int, ...]] = (itertools.product(*sizes) if ablate.mode == "grid"
                                         else zip(*sizes, strict=True))
    cells: list[AblationCell] = []
    for combo in combos:
        positions = {axis.path: index for axis, index in zip(ablate.axes, combo, strict=True)}
        if any(entry and all(positions[path] == index for path, index in entry.items()) for entry in exclusions):
            continue
        cells.append(AblationCell(
            index=len(cells),
            values={axis.path: axis.values[i] for axis, i in zip(ablate.axes, combo, strict=True)},
            labels={axis.path: _axis_label(axis.labels, axis.values, i) for axis, i in zip(ablate.axes, combo,
                                                                                          strict=True)},
            positions=positions))
    if not cells:
        raise SpecError([SpecProblem(locate(("ablate", "exclude"), False), "ablate.exclude",
                                     "every cell is excluded: nothing to run")])
    return cells


def plan_ablation(spec_file: str | os.PathLike[str], *, overrides: Sequence[str] = (),
                  block: Sequence[str] = ()) -> AblationPlan:
    """Expand and validate the spec's ablation; every problem of every cell in one :class:`SpecError`.

    Raises:
        SpecError: the spec, an override or any cell is invalid (one line per problem).
        InputError: the spec has no ``ablate`` section.
    """
    loaded = load_yaml_file(spec_file)
    base = resolve_spec(loaded, overrides=overrides, block=block)
    ablate = base.spec.ablate
    if ablate is None:
        raise InputError(f"{spec_file}: the spec has no 'ablate' section; `manipipe ablate` needs one (axes: a "
                         "dotted path and its values each; README, 'Ablating components')")
    data = copy.deepcopy(loaded.data)
    override_locator = _choose_locator(loaded, _apply_overrides(data, overrides))  # valid: the base resolved

    def locate(path: tuple[str | int, ...], prefer_key: bool = False) -> SourceLocation:
        return override_locator(tuple(path), prefer_key)

    cells = expand_cells(loaded, ablate, locate=locate)
    broken, path_problems = _path_problems(data, ablate, locate)
    collected = _Problems(cells)
    main_policy: dict[int, str] = {}
    for cell in cells:
        assignments = [Assignment(dotted_path(axis.path), cell.values[axis.path],
                                  ("ablate", "axes", index, "values", cell.positions[axis.path]))
                       for index, axis in enumerate(ablate.axes) if index not in broken]
        assignments.append(Assignment(("ablate",), None, ("ablate",)))
        try:
            resolved = resolve_spec(loaded, overrides=overrides, block=block, assignments=assignments)
        except SpecError as error:
            _cell_problems(collected, cell, ablate, error.problems, locate, data=data, broken=broken)
            continue
        spec = resolved.spec
        if resolved.run_problems:  # what `manipipe run` of this cell would refuse (validate's check_runnable)
            _cell_problems(collected, cell, ablate, list(resolved.run_problems), locate, data=data, broken=broken)
        main_policy[cell.index] = spec.policy.plugin if spec.policy else "policy"
    problems = path_problems + collected.problems()
    if problems:
        raise SpecError(sorted(dict.fromkeys(problems), key=lambda p: (p.location.file, p.location.line,
                                                                       p.location.column)))
    seeds = list(ablate.seeds) or [base.spec.seed]
    return AblationPlan(spec_file=str(spec_file), overrides=tuple(overrides), block=tuple(block), base=base,
                        ablate=ablate, cells=cells, seeds=seeds, main_policy=main_policy)


# --- in the worker -------------------------------------------------------------------------------------------


@contextlib.contextmanager
def _output_to(path: Path) -> Iterator[None]:
    """Send this process's stdout and stderr (file descriptors 1 and 2) to ``path`` for the block's duration."""
    path.parent.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with path.open("a", encoding="utf-8") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def run_cell(job: CellJob) -> dict[str, Any]:
    """Run one cell x seed into its run directory; returns its outcome (status, reason, summary, time).

    A run directory left by an interrupted attempt (its spec written, no summary) is continued from
    its checkpoints; one without its spec is made again. Output goes to ``job.log_file``. Never
    raises for a failing run: the outcome says ``failed`` with the reason on one line.
    """
    from .ablation_report import step_metric_means
    from .rundir import create_run_dir
    from .runner import check_resumable, run_pipeline
    from .spec import load_spec

    started = time.perf_counter()
    log_file = Path(job.log_file)
    log_file.parent.mkdir(parents=True, exist_ok=True)
    (log_file.with_suffix(".pid")).write_text(f"{os.getpid()}\n")
    outcome: dict[str, Any] = {"key": job.key, "status": "failed", "reason": None, "summary": None}
    with _output_to(log_file):
        try:
            resolved = load_spec(job.spec_file, overrides=job.overrides, block=job.block)
            run_dir = Path(job.run_dir)
            resume = (run_dir / "spec.yaml").is_file() and not (run_dir / "summary.json").is_file()
            if resume:
                check_resumable(run_dir, resolved)
                print(f"continuing {run_dir}", flush=True)
            else:
                if run_dir.exists():
                    shutil.rmtree(run_dir)
                create_run_dir(resolved, parent=run_dir.parent, name=run_dir.name)
            summary = run_pipeline(resolved, run_dir, resume=resume,
                                   demonstrations=None if job.demonstrations is None else Path(job.demonstrations))
            outcome.update(status="ok", summary=summary, step_metrics=step_metric_means(
                run_dir / "metrics.jsonl", str(summary.get("evaluate_protocol", "evaluate"))))
        except BaseException as error:  # a cell's failure is a result; the sweep goes on
            traceback.print_exc()
            text = str(error).splitlines()[0] if str(error) else ""
            outcome["reason"] = f"{type(error).__name__}: {text}" if text else type(error).__name__
            if isinstance(error, KeyboardInterrupt):
                outcome["reason"] = "interrupted"
        gc.collect()  # the failed run's progress bars close into its log, not onto the sweep's terminal
    outcome["wall_time_s"] = round(time.perf_counter() - started, 2)
    return outcome


# --- the sweep -----------------------------------------------------------------------------------------------


def _progress(total: int, initial: int) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="ablation", unit="run", file=sys.stderr, dynamic_ncols=True,
                mininterval=0.5)


def _new_directory(plan: AblationPlan, out: Path) -> Path:
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%d-%H%M%S")
    base = out / f"{plan.base.spec.name}-ablation-{stamp}"
    directory, counter = base, 1
    while directory.exists():
        counter += 1
        directory = base.with_name(f"{base.name}-{counter}")
    make_directory(directory, what="the ablation directory")
    return directory


def _load_state(directory: Path, plan: AblationPlan) -> dict[str, dict[str, Any]]:
    """The runs an earlier sweep in ``directory`` recorded, by key.

    Raises:
        InputError: ``directory`` is not an ablation directory, or was made from another spec or overrides.
    """
    path = directory / ABLATION_FILE
    if not path.is_file():
        raise InputError(f"{directory}: not an ablation directory (no {ABLATION_FILE}); --resume takes a directory "
                         "that `manipipe ablate` printed")
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{path}: unreadable ({type(error).__name__}); it is not an ablation's state") from None
    if not isinstance(state, dict) or state.get("identity") != json.loads(json.dumps(plan.identity())):
        raise InputError(f"{directory}: was made from another spec or other -o overrides; resume it with the same "
                         "spec file and -o overrides")
    return {str(row["key"]): row for row in state.get("runs", []) if isinstance(row, dict) and "key" in row}


def _row(plan: AblationPlan, job: CellJob, directory: Path, outcome: dict[str, Any] | None) -> dict[str, Any]:
    """The record of one run for ``ablation.json``: its cell, seed, status and (when it finished) its metrics."""
    from .ablation_report import run_metrics

    cell = plan.cells[job.cell]
    row: dict[str, Any] = {"key": job.key, "cell": cell.index, "cell_name": cell.name, "labels": cell.labels,
                           "seed": job.seed, "run_dir": str(Path(job.run_dir).relative_to(directory)),
                           "overrides": list(job.overrides), "status": "pending", "reason": None,
                           "wall_time_s": None, "metrics": {}, "curves": {}}
    if outcome is not None:
        row["status"] = outcome["status"]
        row["reason"] = outcome.get("reason")
        row["wall_time_s"] = outcome.get("wall_time_s")
        summary = outcome.get("summary")
        if summary is not None:
            metrics, curves = run_metrics(summary, plan.main_policy[cell.index], outcome.get("step_metrics"))
            row["metrics"], row["curves"] = metrics, curves
    return row


def _write_state(directory: Path, plan: AblationPlan, rows: dict[str, dict[str, Any]], jobs: Sequence[CellJob],
                 *, executor: str, workers: int, wall_time_s: float) -> None:
    state = {"version": FORMAT_VERSION, "name": plan.base.spec.name, "spec_file": plan.spec_file,
             "identity": plan.identity(), "mode": plan.ablate.mode,
             "axes": [{"path": axis.path, "labels": [_axis_label(axis.labels, axis.values, i)
                                                     for i in range(len(axis.values))]} for axis in plan.ablate.axes],
             "seeds": plan.seeds, "cells": [{"index": c.index, "name": c.name, "labels": c.labels,
                                             "main_policy": plan.main_policy[c.index]} for c in plan.cells],
             "executor": executor, "workers": workers, "wall_time_s": round(wall_time_s, 2),
             "runs": [rows[job.key] for job in jobs]}
    atomic_write_text(directory / ABLATION_FILE, json.dumps(state, indent=2, default=str) + "\n")


def _finished_line(row: dict[str, Any], done: int, total: int) -> str:
    head = f"[{done}/{total}] {row['cell_name']} seed {row['seed']}"
    if row["status"] != "ok":
        return f"{head}: failed: {row['reason']}"
    success = [(k, v) for k, v in row["metrics"].items() if ".policy.success_within_" in k and v is not None]
    rates = ", ".join(f"{v:.0%} within {k.rsplit('_', 1)[1]}" for k, v in success[:2])
    return f"{head}: ok{' (' + rates + ')' if rates else ''} in {row['wall_time_s']:.0f} s"


def _main_success(rows: Sequence[dict[str, Any]]) -> str | None:
    """The main success metric of a cell's runs (None when they report none).

    The main policy's success within the last milestone of the first protocol.
    """
    keys: dict[str, None] = {}
    for row in rows:
        keys.update(dict.fromkeys(k for k in row["metrics"] if ".policy.success_within_" in k))
    if not keys:
        return None
    protocol = next(iter(keys)).split(".", 1)[0]
    ours = [k for k in keys if k.startswith(protocol + ".")]
    return max(ours, key=lambda k: int(k.rsplit("_", 1)[1]) if k.rsplit("_", 1)[1].isdigit() else -1)


def _cell_line(plan: AblationPlan, cell: AblationCell, rows: Sequence[dict[str, Any]]) -> str:
    """``cell NAME: done: METRIC MEAN [MIN, MAX] over N seeds``: the line printed when a cell's last seed ends."""
    from .ablation_report import mean_min_max

    finished = [row for row in rows if row["status"] == "ok"]
    failed = len(rows) - len(finished)
    head = f"cell {cell.index} ({cell.name}): done"
    tail = f" ({failed} of {len(rows)} runs failed)" if failed else ""
    key = _main_success(finished)
    stats = None if key is None else mean_min_max([row["metrics"].get(key) for row in finished])
    if key is None or stats is None:
        return f"{head}, {len(finished)} of {len(rows)} runs finished{tail}"
    mean, low, high, count = stats
    name = key.split(".", 2)[2]
    return (f"{head}: {key.split('.', 1)[0]} {name} {mean:.0%} [{low:.0%}, {high:.0%}] over {count} "
            f"seed{'s' if count != 1 else ''}{tail}")


@dataclass(frozen=True)
class AblationResult:
    """What a sweep did: its exit code, directory and every run's record (cell order)."""

    code: int
    """0 when every run finished, 1 when some failed."""
    directory: Path
    rows: list[dict[str, Any]]


def run_ablation(plan: AblationPlan, *, out: Path, workers: int | None = None, executor: str = "local",
                 address: str | None = None, resume: Path | None = None,
                 demonstrations: Path | None = None, resume_command: str | None = None) -> AblationResult:
    """Run every cell x seed of ``plan`` not yet done; write ``ablation.json``/``.csv``, ``report.md``, figures.

    With ``demonstrations`` (a folder) every run replays its demonstration phase from the log recorded
    there for its spec, or records it there first (``manipipe run --demonstrations``): cells that
    differ only in the learner share one recording per seed. ``resume_command`` is the command printed
    to continue the sweep (``{directory}`` stands for its directory; default: ``manipipe ablate SPEC -o ...
    --resume DIR``).

    Returns:
        The exit code (0 when every run finished, 1 when some failed, each with its reason; ``--resume``
        reruns them), the directory and the runs' records.

    Raises:
        InputError: ``resume`` is not an ablation directory of this spec; Ray is not installed.
    """
    from .ablation_report import write_results
    from .executors import make_executor

    def again(directory: Path) -> str:
        if resume_command is not None:
            return resume_command.format(directory=shlex.quote(str(directory)))
        words = ["manipipe", "ablate", plan.spec_file, *[w for o in plan.overrides for w in ("-o", o)],
                 "--resume", str(directory)]
        return " ".join(shlex.quote(word) for word in words)

    known = _load_state(resume, plan) if resume is not None else {}
    earlier = (float(json.loads((resume / ABLATION_FILE).read_text(encoding="utf-8")).get("wall_time_s") or 0.0)
               if resume is not None else 0.0)  # a resumed sweep's wall time adds to the earlier sessions'
    pool = make_executor(executor, workers=workers, address=address)
    if resume is not None:
        directory = resume
        print(f"ablation directory: {directory} (resumed)", flush=True)
    else:
        directory = _new_directory(plan, out)
        print(f"ablation directory: {directory}", flush=True)
    jobs = plan.jobs(directory, demonstrations)
    rows = {job.key: _row(plan, job, directory, None) for job in jobs}
    for key, row in known.items():
        if key in rows and row.get("status") == "ok":
            rows[key] = row
    todo = [job for job in jobs if rows[job.key]["status"] != "ok"]
    started = time.perf_counter()
    _write_state(directory, plan, rows, jobs, executor=executor, workers=pool.slots, wall_time_s=earlier)
    print(f"{len(plan.cells)} cells x {len(plan.seeds)} seeds = {len(jobs)} runs; {len(todo)} to run on "
          f"{pool.slots} {executor} worker{'s' if pool.slots != 1 else ''}", flush=True)
    bar = _progress(len(jobs), len(jobs) - len(todo))
    done = len(jobs) - len(todo)
    pending = list(todo)
    in_flight: dict[Any, CellJob] = {}
    try:
        while pending or in_flight:
            while pending and len(in_flight) < pool.slots:
                job = pending.pop(0)
                in_flight[pool.submit(job)] = job
            for handle, outcome in pool.wait(list(in_flight), timeout=1.0):
                job = in_flight.pop(handle)
                rows[job.key] = _row(plan, job, directory, outcome)
                done += 1
                bar.update(1)
                bar.write(_finished_line(rows[job.key], done, len(jobs)), file=sys.stderr)
                ours = [rows[other.key] for other in jobs if other.cell == job.cell]
                if all(row["status"] != "pending" for row in ours) and not any(
                        other.cell == job.cell for other in [*pending, *in_flight.values()]):
                    bar.write(_cell_line(plan, plan.cells[job.cell], ours), file=sys.stderr)
                _write_state(directory, plan, rows, jobs, executor=executor, workers=pool.slots,
                             wall_time_s=earlier + time.perf_counter() - started)
    except KeyboardInterrupt:
        pool.cancel(list(in_flight))
        bar.close()
        _write_state(directory, plan, rows, jobs, executor=executor, workers=pool.slots,
                     wall_time_s=earlier + time.perf_counter() - started)
        report = write_results(directory, plan, [rows[job.key] for job in jobs])
        print(f"report: {report} (the finished runs)")
        print(f"manipipe: interrupted; finished runs are kept, continue with: {again(directory)}", file=sys.stderr)
        raise SystemExit(130) from None
    finally:
        pool.close()
    bar.close()
    ordered = [rows[job.key] for job in jobs]
    report = write_results(directory, plan, ordered)
    failed = [row for row in ordered if row["status"] != "ok"]
    print(f"report: {report}")
    if failed:
        print(f"{len(failed)} of {len(jobs)} runs failed; rerun them with: {again(directory)}", file=sys.stderr)
    return AblationResult(code=1 if failed else 0, directory=directory, rows=ordered)


__all__ = ["AblationCell", "AblationPlan", "AblationResult", "CellJob", "expand_cells", "plan_ablation",
           "run_ablation", "run_cell", "value_label"]
