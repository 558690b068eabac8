"""Pipeline specs: YAML loaded safely, validated by pydantic and by each plugin's ``Config``.

Every problem becomes one :class:`~manipipe.core.errors.SpecProblem` line
``FILE:LINE:COL: section.params.field: message`` naming the valid choices; all problems of a spec
are reported together in one :class:`~manipipe.core.errors.SpecError`.
"""

from __future__ import annotations

import copy
import math
import os
import re
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from .config import ComponentConfig, NoBooleanCounts, number_problems
from .errors import SourceLocation, SpecError, SpecProblem
from .yaml_loader import (
    LoadedYaml,
    format_path,
    load_yaml_file,
    load_yaml_text,
    parse_override,
    set_by_path,
    split_path,
)

COMPONENT_SECTIONS: dict[str, str] = {
    "simulator": "simulator",
    "perception": "perception",
    "representation": "representation",
    "policy": "policy",
    "release": "release",
    "planner": "planner",
    "task": "task",
}
"""Spec sections holding one component, and the registry kind of that component."""

LIST_SECTIONS: dict[str, str] = {"primitives": "primitive"}
"""Spec sections holding a list of components, and their kind."""


MAX_NAME = 100
"""The longest spec name: a run directory adds a time stamp and the seed, well inside a file name's 255 bytes."""
MAX_SEED = 2**32 - 1
"""The largest seed (the simulators' and NumPy's 32-bit seeds)."""
MAX_TRANSITIONS = 1_000_000
"""The most training transitions of one phase, and the longest interval counted in transitions."""
MAX_STEPS = 10_000
"""The most steps of one evaluation scenario."""
MAX_SCENARIOS = 100_000
"""The most scenarios of one evaluation protocol."""
MAX_ITEMS = 1_000
"""The longest list of counts (milestones, budgets, seeds, axis values) and the most baselines or figures."""

RUN_NAME = re.compile(rf"[^\W_][\w.-]{{0,{MAX_NAME - 1}}}")
"""A spec name: a word character that is no underscore, then word characters, '.' and '-' (Unicode letters too)."""


