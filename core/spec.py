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
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from .config import ComponentConfig, NoBooleanCounts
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

    demonstrations: int = Field(200, ge=0, description="Phase 1: transitions recorded while the demonstrator acts.")
    autonomous: int = Field(300, ge=0, description="Phase 2: transitions while the learner acts.")
    demonstrator: str = Field("oracle", description="Policy that acts during phase 1.")
    targets: int = Field(30, ge=1, description="Number of target shapes drawn from the library.")
    change_target_every: int = Field(15, ge=1, description="Change target after this many transitions.")
    threshold_start: float = Field(0.5, gt=0.0, le=1.0, description="Initial progress threshold of the curriculum.")
    threshold_end: float = Field(0.8, gt=0.0, le=1.0, description="Final progress threshold.")
    threshold_step: float = Field(0.1, ge=0.0, le=1.0, description="Threshold increment.")
    threshold_every: int = Field(50, ge=1, description="Raise the threshold every this many transitions.")
    updates_per_transition: int = Field(1, ge=0, description="Gradient updates per recorded transition.")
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
        100, ge=1, description="keep_scene: the most transitions run on one scene before it is reset at a goal change.")
    checkpoint_every: int = Field(50, ge=1, description="Checkpoint every this many transitions (at the next "
                                  "episode boundary).")
    evaluate_at: list[int] = Field(
        default_factory=list,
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

    scenarios: int = Field(30, ge=1, description="Number of held-out (initial shape, target) scenarios.")
    seed: int = Field(10_000, ge=0, description="Seed of the held-out scenarios (separate from training).")
    max_steps: int = Field(18, ge=1, description="Steps per scenario before it counts as a failure "
                           "(success is the task's own condition).")
    figures: int = Field(6, ge=0, description="Scenarios of the main policy drawn as step montages.")
    milestones: list[int] = Field(default_factory=lambda: list(DEFAULT_MILESTONES), description="Report success "
                                  "within N steps (each at most max_steps; default: those of 12 and 18 within "
                                  "max_steps, else max_steps).")
    baselines: list[str] = Field(default_factory=list, description="Policies evaluated on the same scenarios.")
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
    values: list[Any] = Field(min_length=1, description="The values the path takes, one per cell along this axis "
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

    axes: list[AblationAxis] = Field(min_length=1, description="The axes, each a dotted path and its values.")
    mode: Literal["grid", "zip"] = Field("grid", description="grid: every combination of the axes' values "
                                         "(Cartesian product); zip: the i-th value of every axis together "
                                         "(the axes must be equally long).")
    exclude: list[dict[str, Any]] = Field(default_factory=list, description="Combinations left out: each a "
                                          "mapping of axis path -> value (or label); a cell matching all is "
                                          "not run.")
    seeds: list[int] = Field(default_factory=list, description="Seeds each cell runs with (default: the spec's "
                             "seed).")

    @model_validator(mode="after")
    def _sweep(self) -> AblateSpec:
        paths = [axis.path for axis in self.axes]
        for index, path in enumerate(paths):
            for other in paths[:index]:
                if path == other or path.startswith(other + ".") or other.startswith(path + "."):
                    shared = min(other, path, key=len)
                    raise ValueError(f"axes {other!r} and {path!r} both set {shared!r}: a path belongs to one axis")
        if self.mode == "zip" and len({len(axis.values) for axis in self.axes}) > 1:
            lengths = ", ".join(f"{axis.path}: {len(axis.values)}" for axis in self.axes)
            raise ValueError(f"mode zip needs axes of one length, got {lengths}")
        if len(set(self.seeds)) != len(self.seeds) or any(seed < 0 for seed in self.seeds):
            raise ValueError(f"seeds must be distinct non-negative integers, got {self.seeds}")
        return self


class PipelineSpec(SpecModel):
    """A whole pipeline: each stage a component chosen by name, plus the protocols to run."""

    name: str = Field(min_length=1, description="Name of the pipeline: run directories are named after it, so "
                      f"letters, digits, '_', '-' and '.', starting with a letter or digit, at most {MAX_NAME} "
                      "characters (no '/', '..', spaces or control characters).")
    seed: int = Field(0, ge=0, description="Master seed: same spec + same seed -> same numbers.")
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

    def component_config(self, section: str) -> ComponentConfig:
        """The validated config of ``section`` (``primitives.0`` for list entries)."""
        return self.configs[section]


def _problem_order(problem: SpecProblem) -> tuple[str, int, int]:
    return (problem.location.file, problem.location.line, problem.location.column)


def _describe_input(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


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
) -> list[SpecProblem]:
    """Turn a pydantic error into one SpecProblem per item, with valid choices where known."""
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
        if kind == "missing":
            known = _model_fields_at(model, loc[:-1])
            message = "required field is missing" + (f" (fields: {', '.join(known)})" if known else "")
            location = locate(full[:-1], False)
        else:
            location = locate(full, False)
            value = item.get("input")
            if not isinstance(value, dict | list) and kind not in ("value_error", "assertion_error"):
                message = f"{message} (got {_describe_input(value)})"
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
        try:
            configs[dotted] = entry.config.model_validate(params, context={"spec_dir": spec_dir})
        except ValidationError as error:
            problems.extend(_pydantic_problems(error, model=entry.config, base=(*path, "params"), locate=locate))
    return configs, problems


def resolve_spec(
    loaded: LoadedYaml,
    *,
    overrides: Iterable[str] = (),
    block: Iterable[str] = (),
    assignments: Sequence[Assignment] = (),
) -> ResolvedSpec:
    """Validate a loaded spec (and ``-o`` overrides) against the spec model and every plugin's ``Config``.

    ``assignments`` are applied after the overrides (an ablation cell's values).

    Raises:
        SpecError: with one line per problem.
    """
    problems: list[SpecProblem] = []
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
    try:
        spec = PipelineSpec.model_validate(data)
    except ValidationError as error:
        problems = _pydantic_problems(error, model=PipelineSpec, base=(), locate=locate)
        # the components' params too, in the same pass, where their sections are well-formed
        raw_block = (data.get("plugins") or {}).get("block") if isinstance(data.get("plugins"), dict) else None
        usable_block = [b for b in raw_block if isinstance(b, str)] if isinstance(raw_block, list) else []
        try:
            from manipipe.registry import get_registry

            registry = get_registry(block=tuple(block) + tuple(usable_block))
            _, more = _component_problems(_raw_sections(data), registry, locate, spec_dir)
        except Exception:  # the spec's own problems are the answer; the registry's come once they are fixed
            more = []
        problems.extend(problem for problem in more if problem not in problems)
        raise SpecError(sorted(problems, key=_problem_order)) from None

    from manipipe.registry import get_registry
    from manipipe.registry.manager import unknown_block_item

    for index, item in enumerate(spec.plugins.block):
        unknown = unknown_block_item(item)
        if unknown is not None:
            problems.append(SpecProblem(locate(("plugins", "block", index), False), f"plugins.block[{index}]", unknown))
    block_list = tuple(block) + tuple(spec.plugins.block)
    registry = get_registry(block=block_list)
    sections: list[tuple[tuple[str | int, ...], str, str, dict[str, Any]]] = []
    for section, kind in COMPONENT_SECTIONS.items():
        component = getattr(spec, section)
        if component is not None:
            sections.append(((section,), kind, component.plugin, component.params))
    for section, kind in LIST_SECTIONS.items():
        for index, component in enumerate(getattr(spec, section)):
            sections.append(((section, index), kind, component.plugin, component.params))
    configs, component_problems = _component_problems(sections, registry, locate, spec_dir)
    problems.extend(component_problems)

    policy_names = registry.names("policy")
    named_policies: list[tuple[tuple[str | int, ...], str]] = []
    if spec.train is not None:
        named_policies.append((("train", "demonstrator"), spec.train.demonstrator))
    if spec.evaluate is not None:
        named_policies.extend((("evaluate", "baselines", i), name) for i, name in enumerate(spec.evaluate.baselines))
    from manipipe.registry.components import did_you_mean

    for path, name in named_policies:
        if name not in policy_names:
            problems.append(SpecProblem(
                locate(path, False), format_path(path),
                f"no policy named {name!r}{did_you_mean(name, policy_names)} known: {', '.join(policy_names)}",
            ))
    if problems:
        raise SpecError(sorted(problems, key=_problem_order))
    return ResolvedSpec(spec=spec, configs=configs, file=loaded.file, data=data, block=block_list,
                        overrides=override_texts)


def unrunnable(resolved: ResolvedSpec) -> str | None:
    """Why ``manipipe run`` cannot run this valid spec (``validate`` says the same), or None when it can."""
    spec = resolved.spec
    if spec.simulator is None:
        from manipipe.registry import get_registry

        known = ", ".join(get_registry(block=resolved.block).names("simulator")) or "none installed"
        return f"the spec has no 'simulator' section; `manipipe run` needs one (simulators: {known})"
    if spec.train is None and spec.evaluate is None:
        return "the spec has neither a 'train' nor an 'evaluate' section: nothing to run"
    return None


def load_spec(
    source: str | os.PathLike[str], *, overrides: Iterable[str] = (), block: Iterable[str] = ()
) -> ResolvedSpec:
    """Load and validate the spec file ``source``; raises :class:`SpecError` listing every problem."""
    return resolve_spec(load_yaml_file(source), overrides=overrides, block=block)


ModelT = typing.TypeVar("ModelT", bound=BaseModel)


def load_model_file(source: str | os.PathLike[str], model: type[ModelT], *, overrides: Iterable[str] = ()) -> ModelT:
    """Load the YAML file ``source`` (with ``-o`` style ``overrides``) as a pydantic ``model``: a recipe, a data spec.

    Raises:
        SpecError: one problem per bad field, each with the file, line and field (and the valid
            choices where known), as for pipeline specs.
    """
    loaded = load_yaml_file(source)
    data = copy.deepcopy(loaded.data)
    if not isinstance(data, dict):
        raise SpecError([SpecProblem(loaded.locate(()), "", "the file must hold a mapping of keys")])
    override_locations = _apply_overrides(data, overrides)
    try:
        return model.model_validate(data)
    except ValidationError as error:
        located = _pydantic_problems(error, model=model, base=(), locate=_choose_locator(loaded, override_locations))
        raise SpecError(sorted(located, key=_problem_order)) from None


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
