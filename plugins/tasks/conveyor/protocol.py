"""The conveyor paper's protocol (Sec. V), cell by cell beside its Tables I-VII and Fig. 9-10.

- Tables I-VI: for each learner, speed, shape and alignment, a fresh learner is trained on that one
  condition (``train_episodes`` episodes, epsilon-greedy) and then tested greedily
  (``test_episodes`` held-out episodes); training success is the share of training episodes placed.
- Table VII: "after training and testing specific objects ..., we proceeded to train and evaluate
  ... on episodes of random objects": each learner's Q-table is the union of its 27 per-condition
  tables (their states are disjoint: the state holds the condition's classes), trained on
  ``finetune_episodes`` more episodes of random conditions, then tested on the five random test
  cases of ``test_objects`` objects each, on the training engine and on every engine in
  ``test_simulators`` (the same policy: the perception's classes are the same on both).
- Fig. 9-10: a fresh learner per reward scheme (``paper``; ``negative_bonus``) trained on
  ``curve_episodes`` episodes over all 27 conditions; the curves are its moving success rate.
- Every number is a mean over ``seeds`` with its spread (standard deviation, min-max); training wall
  time per object class, simulated seconds per wall second and the planner's time are measured.

Run as ``manipipe reproduce conveyor --simulator mujoco --out DIR`` (or ``python -m
manipipe.plugins.tasks.conveyor.protocol`` with the same arguments; ``--quick`` for a smoke run of
about a minute with every table and figure, ``--workers N`` processes, one job each, default the
cores). A full run first times one tiny job here and prints its estimated duration. ``--out`` must be
new or empty; every finished job is appended to ``DIR/jobs.jsonl`` as it finishes, and an interrupt
(Ctrl-C, SIGINT) cancels the queued jobs, ends the workers and prints the command that continues
with ``--resume DIR`` (exit 130). It writes ``tables.json``, ``tables.md`` and
``figures/reward_schemes_<learner>.png`` in DIR, the paper's numbers beside ours (Fig. 9-10: the
paper's text, which gives no numbers).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .config import ALIGNMENTS, SHAPES, SPEEDS

__all__ = ["QUICK", "QUICK_ALL_TABLES", "Calibration", "FullSize", "Job", "ProtocolSize", "calibrate", "configure",
           "estimate_line", "estimate_seconds", "job_episodes", "main", "protocol_spec", "read_journal", "run",
           "run_job", "run_protocol"]

LEARNERS = ("q_learning", "sarsa")
REWARDS = ("paper", "negative_bonus")


@dataclass(frozen=True)
class ProtocolSize:
    """How much of the protocol runs.

    Attributes:
        train_episodes: training episodes per condition (Tables I-VI).
        test_episodes: greedy test episodes per condition.
        curve_episodes: training episodes over all conditions from scratch, per reward scheme (Fig. 9-10).
        finetune_episodes: training episodes over random conditions after the per-condition training (Table VII).
        test_objects: objects per random test case (the paper's 50).
        test_simulators: engines the Table VII policies are also tested on.
        seeds: the seeds every job runs with.
        shapes, speeds, alignments: the conditions of Tables I-VI.
    """

    train_episodes: int = 40
    test_episodes: int = 15
    curve_episodes: int = 270
    finetune_episodes: int = 54
    test_objects: int = 50
    test_simulators: tuple[str, ...] = ("pybullet",)
    seeds: tuple[int, ...] = (0, 1, 2)
    shapes: tuple[str, ...] = SHAPES
    speeds: tuple[str, ...] = SPEEDS
    alignments: tuple[str, ...] = ALIGNMENTS


FullSize = ProtocolSize()
"""The full protocol."""
QUICK = ProtocolSize(train_episodes=3, test_episodes=2, curve_episodes=4, finetune_episodes=2, test_objects=2,
                     seeds=(0,), test_simulators=(),
                     shapes=("cuboid",), speeds=("medium",), alignments=("center",))
"""A smoke run of under a minute (tests): Tables II, V and VII only."""
QUICK_ALL_TABLES = replace(QUICK, speeds=SPEEDS, curve_episodes=6)
"""``--quick``: a smoke run of about a minute with every table (I-VII) and a curve in each figure."""


@dataclass(frozen=True)
class Job:
    """One training-and-testing run.

    Attributes:
        kind: ``condition`` (one condition, Tables I-VI), ``curve`` (all conditions from scratch, Fig.
            9-10) or ``cases`` (all conditions from the per-condition tables, Table VII).
        simulator, learner, reward, seed: the run's components and seed.
        condition: (shape, speed, alignment) of a condition job.
        episodes: training episodes; tests: test episodes (condition) or objects per test case (cases).
        test_simulators: the other engines a ``cases`` job tests on.
    """

    kind: str
    simulator: str
    learner: str
    reward: str
    seed: int
    episodes: int
    tests: int
    condition: tuple[str, str, str] | None = None
    test_simulators: tuple[str, ...] = ()
    params: dict[str, Any] = field(default_factory=dict)


def protocol_spec(job: Job) -> dict[str, Any]:
    """The pipeline spec of a job (the examples' conveyor pipeline with the job's learner, condition and budget)."""
    shapes, speeds, alignments = ([c] for c in job.condition) if job.condition else (SHAPES, SPEEDS, ALIGNMENTS)
    transitions = 2 * job.episodes
    return {
        "name": f"conveyor_{job.kind}_{job.learner}_{job.reward}",
        "seed": job.seed,
        "simulator": {"plugin": job.simulator},
        "perception": {"plugin": "proximity"},
        "representation": {"plugin": "phase_tuple"},
        "policy": {"plugin": job.learner, "params": {
            "alpha": 0.5, "gamma": 0.9, "explore_valid_only": True,
            "epsilon": {"start": 0.5, "end": 0.02, "steps": max(1, int(0.8 * transitions))}}},
        "release": {"plugin": "bin"},
        "planner": {"plugin": "ompl", "params": {"planner": "RRTConnect", "time_limit": 1.0, "simplify": True,
                                                    "resolution": 0.005}},
        "task": {"plugin": "conveyor_pick_place", "params": {
            "shapes": list(shapes), "speeds": list(speeds), "alignments": list(alignments), "reward": job.reward,
            **job.params}},
        "train": {"demonstrations": 0, "autonomous": transitions, "demonstrator": "random", "targets": 27,
                  "change_target_every": 3, "threshold_start": 1.0, "threshold_end": 1.0, "threshold_step": 0.0,
                  "checkpoint_every": max(1, transitions)},
        "evaluate": {"scenarios": max(1, job.tests), "seed": 10_000 + job.seed, "max_steps": 3, "milestones": [3],
                     "figures": 0, "baselines": []},
    }


def _table_json(state: dict[str, Any]) -> dict[str, Any]:
    """A tabular learner's ``state_dict`` as JSON values."""
    return {"keys": np.asarray(state["keys"]).tolist(), "offsets": np.asarray(state["offsets"]).tolist(),
            "values": np.asarray(state["values"]).tolist(), "step": int(state["step"]),
            "n_actions": int(state["n_actions"])}


def merge_tables(tables: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One ``state_dict`` holding every table's states (a state in two tables gets the mean of its rows)."""
    rows: dict[bytes, list[np.ndarray]] = {}
    n_actions, step = 1, 0
    for table in tables:
        keys, offsets = bytes(np.asarray(table["keys"], dtype=np.uint8)), np.asarray(table["offsets"])
        values = np.asarray(table["values"], dtype=float).reshape(-1, int(table["n_actions"]))
        n_actions, step = int(table["n_actions"]), step + int(table["step"])
        for i in range(len(values)):
            rows.setdefault(keys[int(offsets[i]):int(offsets[i + 1])], []).append(values[i])
    keys_list = list(rows)
    offsets = np.concatenate([[0], np.cumsum([len(k) for k in keys_list])]).astype(np.int64)
    values = np.stack([np.mean(rows[k], axis=0) for k in keys_list]) if keys_list else np.zeros((0, n_actions))
    return {"keys": np.frombuffer(b"".join(keys_list), dtype=np.uint8).copy(), "offsets": offsets,
            "values": values, "step": step, "n_actions": n_actions}


def run_job(job: Job, init: dict[str, Any] | None = None) -> dict[str, Any]:
    """Train the job's learner (from ``init``, a learner ``state_dict``, if given) and test it; its numbers (JSON)."""
    import yaml

    from manipipe.core.pipeline import Pipeline
    from manipipe.core.protocols import Trainer, evaluate
    from manipipe.core.spec import load_spec_text
    from manipipe.core.types import Scenario

    from .task import ConveyorPickPlaceTask

    resolved = load_spec_text(yaml.safe_dump(protocol_spec(job)), file=f"<conveyor protocol {job.kind}>")
    pipeline = Pipeline(resolved)
    steps: list[dict[str, Any]] = []

    def on_step(phase: str, policy: str, scenario: Scenario, record: Any) -> None:
        steps.append({"phase": phase, "terminated": record.terminated or record.truncated, **record.metrics,
                      "goal": scenario.goal.name, "decision": record.cell[0] if record.cell else -1})

    try:
        if init is not None:
            pipeline.policy.load_state_dict(init)
        started = time.perf_counter()
        assert resolved.spec.train is not None
        trainer = Trainer(pipeline, resolved.spec.train, on_step=on_step)
        training = trainer.run()
        train_wall = time.perf_counter() - started
        train_sim = sum(s["clock"] for s in steps if s["terminated"])
        episodes = training.episodes
        result: dict[str, Any] = {
            "job": asdict(job), "train_episodes": len(episodes),
            "train_success": float(np.mean([e["success"] for e in episodes])) if episodes else 0.0,
            "train_curve": [int(e["success"]) for e in episodes], "train_wall_s": train_wall,
            "train_sim_s": train_sim, "planning_time": [s["planning_time"] for s in steps if s["planning_time"] > 0],
        }
        if job.kind == "condition":
            result["q_table"] = _table_json(pipeline.policy.state_dict())
        assert resolved.spec.evaluate is not None
        task = pipeline.task
        assert isinstance(task, ConveyorPickPlaceTask)
        steps.clear()
        if job.kind == "condition":
            evaluation = evaluate(pipeline, resolved.spec.evaluate, policies={job.learner: pipeline.policy},
                                  on_step=on_step)[job.learner]
            result["test_success"] = evaluation.success_within(3)
        elif job.kind == "cases":
            learned = pipeline.policy.state_dict()
            result["test_cases"] = _test_cases(pipeline, job, task, on_step)
            for other in job.test_simulators:
                spec = protocol_spec(job)
                spec["simulator"] = {"plugin": other}
                twin = Pipeline(load_spec_text(yaml.safe_dump(spec), file=f"<conveyor protocol {other}>"))
                try:
                    twin.policy.load_state_dict(learned)
                    other_task = twin.task
                    assert isinstance(other_task, ConveyorPickPlaceTask)
                    result[f"test_cases_{other}"] = _test_cases(twin, job, other_task, None)
                finally:
                    twin.close()
        first = [s for s in steps if s["decision"] == 0 and "true_shape" in s]  # the pre-pick decision's state
        result["perception"] = [[int(s[f"true_{k}"]), int(s[f"perceived_{k}"])] for s in first
                                for k in ("shape", "speed", "alignment")]
        return result
    finally:
        pipeline.close()


def _test_cases(pipeline: Any, job: Job, task: Any, on_step: Any) -> list[float]:
    """Success on each of the five random test cases (``job.tests`` objects each, seeded by the job's seed)."""
    from manipipe.core.protocols import evaluate
    from manipipe.core.types import Scenario

    from .task import random_test_case

    spec = pipeline.resolved.spec.evaluate
    rates = []
    for case in range(1, 6):
        scenarios = []
        for i, goal in enumerate(random_test_case(case, job.tests, np.random.default_rng([job.seed, case]))):
            pre_pick, pick = task.best_actions(goal)
            scenarios.append(Scenario(name=f"case{case}-{i:03d}", goal=replace(goal, best_pre_pick=pre_pick,
                                                                                 best_pick=pick),
                                      seed=10_000 * case + 100 * job.seed + i))
        evaluation = evaluate(pipeline, spec, policies={job.learner: pipeline.policy}, scenarios=scenarios,
                              on_step=on_step)[job.learner]
        rates.append(evaluation.success_within(3))
    return rates


def _jobs(simulator: str, size: ProtocolSize, learners: Sequence[str]) -> list[Job]:
    jobs = [Job(kind="condition", simulator=simulator, learner=learner, reward="paper", seed=seed,
                episodes=size.train_episodes, tests=size.test_episodes, condition=(shape, speed, alignment))
            for learner in learners for shape in size.shapes for speed in size.speeds for alignment in size.alignments
            for seed in size.seeds]
    jobs += [Job(kind="curve", simulator=simulator, learner=learner, reward=reward, seed=seed,
                 episodes=size.curve_episodes, tests=1)
             for learner in learners for reward in REWARDS for seed in size.seeds]
    jobs += [Job(kind="cases", simulator=simulator, learner=learner, reward="paper", seed=seed,
                 episodes=size.finetune_episodes, tests=size.test_objects, test_simulators=size.test_simulators)
             for learner in learners for seed in size.seeds]
    return jobs


def _ignore_interrupts() -> None:
    """A worker's initializer: an interrupt is the main process's to handle (it stops the workers)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _job_key(job: dict[str, Any]) -> str:
    return json.dumps(job, sort_keys=True)


def read_journal(journal: Path) -> dict[str, dict[str, Any]]:
    """The finished jobs a journal holds, by job (a line cut short by a kill is left out: that job runs again)."""
    done: dict[str, dict[str, Any]] = {}
    if journal.is_file():
        for line in journal.read_text(encoding="utf-8").splitlines():
            try:
                with_result = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(with_result, dict) and isinstance(with_result.get("job"), dict):
                done[_job_key(with_result["job"])] = with_result
    return done


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued jobs and end the workers now (the running jobs are lost; their results were not in)."""
    workers = list((pool._processes or {}).values())  # the executor has no public way to end its workers
    pool.shutdown(wait=False, cancel_futures=True)
    for process in workers:
        if process.is_alive():
            process.terminate()
    for process in workers:
        process.join(timeout=10)
        if process.is_alive():
            process.kill()
            process.join(timeout=5)


def run_protocol(simulator: str, out: Path, *, size: ProtocolSize = FullSize, workers: int = 2,
                 learners: Sequence[str] = LEARNERS, progress: Callable[[int, int], None] | None = None,
                 ) -> dict[str, Any]:
    """Run every job (``workers`` processes), write ``tables.json``, ``tables.md`` and figures under ``out``.

    Each finished job is appended to ``out/jobs.jsonl`` (flushed) as it finishes; jobs already there
    (a previous, interrupted run) are not run again.

    Raises:
        KeyboardInterrupt: after an interrupt has cancelled the queued jobs and ended the workers (the
            finished jobs are in the journal).
    """
    out.mkdir(parents=True, exist_ok=True)
    journal = out / "jobs.jsonl"
    done = read_journal(journal)
    jobs = _jobs(simulator, size, learners)
    pending = [job for job in jobs if _job_key(asdict(job)) not in done]
    started = time.perf_counter()
    finished = len(jobs) - len(pending)
    if progress is not None:
        progress(finished, len(jobs))
    if pending:
        import multiprocessing

        context = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(max_workers=max(1, workers), mp_context=context, initializer=_ignore_interrupts)
        try:
            with journal.open("a", encoding="utf-8") as log:
                for stage in (("condition", "curve"), ("cases",)):  # Table VII starts from the condition tables
                    futures = [pool.submit(run_job, job, _initial_table(job, done)) for job in pending
                               if job.kind in stage]
                    for future in as_completed(futures):
                        result = json.loads(json.dumps(result_of(future)))  # as the journal holds it (tuples: lists)
                        log.write(json.dumps(result) + "\n")
                        log.flush()
                        done[_job_key(result["job"])] = result
                        finished += 1
                        if progress is not None:
                            progress(finished, len(jobs))
        except BaseException:
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)
    results = [done[_job_key(asdict(job))] for job in jobs]
    tables = summarise(results, simulator=simulator, size=size, learners=learners,
                       wall_s=time.perf_counter() - started, workers=workers)
    from manipipe.core.rundir import atomic_write_text

    atomic_write_text(out / "tables.json", json.dumps(tables, indent=2) + "\n")
    figures = write_curves(results, out / "figures", learners=learners)
    atomic_write_text(out / "tables.md", markdown(tables, figures=[p.relative_to(out) for p in figures]))
    return tables


def result_of(future: Any) -> dict[str, Any]:
    """A finished job's result."""
    return dict(future.result())


def _initial_table(job: Job, done: dict[str, dict[str, Any]]) -> dict[str, Any] | None:
    """A ``cases`` job's starting Q-table: the union of its learner's per-condition tables of its seed."""
    if job.kind != "cases":
        return None
    tables = [r["q_table"] for r in done.values() if r["job"]["kind"] == "condition"
              and r["job"]["learner"] == job.learner and r["job"]["seed"] == job.seed and "q_table" in r]
    return merge_tables(tables) if tables else None


def _stats(values: Sequence[float]) -> dict[str, float | int | None]:
    if not values:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    array = np.asarray(values, dtype=float)
    return {"mean": float(array.mean()), "std": float(array.std(ddof=1)) if len(array) > 1 else 0.0,
            "min": float(array.min()), "max": float(array.max()), "n": len(array)}


def summarise(results: Sequence[dict[str, Any]], *, simulator: str, size: ProtocolSize, learners: Sequence[str],
              wall_s: float, workers: int) -> dict[str, Any]:
    """Every table's cells (mean and spread over seeds), beside the paper's, as JSON."""
    from .paper import INDIVIDUAL, PAPER_AVERAGE, RANDOM_CASES, TABLE_OF, TRAINING_HOURS

    individual: dict[str, Any] = {}
    per_class_wall: dict[str, dict[str, float]] = {}
    for learner in learners:
        for speed in size.speeds:
            rows = {}
            for shape in size.shapes:
                cells = {}
                for phase in ("train", "test"):
                    for index, alignment in enumerate(ALIGNMENTS):
                        if alignment not in size.alignments:
                            continue
                        values = [r[f"{phase}_success"] for r in results if r["job"]["kind"] == "condition"
                                  and r["job"]["learner"] == learner and r["job"]["condition"] == [shape, speed,
                                                                                                   alignment]]
                        cells[f"{phase}_{alignment}"] = {**_stats(values),
                                                         "paper": INDIVIDUAL[learner][speed][phase][shape][index]}
                rows[shape] = cells
            individual[f"{learner}/{speed}"] = {"table": TABLE_OF[(learner, speed)], "rows": rows}
        for shape in size.shapes:
            walls = [r["train_wall_s"] for r in results if r["job"]["kind"] == "condition"
                     and r["job"]["learner"] == learner and r["job"]["condition"][0] == shape]
            seeds = max(1, len(size.seeds))
            per_class_wall.setdefault(learner, {})[shape] = float(sum(walls)) / seeds
    random: dict[str, Any] = {}
    for learner in learners:
        runs = [r for r in results if r["job"]["kind"] == "cases" and r["job"]["learner"] == learner]
        for engine, key in ((simulator, "test_cases"), *((e, f"test_cases_{e}") for e in size.test_simulators)):
            found = [r[key] for r in runs if key in r]
            cases = [_stats([rates[c] for rates in found]) | {"paper": RANDOM_CASES[learner][c]} for c in range(5)]
            average = _stats([float(np.mean(rates)) for rates in found])
            random[f"{learner} on {engine}"] = {"cases": cases,
                                                "average": average | {"paper": PAPER_AVERAGE[learner]},
                                                "train_success": _stats([r["train_success"] for r in runs])}
    curves: dict[str, Any] = {}
    for learner in learners:
        for reward in REWARDS:
            runs = [r for r in results if r["job"]["kind"] == "curve" and r["job"]["learner"] == learner
                    and r["job"]["reward"] == reward]
            curves[f"{learner}/{reward}"] = {"train_success": _stats([r["train_success"] for r in runs]),
                                             "last_third": _stats([float(np.mean(r["train_curve"][
                                                 2 * len(r["train_curve"]) // 3:] or [0])) for r in runs])}
    sim = sum(r["train_sim_s"] for r in results)
    train_wall = sum(r["train_wall_s"] for r in results)
    planning = [t for r in results for t in r["planning_time"]]
    pairs = np.array([p for r in results for p in r["perception"]], dtype=int).reshape(-1, 3, 2) \
        if any(r["perception"] for r in results) else np.zeros((0, 3, 2), dtype=int)
    perception = {}
    for k, (name, classes) in enumerate((("shape", SHAPES), ("speed", SPEEDS), ("alignment", ALIGNMENTS))):
        matrix = np.zeros((len(classes), len(classes) + 1), dtype=int)
        for true, seen in pairs[:, k]:
            matrix[true, min(seen, len(classes))] += 1
        total = int(matrix.sum())
        perception[name] = {"classes": list(classes), "confusion": matrix.tolist(),
                            "accuracy": float(np.trace(matrix[:, : len(classes)]) / total) if total else None}
    targets = _targets(random, simulator=simulator, others=size.test_simulators, per_class=per_class_wall,
                       ratio=sim / train_wall if train_wall > 0 else None, workers=workers)
    return {
        "simulator": simulator, "size": asdict(size), "workers": workers, "wall_s": wall_s, "targets": targets,
        "train_wall_s": train_wall,
        "individual": individual, "random": random, "curves": curves,
        "training_wall_per_class_s": per_class_wall, "paper_training_hours_per_class": list(TRAINING_HOURS),
        "sim_seconds_per_wall_second": sim / train_wall if train_wall > 0 else None,
        "planning_time_s": _stats(planning) | ({"median": float(np.median(planning)),
                                                 "p95": float(np.percentile(planning, 95))} if planning else {}),
        "perception": perception,
    }


TARGETS = {"q_learning": 0.97, "sarsa": 0.90}
"""The issue's targets: average success over the five random test cases (the paper: 93 % and 80 %)."""


def _targets(random: dict[str, Any], *, simulator: str, others: Sequence[str], per_class: dict[str, dict[str, float]],
             ratio: float | None, workers: int) -> list[dict[str, Any]]:
    """Each target with what was measured and whether it is met."""
    rows: list[dict[str, Any]] = []
    for learner, target in TARGETS.items():
        entry = random.get(f"{learner} on {simulator}")
        mean = None if entry is None else entry["average"]["mean"]
        rows.append({"target": f"{learner} >= {100 * target:.0f} % over test cases 1-5 on {simulator}",
                     "measured": mean, "met": mean is not None and mean >= target})
        for other in others:
            twin = random.get(f"{learner} on {other}")
            theirs = None if twin is None else twin["average"]["mean"]
            gap = None if theirs is None or mean is None else abs(theirs - mean)
            rows.append({"target": f"{learner} on {other} within 5 points of {simulator}", "measured": gap,
                         "met": gap is not None and gap <= 0.05})
    for learner, classes in per_class.items():
        longest = max(classes.values()) / max(1, workers) if classes else None
        rows.append({"target": f"{learner}: training per object class <= 5 min on {workers} cores",
                     "measured": longest, "met": longest is not None and longest <= 300.0})
    rows.append({"target": "physics faster than real time while training", "measured": ratio,
                 "met": ratio is not None and ratio > 1.0})
    return rows


def _cell(entry: dict[str, Any]) -> str:
    if entry.get("mean") is None:
        return f"- ({100 * entry['paper']:.0f} %)"
    spread = f" ± {100 * entry['std']:.0f}" if entry["n"] > 1 else ""
    return f"{100 * entry['mean']:.0f}{spread} ({100 * entry['paper']:.0f})"


def markdown(tables: dict[str, Any], *, figures: Sequence[Path] = ()) -> str:
    """The tables as Markdown, every cell ours (mean ± sd over seeds) with the paper's in brackets."""
    from .paper import REWARD_SCHEMES

    size = tables["size"]
    lines = [f"# The conveyor paper's tables on {tables['simulator']}", "",
             f"Seeds {size['seeds']}; per condition {size['train_episodes']} training and {size['test_episodes']} "
             f"test episodes; {size['curve_episodes']} training episodes over all conditions per reward scheme for "
             f"Fig. 9-10; {size['test_objects']} objects per random test case (the paper: 50). Each cell: our "
             "success in % (mean ± sd over seeds) and the paper's in brackets. One episode = one object.", ""]
    for key, table in tables["individual"].items():
        learner, speed = key.split("/")
        lines += [f"## Table {table['table']}: {learner} at {speed} speed", "",
                  "| object | train left | train center | train right | test left | test center | test right |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for shape, cells in table["rows"].items():
            lines.append(f"| {shape} | " + " | ".join(_cell(cells[f"{p}_{a}"]) if f"{p}_{a}" in cells else "-"
                                                         for p in ("train", "test") for a in ALIGNMENTS) + " |")
        lines.append("")
    lines += ["## Table VII: random test cases", "",
              "| learner / reward | case 1 | case 2 | case 3 | case 4 | case 5 | average |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for key, entry in tables["random"].items():
        lines.append(f"| {key} | " + " | ".join(_cell(c) for c in entry["cases"]) + f" | {_cell(entry['average'])} |")
    lines += ["", "Each learner's Q-table for Table VII is the union of its per-condition tables (Tables I-VI), "
              f"trained on {size['finetune_episodes']} more episodes of random conditions, then tested (the same "
              "policy on every engine listed).", "",
              "## Reward schemes (Fig. 9-10): a fresh learner over all 27 conditions", "",
              "| learner / reward | training success (all episodes) | training success (last third) |",
              "| --- | --- | --- |"]
    for key, entry in tables["curves"].items():
        a, b = entry["train_success"], entry["last_third"]
        lines.append(f"| {key} | " + " | ".join("-" if e["mean"] is None else
                                                 f"{100 * e['mean']:.0f} ± {100 * (e['std'] or 0):.0f} %"
                                                 for e in (a, b)) + " |")
    lines += ["", "The paper gives Fig. 9-10 as images only: no numbers, and its text states no scale or episode "
              "count for them, so no paper values can be set beside ours; its text (Sec. V-C) says:", "",
              "| learner | the paper (Fig. 9-10, text) | ours: negative_bonus minus paper reward, last third |",
              "| --- | --- | --- |"]
    for learner, claim in REWARD_SCHEMES.items():
        plain, bonus = (tables["curves"].get(f"{learner}/{r}", {}).get("last_third", {}).get("mean") for r in REWARDS)
        gap = "-" if plain is None or bonus is None else f"{100 * (bonus - plain):+.0f} points"
        lines.append(f"| {learner} | {claim} | {gap} |")
    lines += ["", "## Targets", "", "| target | measured | met |", "| --- | --- | --- |"]
    for row in tables.get("targets", []):
        value = row["measured"]
        if value is None:
            shown = "-"
        elif "min" in row["target"]:
            shown = f"{value / 60:.1f} min"
        elif "points" in row["target"]:
            shown = f"{100 * value:.1f} points"
        elif "real time" in row["target"]:
            shown = f"{value:.1f} simulated s per wall s"
        else:
            shown = f"{100 * value:.1f} %"
        lines.append(f"| {row['target']} | {shown} | {'yes' if row['met'] else '**no**'} |")
    lines += ["", "## Cost", ""]
    hours = tables["paper_training_hours_per_class"]
    for learner, classes in tables["training_wall_per_class_s"].items():
        lines.append(f"- {learner}: training per object class (one seed, the sum over its conditions, one process): "
                     + ", ".join(f"{shape} {seconds / 60:.1f} min" for shape, seconds in classes.items())
                     + f" (paper: {hours[0]:g}-{hours[1]:g} h on an i7-3770)")
    ratio = tables["sim_seconds_per_wall_second"]
    lines.append(f"- physics: {ratio:.1f} simulated seconds per wall second while training" if ratio else
                 "- physics: not measured")
    plan = tables["planning_time_s"]
    if plan.get("n"):
        lines.append(f"- planning (OMPL RRT-Connect + simplification, per plan): median "
                     f"{1000 * plan['median']:.0f} ms, 95th percentile {1000 * plan['p95']:.0f} ms over "
                     f"{plan['n']} plans; each plan is charged "
                     "the task's planning_latency of belt motion")
    lines.append(f"- training time summed over every job (one process each): {tables['train_wall_s'] / 60:.1f} min; "
                 f"this invocation: {tables['wall_s'] / 60:.1f} min with {tables['workers']} workers (jobs found in "
                 "the journal are not run again)")
    lines += ["", "## Perception (test episodes, true x perceived)", ""]
    for name, entry in tables["perception"].items():
        accuracy = entry["accuracy"]
        lines += [f"{name}: accuracy {'-' if accuracy is None else f'{100 * accuracy:.1f} %'}", "",
                  "| true \\ perceived | " + " | ".join(entry["classes"]) + " | unknown |",
                  "| --- |" + " --- |" * (len(entry["classes"]) + 1)]
        lines += [f"| {c} | " + " | ".join(str(v) for v in row) + " |"
                  for c, row in zip(entry["classes"], entry["confusion"], strict=True)]
        lines.append("")
    if figures:
        lines += ["## Reward schemes (Fig. 9-10)", ""] + [f"![{p.stem}]({p.as_posix()})" for p in figures]
        lines += ["", "The paper's Fig. 9-10 have no numbers to draw beside these curves (see the reward-scheme "
                  "table above for what its text says)."]
    return "\n".join(lines) + "\n"


def write_curves(results: Sequence[dict[str, Any]], directory: Path, *, learners: Sequence[str]) -> list[Path]:
    """Fig. 9-10: moving success rate over training episodes, paper against negative_bonus reward, per learner."""
    from manipipe.core.figures import pyplot, save_figure

    from .paper import REWARD_SCHEMES

    plt = pyplot()
    written = []
    for learner in learners:
        figure, axis = plt.subplots(figsize=(6.0, 3.6))
        for reward in REWARDS:
            curves = [np.asarray(r["train_curve"], dtype=float) for r in results if r["job"]["kind"] == "curve"
                      and r["job"]["learner"] == learner and r["job"]["reward"] == reward and r["train_curve"]]
            if not curves:
                continue
            length = min(len(c) for c in curves)
            window = max(1, min(27, length // 3))  # a third of the curve at most: a short run still draws a line
            smooth = np.stack([np.convolve(c[:length], np.ones(window) / window, mode="valid") for c in curves])
            x = np.arange(window, length + 1)
            axis.plot(x, 100 * smooth.mean(axis=0), label=f"{reward} reward")
            axis.fill_between(x, 100 * smooth.min(axis=0), 100 * smooth.max(axis=0), alpha=0.2)
        axis.set_xlabel("training episode")
        axis.set_ylabel("success, moving mean (%)")
        axis.set_title(f"{learner}: reward schemes (mean, min-max over seeds)\nthe paper (text only, no numbers): "
                       f"{REWARD_SCHEMES.get(learner, '-')}", fontsize=8)
        axis.legend()
        figure.tight_layout()
        written.append(save_figure(figure, directory / f"reward_schemes_{learner}.png", dpi=120))
    return written


DEFAULT_OUT = Path("runs/conveyor_tables")
"""Where ``manipipe reproduce conveyor`` writes without ``--out``."""
STATE_FILE = "reproduction.json"
"""What marks a reproduction's directory: its simulator, size and learners (a ``--resume`` must match them)."""


def configure(parser: argparse.ArgumentParser) -> None:
    """The arguments of ``manipipe reproduce conveyor`` (and of ``python -m ...conveyor.protocol``)."""
    parser.add_argument("--simulator", choices=("mujoco", "pybullet"), default="mujoco")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help=f"a new (or empty) directory for the tables (default: {DEFAULT_OUT})")
    parser.add_argument("--resume", type=Path, default=None, metavar="DIR",
                        help="continue the interrupted reproduction in DIR (give the same options); its finished "
                        "jobs are not run again")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="processes, one job each (default: the cores)")
    parser.add_argument("--quick", action="store_true", help="a smoke run of about a minute (every table and "
                        "figure, numbers meaning nothing)")
    parser.add_argument("--seeds", type=int, nargs="+", default=None)
    parser.add_argument("--train-episodes", type=int, default=None)
    parser.add_argument("--test-episodes", type=int, default=None)
    parser.add_argument("--curve-episodes", type=int, default=None)
    parser.add_argument("--finetune-episodes", type=int, default=None)
    parser.add_argument("--test-objects", type=int, default=None)
    parser.add_argument("--test-on", nargs="*", default=None, choices=("mujoco", "pybullet"),
                        help="other engines the Table VII policies are tested on (default: pybullet)")


@dataclass(frozen=True)
class Calibration:
    """What one tiny real job cost on this machine, the basis of a full run's estimate.

    Attributes:
        episode_s: wall seconds per episode (training, in one process).
        job_s: wall seconds per job besides its episodes (building the pipeline, the first imports).
    """

    episode_s: float
    job_s: float


def calibrate(simulator: str) -> Calibration:
    """Time one real job of two training episodes and one test episode here (a few seconds)."""
    job = Job(kind="condition", simulator=simulator, learner="q_learning", reward="paper", seed=0, episodes=2,
              tests=1, condition=("cuboid", "medium", "center"))
    started = time.perf_counter()
    result = run_job(job)
    total = time.perf_counter() - started
    episode = float(result["train_wall_s"]) / max(1, int(result["train_episodes"]))
    return Calibration(episode_s=episode, job_s=max(0.0, total - float(result["train_wall_s"]) - episode))


def job_episodes(job: Job) -> int:
    """The episodes a job runs: its training, then its tests (Table VII: five cases on every engine)."""
    if job.kind == "condition":
        return job.episodes + job.tests
    if job.kind == "cases":
        return job.episodes + 5 * job.tests * (1 + len(job.test_simulators))
    return job.episodes  # a curve job is training only


def estimate_seconds(jobs: Sequence[Job], calibration: Calibration, workers: int) -> float:
    """Wall seconds of ``jobs`` on ``workers`` processes: the two stages (Table VII's jobs start after the rest)."""
    total = 0.0
    for stage in (("condition", "curve"), ("cases",)):
        costs = [calibration.job_s + calibration.episode_s * job_episodes(job) for job in jobs if job.kind in stage]
        if costs:
            total += max(sum(costs) / max(1, min(workers, len(costs))), max(costs))
    return total


def estimate_line(simulator: str, jobs: Sequence[Job], pending: Sequence[Job], calibration: Calibration,
                  workers: int, out: Path) -> str:
    """What a full run prints before it starts: its jobs, every kind counted, and its estimated wall time here."""
    seconds = estimate_seconds(pending, calibration, workers)
    kinds = ", ".join(f"{sum(j.kind == kind for j in pending)} {name}" for kind, name in (
        ("condition", "per-condition (Tables I-VI)"), ("curve", "reward-scheme (Fig. 9-10)"), ("cases", "Table VII")))
    plural = "s" if workers != 1 else ""
    return (f"conveyor protocol on {simulator}: {len(jobs)} jobs, {len(pending)} to run ({kinds}; "
            f"{sum(job_episodes(job) for job in pending)} episodes) on {workers} worker{plural}: estimated "
            f"{max(1, math.ceil(seconds / 60))} min on this machine (an estimate from one 3-episode job timed here: "
            f"{calibration.episode_s:.2f} s per episode and {calibration.job_s:.1f} s to set a job up, the other "
            f"engines' Table VII tests counted at the same rate), writing {out}")


def _size_of(args: argparse.Namespace) -> ProtocolSize:
    size = QUICK_ALL_TABLES if args.quick else FullSize
    changes = {k: v for k, v in (("train_episodes", args.train_episodes), ("test_episodes", args.test_episodes),
                                 ("curve_episodes", args.curve_episodes),
                                 ("finetune_episodes", args.finetune_episodes),
                                 ("test_objects", args.test_objects)) if v is not None}
    if args.seeds:
        changes["seeds"] = tuple(args.seeds)
    if args.test_on is not None:
        changes["test_simulators"] = tuple(e for e in args.test_on if e != args.simulator)
    return replace(size, **changes)


def _again(args: argparse.Namespace, out: Path) -> str:
    """The command that continues this reproduction in ``out``."""
    import shlex

    words = ["manipipe", "reproduce", "conveyor", "--simulator", args.simulator, *(["--quick"] if args.quick else [])]
    for flag, value in (("--train-episodes", args.train_episodes), ("--test-episodes", args.test_episodes),
                        ("--curve-episodes", args.curve_episodes), ("--finetune-episodes", args.finetune_episodes),
                        ("--test-objects", args.test_objects)):
        if value is not None:
            words += [flag, str(value)]
    if args.seeds:
        words += ["--seeds", *map(str, args.seeds)]
    if args.test_on is not None:
        words += ["--test-on", *args.test_on]
    if args.workers is not None:
        words += ["--workers", str(args.workers)]
    return " ".join(shlex.quote(w) for w in [*words, "--resume", str(out)])


def _identity(simulator: str, size: ProtocolSize) -> dict[str, Any]:
    identity: dict[str, Any] = json.loads(json.dumps({"reproduction": "conveyor", "simulator": simulator,
                                                      "size": asdict(size), "learners": list(LEARNERS)}))
    return identity


def _open_directory(args: argparse.Namespace, identity: dict[str, Any], expected: set[str]) -> Path:
    """The reproduction's directory: ``--resume``'s (checked), or a new or empty ``--out`` (made and marked).

    A directory with no state file whose journal holds only jobs of this protocol (``expected``, their
    keys; one written before there were state files) is taken as this reproduction's and marked.

    Raises:
        InputError: ``--out`` and ``--resume`` together; ``--out`` not empty, a file or not writable;
            ``--resume`` not a conveyor reproduction's directory, or one of other options.
    """
    from manipipe.core.errors import InputError
    from manipipe.core.rundir import atomic_write_text, check_output_directory, make_directory

    if args.resume is not None:
        if args.out is not None:
            raise InputError("--out and --resume: a resumed reproduction stays in its own directory; give one of them")
        state = args.resume / STATE_FILE
        journal = read_journal(args.resume / "jobs.jsonl") if args.resume.is_dir() else {}
        if not state.exists() and journal and set(journal) <= expected:  # one written before the state file
            atomic_write_text(state, json.dumps(identity, indent=2) + "\n")
        try:
            found = json.loads(state.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            raise InputError(f"--resume {args.resume}: not a conveyor reproduction's directory (no readable "
                             f"{STATE_FILE}); give the directory an interrupted `manipipe reproduce conveyor` "
                             "wrote") from None
        if found != identity:
            theirs = found.get("simulator") if isinstance(found, dict) else None
            raise InputError(f"--resume {args.resume}: was made with other options (--simulator {theirs}, its "
                             f"sizes in {STATE_FILE}); resume it with the options it was started with")
        return Path(args.resume)
    out = Path(args.out) if args.out is not None else DEFAULT_OUT
    if out.is_dir():
        try:
            crowded = any(out.iterdir())
        except OSError as error:
            raise InputError(f"--out {out}: cannot read it ({error.strerror or type(error).__name__})") from None
        if crowded:
            raise InputError(f"--out {out}: not empty; continue the reproduction there with --resume {out}, or "
                             "give a new --out")
    else:
        check_output_directory(out, option="--out", what="the reproduction")
        make_directory(out, what="the reproduction directory")
    try:
        atomic_write_text(out / STATE_FILE, json.dumps(identity, indent=2) + "\n")
    except OSError as error:
        raise InputError(f"--out {out}: cannot write there ({error.strerror or type(error).__name__})") from None
    return out


def run(args: argparse.Namespace) -> int:
    """Run the protocol as ``args`` say and print where the tables are; the exit code (130: interrupted)."""
    import os

    from manipipe.core.errors import InputError

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    workers = args.workers or os.cpu_count() or 1
    size = _size_of(args)
    jobs = _jobs(args.simulator, size, LEARNERS)
    out = _open_directory(args, _identity(args.simulator, size), {_job_key(asdict(job)) for job in jobs})
    done = read_journal(out / "jobs.jsonl")
    pending = [job for job in jobs if _job_key(asdict(job)) not in done]
    bar: Any = None
    try:
        if args.quick or not pending:
            quick = " (--quick)" if args.quick else ""
            print(f"conveyor protocol on {args.simulator}{quick}: {len(jobs)} jobs, {len(pending)} to run on "
                  f"{workers} worker{'s' if workers != 1 else ''}, writing {out}", file=sys.stderr, flush=True)
        else:
            print(f"conveyor protocol on {args.simulator}: timing one tiny job here to estimate the run ...",
                  file=sys.stderr, flush=True)
            calibration = calibrate(args.simulator)
            print(estimate_line(args.simulator, jobs, pending, calibration, workers, out), file=sys.stderr,
                  flush=True)
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc="conveyor protocol", unit="job", file=sys.stderr, dynamic_ncols=True)

        def progress(finished: int, total: int) -> None:
            bar.total = total
            bar.n = finished
            bar.refresh()

        run_protocol(args.simulator, out, size=size, workers=workers, progress=progress)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        kept = len(read_journal(out / "jobs.jsonl"))
        print(f"kept: {kept} of {len(jobs)} jobs finished, in {out / 'jobs.jsonl'}", flush=True)
        print(f"manipipe: interrupted; continue with: {_again(args, out)}", file=sys.stderr, flush=True)
        raise SystemExit(130) from None
    bar.close()
    print(f"tables: {out / 'tables.md'}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m manipipe.plugins.tasks.conveyor.protocol``: what ``manipipe reproduce conveyor`` runs."""
    parser = argparse.ArgumentParser(prog="python -m manipipe.plugins.tasks.conveyor.protocol",
                                     description="The conveyor paper's Tables I-VII and Fig. 9-10, ours beside theirs.")
    configure(parser)
    from manipipe.core.errors import InputError

    try:
        return run(parser.parse_args(argv))
    except InputError as error:  # as ``manipipe`` reports bad input: one line, exit 2
        print(f"manipipe: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