class SpecModel(NoBooleanCounts):
    """Base of the spec's own models: unknown keys, non-finite numbers and booleans for integers are refused."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ComponentSpec(SpecModel):
    """A component chosen by registry name, with its params (validated by that plugin's ``Config``)."""

    plugin: str = Field(description="Registry name of the component (see `manipipe plugins`).")
    params: dict[str, Any] = Field(default_factory=dict, description="The component's parameters.")


class PluginsSpec(SpecModel):
    """Which plugins to leave out for this spec."""

    block: list[str] = Field(
        default_factory=list,
        description="Plugin (entry-point) names, component names or kind:name pairs to leave out, "
        "like pytest's -p no:NAME.",
    )


class TrainSpec(SpecModel):
    """The training protocol: demonstrations, then autonomous transitions, with a curriculum on the task's progress.

    The defaults are the reshaping paper's (section V-F); the threshold applies to the task's
    progress score (:meth:`~manipipe.core.interfaces.task.Task.progress`).
    """

    demonstrations: int = Field(200, ge=0, le=MAX_TRANSITIONS,
                                description="Phase 1: transitions recorded while the demonstrator acts.")
    autonomous: int = Field(300, ge=0, le=MAX_TRANSITIONS,
                            description="Phase 2: transitions while the learner acts.")
    demonstrator: str = Field("oracle", description="Policy that acts during phase 1.")
    targets: int = Field(30, ge=1, le=MAX_SCENARIOS, description="Number of target shapes drawn from the library.")
    change_target_every: int = Field(15, ge=1, le=MAX_TRANSITIONS,
                                     description="Change target after this many transitions.")
    threshold_start: float = Field(0.5, gt=0.0, le=1.0, description="Initial progress threshold of the curriculum.")
    threshold_end: float = Field(0.8, gt=0.0, le=1.0, description="Final progress threshold.")
    threshold_step: float = Field(0.1, ge=0.0, le=1.0, description="Threshold increment.")
    threshold_every: int = Field(50, ge=1, le=MAX_TRANSITIONS,
                                 description="Raise the threshold every this many transitions.")
    updates_per_transition: int = Field(1, ge=0, le=MAX_ITEMS, description="Gradient updates per recorded transition.")
    learn_from_plans: bool = Field(
        False, description="Also give the learner every step the demonstrator simulated while planning (its "
        "alternatives, with their real simulated outcomes) as transitions, stored without extra gradient updates. "
        "They are environment transitions too: the report counts them beside the acted ones (off: the paper's "
        "protocol, which learns only from the acted transitions).")
    terminal_at_threshold: bool = Field(
        False, description="Treat reaching the curriculum threshold as a terminal transition (no bootstrap from the "
        "next state). Off: the paper's target y = r + gamma Q(s', argmax Q(s', .)) has no terminal term, and the "
        "threshold is neither in the state nor fixed, so reaching it only changes the goal (the transition is "
        "truncated: it still bootstraps). Transitions the task itself calls terminal are terminal either way.")
    keep_scene: bool = Field(
        True, description="When the goal changes (after change_target_every transitions or at the threshold), go on "
        "from the scene as it lies (the reshaping paper changes the target and keeps manipulating). The scene is "
        "reset at the start, after a simulator fault, when the task ends the episode, at the change from "
        "demonstrations to autonomous transitions, and at the first goal change after keep_scene_for transitions "
        "without a reset. A checkpoint written while the scene is kept carries the scene's state, so a resumed run "
        "goes on from the same world. Off: every goal starts from a freshly reset scene.")
    keep_scene_for: int = Field(
        100, ge=1, le=MAX_TRANSITIONS,
        description="keep_scene: the most transitions run on one scene before it is reset at a goal change.")
    checkpoint_every: int = Field(50, ge=1, le=MAX_TRANSITIONS, description="Checkpoint every this many "
                                  "transitions (at the next episode boundary).")
    evaluate_at: list[int] = Field(
        default_factory=list, max_length=MAX_ITEMS,
        description="Training budgets (transition counts, ascending, below demonstrations + autonomous) at which "
        "the learner is also evaluated greedily on the scenarios of the main (first) evaluate.protocol: a learning "
        "curve of success against training budget, in the report. Each runs at the first episode boundary at or after "
        "its count; training goes on exactly as without it (episodes reset the scene from their own seeds and "
        "the perception RNG is put back).")

    @model_validator(mode="after")
    def _threshold_order(self) -> TrainSpec:
        if self.threshold_end < self.threshold_start:
            raise ValueError(
                f"threshold_end ({self.threshold_end}) must be >= threshold_start ({self.threshold_start})"
            )
        return self

    @model_validator(mode="after")
    def _budgets_inside_training(self) -> TrainSpec:
        points, total = self.evaluate_at, self.demonstrations + self.autonomous
        if any(n < 1 for n in points) or points != sorted(set(points)):
            raise ValueError(f"evaluate_at must be distinct positive transition counts in ascending order, got "
                             f"{points}")
        if points and points[-1] >= total:
            raise ValueError(f"evaluate_at: {points[-1]} is not below the {total} training transitions "
                             f"(demonstrations + autonomous; the final evaluation is the curve's last point): lower "
                             f"it, or drop the curve with -o 'train.evaluate_at=[]'")
        return self


EvaluationProtocol = Literal["held_out", "paper"]
"""The evaluation protocols ``evaluate.protocol`` can name."""


DEFAULT_MILESTONES = (12, 18)
"""Success is reported within these step counts unless ``evaluate.milestones`` says otherwise."""


class EvaluateSpec(SpecModel):
    """The evaluation protocol (section VI): held-out scenarios and success milestones."""

    scenarios: int = Field(30, ge=1, le=MAX_SCENARIOS,
                           description="Number of held-out (initial shape, target) scenarios.")
    seed: int = Field(10_000, ge=0, le=MAX_SEED, description="Seed of the held-out scenarios (separate from training).")
    max_steps: int = Field(18, ge=1, le=MAX_STEPS, description="Steps per scenario before it counts as a failure "
                           "(success is the task's own condition).")
    figures: int = Field(6, ge=0, le=MAX_ITEMS, description="Scenarios of the main policy drawn as step montages.")
    milestones: list[int] = Field(default_factory=lambda: list(DEFAULT_MILESTONES), max_length=MAX_ITEMS,
                                  description="Report success "
                                  "within N steps (each at most max_steps; default: those of 12 and 18 within "
                                  "max_steps, else max_steps).")
    baselines: list[str] = Field(default_factory=list, max_length=MAX_ITEMS,
                                 description="Policies evaluated on the same scenarios.")
    protocol: list[EvaluationProtocol] = Field(
        default_factory=lambda: list[EvaluationProtocol](["held_out"]),
        description="Evaluation protocols, each on its own scenarios (the first is the main one: figures, headline). "
        "held_out: goals placed from their own seeded stream, never trained on (new target poses). paper: the "
        "training goals as they were trained on (the first train.targets of them), from new initial "
        "configurations, as the reshaping paper evaluated its 30 collected targets.")

    @model_validator(mode="after")
    def _protocols_distinct(self) -> EvaluateSpec:
        if not self.protocol or len(set(self.protocol)) != len(self.protocol):
            raise ValueError(f"protocol must name distinct protocols (held_out, paper), got {self.protocol}")
        return self

    @field_validator("milestones")
    @classmethod
    def _milestones_inside(cls, milestones: list[int], info: ValidationInfo) -> list[int]:
        max_steps = info.data.get("max_steps")
        if max_steps is None:  # max_steps itself is wrong: reported on its own
            return milestones
        beyond = [m for m in milestones if not 1 <= m <= max_steps]
        if beyond or not milestones or len(set(milestones)) != len(milestones):
            raise ValueError(f"milestones must be distinct step counts from 1 to max_steps ({max_steps}), got "
                             f"{milestones}")
        return milestones

    @model_validator(mode="after")
    def _default_milestones(self) -> EvaluateSpec:
        if "milestones" not in self.model_fields_set:
            self.milestones = [m for m in DEFAULT_MILESTONES if m <= self.max_steps] or [self.max_steps]
        return self


ABLATION_RESERVED = ("name", "seed", "ablate", "plugins")
"""Top-level keys an ablation axis may not vary: a cell keeps the sweep's name, ``seeds`` sets the seed."""


class AblationAxis(SpecModel):
    """One axis of an ablation: a dotted spec path and the values it takes."""

    path: str = Field(pattern=r"^[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*$", description="Dotted spec path to vary, as in "
                      "-o (perception.plugin, policy.params.double_dqn, a whole block such as perception).")
    values: list[Any] = Field(min_length=1, max_length=MAX_ITEMS,
                              description="The values the path takes, one per cell along this axis "
                              "(scalars, lists or whole component blocks).")
    labels: list[str] | None = Field(None, description="A short name per value for tables and run directories "
                                     "(default: the value itself, or a block's plugin name).")

    @model_validator(mode="after")
    def _axis(self) -> AblationAxis:
        if self.path.split(".")[0] in ABLATION_RESERVED:
            raise ValueError(f"path {self.path!r} cannot be ablated (the sweep's {self.path.split('.')[0]} is fixed; "
                             "vary seeds with ablate.seeds)")
        if self.labels is not None and len(self.labels) != len(self.values):
            raise ValueError(f"labels must name each of the {len(self.values)} values, got {len(self.labels)}")
        if self.labels is not None and len(set(self.labels)) != len(self.labels):
            raise ValueError(f"labels must be distinct, got {self.labels}")
        return self


class AblateSpec(SpecModel):
    """What ``manipipe ablate`` runs: cells (one value per axis) crossed with seeds, each an ordinary run."""

    axes: list[AblationAxis] = Field(min_length=1, max_length=32,
                                     description="The axes, each a dotted path and its values.")
    mode: Literal["grid", "zip"] = Field("grid", description="grid: every combination of the axes' values "
                                         "(Cartesian product); zip: the i-th value of every axis together "
                                         "(the axes must be equally long).")
    exclude: list[dict[str, Any]] = Field(default_factory=list, max_length=100_000,
                                          description="Combinations left out: each a "
                                          "mapping of axis path -> value (or label); a cell matching all is "
                                          "not run.")
    seeds: list[Annotated[int, Field(ge=0, le=MAX_SEED)]] = Field(
        default_factory=list, max_length=MAX_ITEMS, description="Seeds each cell runs with, distinct (default: the "
        "spec's seed).")

    @field_validator("axes")
    @classmethod
    def _one_axis_per_path(cls, axes: list[AblationAxis]) -> list[AblationAxis]:
        paths = [axis.path for axis in axes]
        for index, path in enumerate(paths):
            for other in paths[:index]:
                if path == other or path.startswith(other + ".") or other.startswith(path + "."):
                    shared = min(other, path, key=len)
                    raise ValueError(f"axes {other!r} and {path!r} both set {shared!r}: a path belongs to one axis")
        return axes

    @field_validator("mode")
    @classmethod
    def _zip_lengths(cls, mode: str, info: ValidationInfo) -> str:
        axes = info.data.get("axes")
        if mode == "zip" and axes and len({len(axis.values) for axis in axes}) > 1:
            lengths = ", ".join(f"{axis.path}: {len(axis.values)}" for axis in axes)
            raise ValueError(f"mode zip needs axes of one length, got {lengths}")
        return mode


def _written(value: Any) -> str:
    """A canonical text of a YAML value, so that 1, 1.0 and true stay different values."""
    import json

    return json.dumps(value, sort_keys=True, default=str) + type(value).__name__


def _duplicate_problems(data: Mapping[str, Any],
                        locate: typing.Callable[[tuple[str | int, ...], bool], SourceLocation]) -> list[SpecProblem]:
    """A problem at each repeated axis value and seed of the (unvalidated) ablate section: the same cell twice."""
    ablate = data.get("ablate")
    if not isinstance(ablate, dict):
        return []
    lists: list[tuple[tuple[str | int, ...], list[Any], str]] = []
    axes = ablate.get("axes")
    for index, axis in enumerate(axes if isinstance(axes, list) else []):
        if isinstance(axis, dict) and isinstance(axis.get("values"), list):
            lists.append((("ablate", "axes", index, "values"), axis["values"], "value"))
    if isinstance(ablate.get("seeds"), list):
        lists.append((("ablate", "seeds"), ablate["seeds"], "seed"))
    problems: list[SpecProblem] = []
    for path, values, what in lists:
        first: dict[str, int] = {}
        for position, value in enumerate(values):
            key = _written(value)
            if key in first:
                where = (*path, position)
                problems.append(SpecProblem(locate(where, False), format_path(where),
                                            f"{_describe_input(value)} repeats {format_path((path[-1], first[key]))}"
                                            f": each {what} runs once (the same cell would run twice)"))
            else:
                first[key] = position
    return problems


class PipelineSpec(SpecModel):
    """A whole pipeline: each stage a component chosen by name, plus the protocols to run."""

    name: str = Field(min_length=1, description="Name of the pipeline: run directories are named after it, so "
                      f"letters, digits, '_', '-' and '.', starting with a letter or digit, at most {MAX_NAME} "
                      "characters (no '/', '..', spaces or control characters).")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="Master seed: same spec + same seed -> same numbers.")
    description: str = Field("", description="Free text for reports.")
    simulator: ComponentSpec | None = None
    perception: ComponentSpec | None = None
    representation: ComponentSpec | None = None
    policy: ComponentSpec | None = None
    release: ComponentSpec | None = None
    primitives: list[ComponentSpec] = Field(default_factory=list)
    planner: ComponentSpec | None = None
    task: ComponentSpec | None = None
    train: TrainSpec | None = None
    evaluate: EvaluateSpec | None = None
    ablate: AblateSpec | None = None
    plugins: PluginsSpec = Field(default_factory=PluginsSpec)

    @field_validator("name")
    @classmethod
    def _directory_name(cls, name: str) -> str:
        if not RUN_NAME.fullmatch(name) or ".." in name:
            shown = repr(name if len(name) <= 40 else name[:37] + "...")
            raise ValueError(f"{shown} cannot name a run directory: use letters, digits, '_', '-' and '.', starting "
                             f"with a letter or digit, at most {MAX_NAME} characters (no '/', '..', spaces or control "
                             "characters)")
        return name


@dataclass
class ResolvedSpec:
    """A validated spec: the model, each component's validated ``Config`` and where it came from."""

    spec: PipelineSpec
    configs: dict[str, ComponentConfig]
    file: str
    data: dict[str, Any]
    block: tuple[str, ...] = ()
    overrides: tuple[str, ...] = field(default_factory=tuple)
    run_problems: list[SpecProblem] = field(default_factory=list)
    """What ``manipipe run`` still needs of this valid spec (a missing section), located; see :func:`check_runnable`."""

    def component_config(self, section: str) -> ComponentConfig:
        """The validated config of ``section`` (``primitives.0`` for list entries)."""
        return self.configs[section]


def _problem_order(problem: SpecProblem) -> tuple[str, int, int]:
    return (problem.location.file, problem.location.line, problem.location.column)


def _describe_input(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _kind_of(value: Any) -> str:
    """``a string ('mujoco')``, ``a list``, ``null``: what a value is, for messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        return f"a string ({_describe_input(value)})"
    if isinstance(value, (int, float)):
        return f"a number ({value})"
    return "a list" if isinstance(value, list) else f"a {type(value).__name__}"


def _model_fields_at(model: type[BaseModel], loc: Sequence[str | int]) -> list[str] | None:
    """Field names of the model reached by ``loc`` from ``model`` (None when it is not a model)."""
    current: Any = model
    for part in loc:
        if isinstance(current, type) and issubclass(current, BaseModel):
            info = current.model_fields.get(str(part))
            if info is None:
                return None
            current = info.annotation
        else:
            current = _unwrap_container(current, part)
        current = _unwrap_optional(current)
        if current is None:
            return None
    if isinstance(current, type) and issubclass(current, BaseModel):
        return list(current.model_fields)
    return None


def _upper_bound(model: type[BaseModel], loc: Sequence[str | int]) -> Any:
    """The ``le`` (or ``lt``) bound of the field at ``loc`` of ``model``, or None when it has none or is not found."""
    if not loc:
        return None
    current: Any = model
    for part in loc[:-1]:
        if isinstance(current, type) and issubclass(current, BaseModel):
            info = current.model_fields.get(str(part))
            current = _unwrap_optional(info.annotation) if info is not None else None
        else:
            current = _unwrap_optional(_unwrap_container(current, part))
    if not (isinstance(current, type) and issubclass(current, BaseModel)):
        return None
    info = current.model_fields.get(str(loc[-1]))
    for constraint in info.metadata if info is not None else []:
        for name in ("le", "lt"):
            if getattr(constraint, name, None) is not None:
                return getattr(constraint, name)
    return None


def _unwrap_optional(annotation: Any) -> Any:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return args[0] if len(args) == 1 else None
    return annotation


def _unwrap_container(annotation: Any, part: str | int) -> Any:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (list, tuple, Sequence) and args and isinstance(part, int):
        return args[0]
    if origin in (dict, Mapping) and len(args) == 2:
        return args[1]
    return None


def _pydantic_problems(
    error: ValidationError,
    *,
    model: type[BaseModel],
    base: tuple[str | int, ...],
    locate: typing.Callable[[tuple[str | int, ...], bool], SourceLocation],
    choices: typing.Callable[[tuple[str | int, ...]], str] | None = None,
) -> list[SpecProblem]:
    """Turn a pydantic error into one SpecProblem per item, with valid choices where known.

    ``choices(path)`` names the components a component section at ``path`` may hold (``"simulators: a, b"``).
    """
    problems: list[SpecProblem] = []
    for item in error.errors():
        loc = tuple(item["loc"])
        full = base + loc
        dotted = format_path(full)
        kind = item["type"]
        if kind == "extra_forbidden":
            fields = _model_fields_at(model, loc[:-1]) or []
            from manipipe.registry.components import did_you_mean

            key = str(loc[-1])
            message = f"unknown key {key!r}{did_you_mean(key, fields)} valid keys: {', '.join(fields) or '(none)'}"
            problems.append(SpecProblem(locate(full, True), dotted, message))
            continue
        message = item["msg"]
        if kind == "model_type" and (item.get("ctx") or {}).get("class_name") == ComponentSpec.__name__:
            named = choices(full) if choices is not None else ""
            message = ("expected a component block {plugin: NAME, params: {...}}, got "
                       f"{_kind_of(item.get('input'))}" + (f"; {named}" if named else ""))
            problems.append(SpecProblem(locate(full, False), dotted, message))
            continue
        if kind == "missing":
            known = _model_fields_at(model, loc[:-1])
            message = "required field is missing" + (f" (fields: {', '.join(known)})" if known else "")
            location = locate(full[:-1], False)
        else:
            location = locate(full, False)
            value = item.get("input")
            if not isinstance(value, dict | list) and kind not in ("value_error", "assertion_error"):
                message = f"{message} (got {_describe_input(value)})"
        if kind == "int_parsing_size":
            bound = _upper_bound(model, loc)
            message = (f"{_describe_input(item.get('input'))} is far too large here"
                       + (f": at most {bound}" if bound is not None else ""))
        if kind == "value_error":
            message = message.removeprefix("Value error, ")
        if isinstance(item.get("input"), float) and math.isnan(item["input"]):
            message = "NaN is not allowed here: give a finite number"
        problems.append(SpecProblem(location, dotted, message))
    return problems


def _apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[tuple[str | int, ...], SourceLocation]:
    """Apply ``-o dotted.key=value`` overrides to ``data`` in place; returns where each came from.

    Raises:
        SpecError: one problem per override that does not parse or does not fit ``data``.
    """
    problems: list[SpecProblem] = []
    locations: dict[tuple[str | int, ...], SourceLocation] = {}
    for index, text in enumerate(overrides, start=1):
        try:
            path, value, location = parse_override(text, index=index)
        except SpecError as error:
            problems.extend(error.problems)
            continue
        message = set_by_path(data, path, value)
        if message:
            problems.append(SpecProblem(location, format_path(path), message))
            continue
        locations[tuple(path)] = location
    if problems:
        raise SpecError(problems)
    return locations


def _choose_locator(
    loaded: LoadedYaml, override_locations: dict[tuple[str | int, ...], SourceLocation]
) -> typing.Callable[[tuple[str | int, ...], bool], SourceLocation]:
    def locate(path: tuple[str | int, ...], prefer_key: bool) -> SourceLocation:
        for prefix, location in sorted(override_locations.items(), key=lambda kv: -len(kv[0])):
            if path[: len(prefix)] == prefix:
                return location
        if path not in loaded.value_locations and path not in loaded.key_locations:
            for prefix, location in override_locations.items():  # a key only an override wrote (-o foo.bar=1)
                if prefix[: len(path)] == path:
                    return location
        return loaded.locate(path, prefer_key=prefer_key)

    return locate


@dataclass(frozen=True)
class Assignment:
    """A value set at a spec path from elsewhere in the same file (an ablation cell's axis value).

    Problems under ``path`` are located where the value is written (``source``, a path in the file),
    down to the field inside a whole block.
    """

    path: tuple[str | int, ...]
    value: Any
    source: tuple[str | int, ...]


def dotted_path(text: str) -> tuple[str | int, ...]:
    """``"primitives[0].params"`` (or ``"primitives.0.params"``) as a path, as ``-o`` reads keys."""
    return split_path(text) or tuple(int(part) if part.isdigit() else part for part in text.split("."))


def _raw_sections(data: Mapping[str, Any]) -> list[tuple[tuple[str | int, ...], str, str, dict[str, Any]]]:
    """The component sections of unvalidated spec data that are well-formed (a plugin name, params a mapping)."""
    found: list[tuple[tuple[str | int, ...], str, str, dict[str, Any]]] = []

    def add(path: tuple[str | int, ...], kind: str, value: Any) -> None:
        if isinstance(value, dict) and isinstance(value.get("plugin"), str) and isinstance(value.get("params", {}),
                                                                                              dict):
            found.append((path, kind, value["plugin"], dict(value.get("params") or {})))

    for section, kind in COMPONENT_SECTIONS.items():
        add((section,), kind, data.get(section))
    for section, kind in LIST_SECTIONS.items():
        items = data.get(section)
        for index, value in enumerate(items if isinstance(items, list) else []):
            add((section, index), kind, value)
    return found


def _number_problems(model: type[BaseModel], data: Any, base: tuple[str | int, ...],
                     locate: typing.Callable[[tuple[str | int, ...], bool], SourceLocation]) -> list[SpecProblem]:
    """A problem per boolean or string given for a number anywhere in ``data`` (see :func:`config.number_problems`)."""
    return [SpecProblem(locate((*base, *path), False), format_path((*base, *path)), message)
            for path, message in number_problems(model, data)]


def _merge(first: list[SpecProblem], more: Iterable[SpecProblem]) -> list[SpecProblem]:
    """``first`` then the problems of ``more`` about other fields (one line per field and message)."""
    fields = {problem.field for problem in first}
    merged = list(first)
    for problem in more:
        if problem.field not in fields and problem not in merged:
            merged.append(problem)
    return merged


def _component_problems(
    sections: Sequence[tuple[tuple[str | int, ...], str, str, dict[str, Any]]], registry: Any,
    locate: typing.Callable[[tuple[str | int, ...], bool], SourceLocation], spec_dir: Path | None,
) -> tuple[dict[str, ComponentConfig], list[SpecProblem]]:
    """Each section's component looked up and its params validated by the plugin's ``Config``."""
    from .errors import UnknownPluginError

    configs: dict[str, ComponentConfig] = {}
    problems: list[SpecProblem] = []
    for path, kind, plugin, params in sections:
        dotted = format_path(path)
        try:
            entry = registry.get(kind, plugin)
        except UnknownPluginError as error:
            problems.append(SpecProblem(locate((*path, "plugin"), False), f"{dotted}.plugin", str(error)))
            continue
        if entry.error is not None:
            problems.append(SpecProblem(locate((*path, "plugin"), False), f"{dotted}.plugin",
                                        f"{kind} {plugin!r} is unavailable: {entry.error}"))
            continue
        strict = _number_problems(entry.config, params, (*path, "params"), locate)
        try:
            config = entry.config.model_validate(params, context={"spec_dir": spec_dir})
        except ValidationError as error:
            problems.extend(_merge(strict, _pydantic_problems(error, model=entry.config, base=(*path, "params"),
                                                              locate=locate)))
            continue
        if strict:
            problems.extend(strict)
            continue
        configs[dotted] = config
    return configs, problems


PIPELINE_SECTIONS = ("simulator", "perception", "representation", "policy", "release", "task")
"""The sections every pipeline builds a component of (``planner`` too where the task says so)."""

_PLURAL = {"policy": "policies", "perception": "perceptions"}


def _known(registry: Any, kind: str) -> str:
    """``"simulators: mujoco, pybullet"``: the components of ``kind`` a spec may name."""
    names = ", ".join(registry.names(kind)) if registry is not None else ""
    return f"{_PLURAL.get(kind, kind + 's')}: {names or 'none installed'}"


def _component_class(registry: Any, kind: str, plugin: Any) -> Any:
    """The class of component ``plugin`` of ``kind`` (imported), or None when it is unknown or cannot be built."""
    if registry is None or not isinstance(plugin, str):
        return None
    try:
        entry = registry.get(kind, plugin)
        return entry.resolve() if entry.error is None else None
    except Exception:  # an unknown or broken plugin is reported on its own
        return None


def _fit_problems(data: Mapping[str, Any], registry: Any,
                  locate: typing.Callable[[tuple[str | int, ...], bool], SourceLocation]) -> list[SpecProblem]:
    """A problem when the perception does not give what the task needs (their ``provides`` and ``needs``)."""
    perception, task = data.get("perception"), data.get("task")
    if not (isinstance(perception, dict) and isinstance(task, dict)):
        return []
    task_cls = _component_class(registry, "task", task.get("plugin"))
    needs = frozenset(getattr(task_cls, "needs", frozenset()))
    if not needs:
        return []
    perception_cls = _component_class(registry, "perception", perception.get("plugin"))
    provides = frozenset(getattr(perception_cls, "provides", frozenset()))
    if not provides or needs <= provides:
        return []
    fits = [entry.name for entry in registry.entries("perception") if "@" not in entry.name and entry.error is None
            and needs <= frozenset(getattr(_component_class(registry, "perception", entry.name), "provides", ()))]
    message = (f"perception {perception['plugin']!r} gives {', '.join(sorted(provides))}; task {task['plugin']!r} "
               f"needs {', '.join(sorted(needs))}; perception plugins that fit: {', '.join(fits) or 'none installed'}")
    return [SpecProblem(locate(("perception", "plugin"), False), "perception.plugin", message)]


def _section_problems(data: Mapping[str, Any], configs: Mapping[str, ComponentConfig], registry: Any,
                      locate: typing.Callable[[tuple[str | int, ...], bool], SourceLocation]) -> list[SpecProblem]:
    """What ``manipipe run`` needs beyond a valid spec: each pipeline section, a planner where the task plans.

    And something to run. Each is located where the section is (or would be) written: its ``-o``, else the
    spec's top.
    """
    problems = []
    for section in PIPELINE_SECTIONS:
        if data.get(section) is None:
            problems.append(SpecProblem(locate((section,), False), section, f"the spec has no {section!r} section; "
                                        f"`manipipe run` needs one ({_known(registry, section)})"))
    task = data.get("task")
    if data.get("planner") is None and "task" in configs and isinstance(task, dict):
        task_cls = _component_class(registry, "task", task.get("plugin"))
        reason = task_cls.planner_reason(configs["task"]) if hasattr(task_cls, "planner_reason") else None
        if reason:
            where = locate(("planner",), False) if "planner" in data else locate(("task", "plugin"), False)
            problems.append(SpecProblem(where, "planner", f"task {task['plugin']!r} needs a planner section ({reason}):"
                                        f" add one, e.g. planner: {{plugin: ompl}} ({_known(registry, 'planner')})"))
    if data.get("train") is None and data.get("evaluate") is None:
        problems.append(SpecProblem(locate((), False), "", "the spec has neither a 'train' nor an 'evaluate' "
                                    "section: nothing to run"))
    return problems


def _named_policies(data: Mapping[str, Any], spec: PipelineSpec | None) -> list[tuple[tuple[str | int, ...], str]]:
    """The policies a spec names outside its policy section (the demonstrator, the baselines), where written."""
    named: list[tuple[tuple[str | int, ...], str]] = []
    if spec is not None:
        if spec.train is not None:
            named.append((("train", "demonstrator"), spec.train.demonstrator))
        if spec.evaluate is not None:
            named.extend((("evaluate", "baselines", i), name) for i, name in enumerate(spec.evaluate.baselines))
        return named
    train, evaluate = data.get("train"), data.get("evaluate")
    if isinstance(train, dict) and isinstance(train.get("demonstrator", "oracle"), str):
        named.append((("train", "demonstrator"), train.get("demonstrator", "oracle")))
    baselines = evaluate.get("baselines") if isinstance(evaluate, dict) else None
    for index, name in enumerate(baselines if isinstance(baselines, list) else []):
        if isinstance(name, str):
            named.append((("evaluate", "baselines", index), name))
    return named


def resolve_spec(
    loaded: LoadedYaml,
    *,
    overrides: Iterable[str] = (),
    block: Iterable[str] = (),
    assignments: Sequence[Assignment] = (),
) -> ResolvedSpec:
    """Validate a loaded spec (and ``-o`` overrides) against the spec model and every plugin's ``Config``.

    ``assignments`` are applied after the overrides (an ablation cell's values). Every problem that
    does not depend on another is found in one pass: the spec's fields, each component's params,
    the block list, the policies it names, whether the perception feeds the task, and (with any of
    those) what ``manipipe run`` would still miss. A valid spec that ``run`` cannot run is returned
    with those in :attr:`ResolvedSpec.run_problems` (:func:`check_runnable` raises them).

    Raises:
        SpecError: with one line per problem.
    """
    data = copy.deepcopy(loaded.data)
    if not isinstance(data, dict):
        raise SpecError([SpecProblem(loaded.locate(()), "", "a spec must be a mapping of sections "
                                     f"(name, seed, simulator, ...), got {type(data).__name__}")])
    override_texts = tuple(overrides)
    override_locations = _apply_overrides(data, override_texts)
    for assignment in assignments:
        message = set_by_path(data, assignment.path, copy.deepcopy(assignment.value))
        if message:
            raise SpecError([SpecProblem(loaded.locate(assignment.source), format_path(assignment.source),
                                         message)])
    override_locator = _choose_locator(loaded, override_locations)

    def locate(path: tuple[str | int, ...], prefer_key: bool) -> SourceLocation:
        for assignment in sorted(assignments, key=lambda a: -len(a.path)):
            if path[: len(assignment.path)] == assignment.path:
                return loaded.locate(assignment.source + path[len(assignment.path):], prefer_key=prefer_key)
        return override_locator(path, prefer_key)

    source = Path(loaded.file)
    spec_dir = source.resolve().parent if source.is_file() else None  # files a spec names start from its folder
    from manipipe.registry import get_registry
    from manipipe.registry.components import did_you_mean
    from manipipe.registry.manager import unknown_block_item

    raw_block = data.get("plugins", {}).get("block") if isinstance(data.get("plugins"), dict) else None
    usable_block = [b for b in raw_block if isinstance(b, str)] if isinstance(raw_block, list) else []
    block_list = tuple(block) + tuple(usable_block)
    try:
        registry: Any = get_registry(block=block_list)
    except Exception:  # pragma: no cover - a registry that cannot load: the spec's own problems still come
        registry = None

    def choices(path: tuple[str | int, ...]) -> str:
        kind = COMPONENT_SECTIONS.get(str(path[0])) or LIST_SECTIONS.get(str(path[0])) if path else None
        return _known(registry, kind) if kind else ""

    problems = _number_problems(PipelineSpec, data, (), locate)
    spec: PipelineSpec | None
    try:
        spec = PipelineSpec.model_validate(data)
    except ValidationError as error:
        spec = None
        problems = _merge(problems, _pydantic_problems(error, model=PipelineSpec, base=(), locate=locate,
                                                       choices=choices))
    problems.extend(_duplicate_problems(data, locate))
    for index, item in enumerate(raw_block if isinstance(raw_block, list) else []):
        unknown = unknown_block_item(item) if isinstance(item, str) else None
        if unknown is not None:
            problems.append(SpecProblem(locate(("plugins", "block", index), False), f"plugins.block[{index}]", unknown))
    configs: dict[str, ComponentConfig] = {}
    if registry is not None:
        configs, component_problems = _component_problems(_raw_sections(data), registry, locate, spec_dir)
        problems.extend(component_problems)
        policy_names = registry.names("policy")
        for path, name in _named_policies(data, spec):
            if name not in policy_names:
                problems.append(SpecProblem(
                    locate(path, False), format_path(path),
                    f"no policy named {name!r}{did_you_mean(name, policy_names)} known: {', '.join(policy_names)}",
                ))
        problems.extend(_fit_problems(data, registry, locate))
    run_problems = _section_problems(data, configs, registry, locate)
    if problems or spec is None:
        unique = list(dict.fromkeys([*problems, *run_problems]))
        raise SpecError(sorted(unique, key=_problem_order))
    return ResolvedSpec(spec=spec, configs=configs, file=loaded.file, data=data, block=block_list,
                        overrides=override_texts, run_problems=run_problems)


def check_runnable(resolved: ResolvedSpec) -> None:
    """Check that ``manipipe run`` can run this valid spec (``validate`` checks the same).

    Raises:
        SpecError: one located line per missing section (``FILE:LINE:COL: policy: the spec has no
            'policy' section; ...``), as :func:`resolve_spec` reports them with a spec's other problems.
    """
    if resolved.run_problems:
        raise SpecError(list(resolved.run_problems))


def load_spec(
    source: str | os.PathLike[str], *, overrides: Iterable[str] = (), block: Iterable[str] = ()
) -> ResolvedSpec:
    """Load and validate the spec file ``source``; raises :class:`SpecError` listing every problem."""
    return resolve_spec(load_yaml_file(source), overrides=overrides, block=block)


ModelT = typing.TypeVar("ModelT", bound=BaseModel)


def load_model_file(source: str | os.PathLike[str], model: type[ModelT], *, overrides: Iterable[str] = (),
                    context: dict[str, Any] | None = None) -> ModelT:
    """Load the YAML file ``source`` (with ``-o`` style ``overrides``) as a pydantic ``model``: a recipe, a data spec.

    Args:
        source: the YAML file.
        model: the pydantic model its mapping is validated as.
        overrides: ``-o`` style ``KEY=VALUE`` overrides applied first.
        context: the validation context handed to the model's validators (e.g. the folder its relative
            paths start from, for validators that check the files they name); None: none.

    Raises:
        SpecError: one problem per bad field, each with the file, line and field (and the valid
            choices where known), as for pipeline specs.
    """
    loaded = load_yaml_file(source)
    data = copy.deepcopy(loaded.data)
    if not isinstance(data, dict):
        raise SpecError([SpecProblem(loaded.locate(()), "", "the file must hold a mapping of keys")])
    override_locations = _apply_overrides(data, overrides)
    locate = _choose_locator(loaded, override_locations)
    strict = _number_problems(model, data, (), locate)
    try:
        validated = model.model_validate(data, context=context)
    except ValidationError as error:
        located = _merge(strict, _pydantic_problems(error, model=model, base=(), locate=locate))
        raise SpecError(sorted(located, key=_problem_order)) from None
    if strict:
        raise SpecError(sorted(strict, key=_problem_order))
    return validated


def load_spec_text(
    text: str | bytes, *, file: str = "<string>", overrides: Iterable[str] = (), block: Iterable[str] = ()
) -> ResolvedSpec:
    """Like :func:`load_spec` for spec text (tests, notebooks)."""
    return resolve_spec(load_yaml_text(text, file=file), overrides=overrides, block=block)


def spec_json_schema(*, block: Iterable[str] = ()) -> dict[str, Any]:
    """The JSON Schema of a spec, with each section's ``params`` checked against its plugin's ``Config``."""
    from manipipe.registry import get_registry

    registry = get_registry(block=block)
    schema = PipelineSpec.model_json_schema()
    defs: dict[str, Any] = schema.setdefault("$defs", {})
    kinds = {**COMPONENT_SECTIONS, **LIST_SECTIONS}
    for section, kind in kinds.items():
        variants = []
        for entry in registry.entries(kind):
            if "@" in entry.name:
                continue
            prefix = f"{kind}.{entry.name}."
            params_schema = entry.config.model_json_schema(ref_template=f"#/$defs/{prefix}{{model}}")
            for def_name, definition in params_schema.pop("$defs", {}).items():
                defs[prefix + def_name] = definition
            variants.append({
                "type": "object",
                "title": f"{kind} {entry.name}",
                "description": entry.description,
                "properties": {"plugin": {"const": entry.name}, "params": params_schema},
                "required": ["plugin"],
                "additionalProperties": False,
            })
        component_schema: dict[str, Any] = {"oneOf": variants} if variants else {"$ref": "#/$defs/ComponentSpec"}
        if section in LIST_SECTIONS:
            schema["properties"][section] = {"type": "array", "items": component_schema}
        else:
            schema["properties"][section] = {"anyOf": [component_schema, {"type": "null"}]}
    return schema
