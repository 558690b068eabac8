"""The ``manipipe`` command line.

Exit codes: 0 success, 2 bad input (spec, override, params, file, path), 1 anything else, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from . import __version__
from .errors import InputError, ManipipeError, SpecError

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose usage errors exit with code 2 on one line (argparse's own convention)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")



EXIT_CODES = ("exit codes: 0 success; 2 bad input (spec, override, params, file, option), one line per problem, "
              "nothing started; 1 anything else (MANIPIPE_DEBUG=1 shows a traceback); 130 interrupted (the resume "
              "command is printed). Leave a plugin out with -p no:NAME before the command.")
OVERRIDE_HELP = ("set a spec value, as in the spec: -o policy.params.alpha=0.3, -o 'evaluate.milestones=[6,12]' "
                 "(YAML values; list items by index: primitives.0.plugin); repeatable")


TOP_EPILOG = ("Each command that reads a spec or a recipe takes -o dotted.key=value (repeatable) to set one of its "
              "values, as in the file: -o policy.params.alpha=0.3, -o 'evaluate.milestones=[6,12]'. run and ablate "
              "write their run directories under runs/ (in the working directory) unless --out DIR. " + EXIT_CODES)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="manipipe", description="Compose, validate and run robot-learning manipulation pipelines.",
                     epilog=TOP_EPILOG)
    parser.add_argument("--version", action="version", version=f"manipipe {__version__}")
    parser.add_argument(
        "-p", dest="block", action="append", default=[], metavar="no:NAME",
        help="leave out a plugin, a component or kind:name (like pytest's -p no:NAME); repeatable",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    plugins = commands.add_parser(
        "plugins", epilog=EXIT_CODES, help="list every component the installed plugins provide")
    plugins.add_argument("--json", action="store_true", help="print a JSON list of objects")

    validate = commands.add_parser(
        "validate", epilog=EXIT_CODES, help="check pipeline specs; prints one line per problem")
    validate.add_argument("specs", nargs="+", metavar="SPEC")
    validate.add_argument("-o", dest="overrides", action="append", default=[], metavar="dotted.key=value",
                          help=OVERRIDE_HELP)

    schema = commands.add_parser(
        "schema", epilog=EXIT_CODES, help="print the JSON Schema of specs (plugin params included)")
    schema.add_argument("--output", type=Path, help="write it to a file instead")

    run = commands.add_parser(
        "run", epilog=EXIT_CODES, help="build a pipeline from a spec and run its train/evaluate protocols")
    run.add_argument("spec", metavar="SPEC")
    run.add_argument("-o", dest="overrides", action="append", default=[], metavar="dotted.key=value",
                     help=OVERRIDE_HELP)
    run.add_argument("--out", type=Path, default=None,
                     help="parent folder of run directories (default: runs, in the working directory)")
    run.add_argument("--resume", type=Path, metavar="RUN_DIR",
                     help="continue the run in RUN_DIR from its last training checkpoint (same spec and -o)")
    run.add_argument("--demonstrations", type=Path, metavar="DIR",
                     help="record the demonstration phase into DIR, or replay it from there when DIR already holds "
                     "this spec's (keyed by everything the phase depends on; the learner's params are not part of it)")
    run.add_argument("--workers", type=int, default=1, metavar="N",
                     help="run the evaluation episodes in N worker processes (default 1: in this one); the numbers "
                     "do not depend on N")
    ablate = commands.add_parser(
        "ablate", epilog=EXIT_CODES, help="run every cell x seed of the spec's ablate section, locally or on Ray")
    ablate.add_argument("spec", metavar="SPEC")
    ablate.add_argument("-o", dest="overrides", action="append", default=[], metavar="dotted.key=value",
                        help=OVERRIDE_HELP)
    ablate.add_argument("--out", type=Path, default=None,
                        help="parent folder of the ablation directory (default: runs)")
    ablate.add_argument("--workers", type=int, default=None, metavar="N",
                        help="runs at once (default: the cores here, or the Ray cluster's CPUs)")
    ablate.add_argument("--executor", choices=["local", "ray"], default="local",
                        help="local: a process per run; ray: Ray tasks (pip install 'manipipe[ray]')")
    ablate.add_argument("--address", default=None, metavar="ADDR",
                        help="with --executor ray: the cluster to join ('auto': the one this machine is in)")
    ablate.add_argument("--resume", type=Path, metavar="ABLATION_DIR",
                        help="rerun only the missing and failed runs of ABLATION_DIR (same spec and -o)")
    ablate.add_argument("--demonstrations", type=Path, metavar="DIR",
                        help="as for run: record each run's demonstration phase in DIR or replay it from there "
                        "(cells differing only in the learner share one recording per seed)")
    _add_reproductions(commands)
    _add_plugin_commands(commands)
    return parser


def _add_reproductions(commands: Any) -> None:
    """``manipipe reproduce NAME``: one subcommand per reproduction the applications register."""
    import importlib

    from manipipe.registry import get_registry

    entries = get_registry().reproductions()
    reproduce = commands.add_parser(
        "reproduce", epilog=EXIT_CODES, help="run a paper's evaluation with one command: "
        + (", ".join(entry.name for entry in entries) or "none installed"))
    names = reproduce.add_subparsers(dest="reproduction", metavar="NAME", parser_class=_Parser)
    for entry in entries:
        try:
            module = importlib.import_module(entry.module)
            sub = names.add_parser(entry.name, help=entry.help, epilog=EXIT_CODES)
            module.configure(sub)
        except Exception as error:  # a broken application must not break the other commands
            print(f"manipipe: warning: reproduction {entry.name!r} ({entry.module}) is unavailable: "
                  f"{type(error).__name__}: {error}", file=sys.stderr)
            continue
        sub.set_defaults(plugin_command=module.run)
    reproduce.set_defaults(reproduce_parser=reproduce)


def _add_plugin_commands(commands: Any) -> None:
    """The subcommands plugins register (``registry.add_command``); a plugin whose module fails is left out."""
    import importlib

    from manipipe.registry import get_registry

    for entry in get_registry().commands():
        if entry.name in COMMANDS or entry.name == "reproduce":
            continue
        try:
            module = importlib.import_module(entry.module)
            sub = commands.add_parser(entry.name, help=entry.help, epilog=EXIT_CODES)
            module.configure(sub)
        except Exception as error:  # a broken plugin command must not break the built-in ones
            print(f"manipipe: warning: command {entry.name!r} ({entry.module}) is unavailable: "
                  f"{type(error).__name__}: {error}", file=sys.stderr)
            continue
        sub.set_defaults(plugin_command=module.run)


def _block_list(args: argparse.Namespace) -> list[str]:
    return [item.removeprefix("no:") for item in args.block]


def _check_block_list(items: Sequence[str]) -> None:
    """Each ``-p`` item is ``no:NAME`` and NAME names something installed.

    Raises:
        InputError: an item without ``no:`` (``-p`` only leaves things out), or one that names nothing.
    """
    from manipipe.registry.manager import unknown_block_item

    for item in items:
        if not item.startswith("no:"):
            raise InputError(f"-p {item}: -p only leaves a plugin out, written -p no:NAME (as pytest's); "
                             f"did you mean -p no:{item}?")
        problem = unknown_block_item(item)
        if problem is not None:
            raise InputError(f"-p {item}: {problem}")


def _cmd_plugins(args: argparse.Namespace) -> int:
    from manipipe.registry import get_plugins

    loaded = get_plugins(block=_block_list(args))
    rows: list[dict[str, Any]] = []
    for entry in loaded.registry.entries():
        origin = entry.origin
        rows.append({
            "kind": entry.kind,
            "name": entry.name.split("@")[0],
            "origin": "built-in" if origin is not None and origin.builtin else "third-party",
            "plugin": origin.plugin if origin else None,
            "distribution": origin.distribution if origin else None,
            "version": origin.version if origin else None,
            "status": entry.status,
            "error": entry.error,
            "description": entry.description,
        })
    for failure in loaded.failures:
        rows.append({
            "kind": None, "name": None, "origin": "built-in" if failure.distribution == "manipipe" else "third-party",
            "plugin": failure.plugin, "distribution": failure.distribution, "version": failure.version,
            "status": "failed", "error": failure.error, "description": "",
        })
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    from rich.console import Console
    from rich.table import Table

    table = Table(title="manipipe components", show_lines=False)
    for column in ("kind", "name", "status", "origin", "description / error"):
        table.add_column(column)
    for row in rows:
        source = f"{row['distribution']} {row['version']}"
        detail = row["error"] or row["description"]
        style = None if row["status"] == "available" else "red"
        table.add_row(row["kind"] or "-", row["name"] or f"(plugin {row['plugin']})", row["status"], source,
                      detail, style=style)
    Console(width=max(120, Console().width)).print(table)
    return EXIT_OK


def _cmd_validate(args: argparse.Namespace) -> int:
    from .ablation import plan_ablation
    from .errors import SpecError
    from .spec import check_runnable, load_spec

    failed = False
    for path in args.specs:
        try:
            resolved = load_spec(path, overrides=args.overrides, block=_block_list(args))
            check_runnable(resolved)
            plan = (plan_ablation(path, overrides=args.overrides, block=_block_list(args))
                    if resolved.spec.ablate is not None else None)
        except SpecError as error:
            failed = True
            for problem in error.problems:
                print(problem, file=sys.stderr)
            continue
        sections = ", ".join(resolved.configs) or "no components"
        cells = f"; ablate: {len(plan.cells)} cells x {len(plan.seeds)} seeds" if plan is not None else ""
        print(f"{path}: ok ({resolved.spec.name}: {sections}{cells})")
    return EXIT_BAD_INPUT if failed else EXIT_OK


def _cmd_schema(args: argparse.Namespace) -> int:
    from .spec import spec_json_schema

    text = json.dumps(spec_json_schema(block=_block_list(args)), indent=2)
    if args.output is not None:
        try:
            args.output.write_text(text + "\n", encoding="utf-8")
        except OSError as error:
            raise InputError(f"--output {args.output}: cannot write the schema there "
                             f"({error.strerror or type(error).__name__})") from None
        print(f"wrote {args.output}")
    else:
        print(text)
    return EXIT_OK


def _cmd_run(args: argparse.Namespace) -> int:
    from .runner import run_spec

    if args.resume is not None and args.out is not None:
        raise InputError("--out and --resume: a resumed run stays in its own directory; give one of them")
    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: the number of evaluation processes must be 1 or more")
    return run_spec(Path(args.spec), overrides=args.overrides, out=args.out or Path("runs"), block=_block_list(args),
                    resume=args.resume, demonstrations=args.demonstrations, workers=args.workers)


def _cmd_ablate(args: argparse.Namespace) -> int:
    from .ablation import plan_ablation, run_ablation

    if args.resume is not None and args.out is not None:
        raise InputError("--out and --resume: a resumed ablation stays in its own directory; give one of them")
    plan = plan_ablation(args.spec, overrides=args.overrides, block=_block_list(args))
    return run_ablation(plan, out=args.out or Path("runs"), workers=args.workers, executor=args.executor,
                        address=args.address, resume=args.resume, demonstrations=args.demonstrations).code


COMMANDS = {"plugins": _cmd_plugins, "validate": _cmd_validate, "schema": _cmd_schema, "run": _cmd_run,
            "ablate": _cmd_ablate}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``manipipe`` command; returns the exit code."""
    try:
        parser = _build_parser()
        args = parser.parse_args(argv)
    except KeyboardInterrupt:  # while the plugins load: nothing has started
        print("manipipe: interrupted before the command started; nothing was done", file=sys.stderr)
        return 130
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        _check_block_list(args.block)
        if args.command == "reproduce" and getattr(args, "plugin_command", None) is None:
            args.reproduce_parser.print_help(sys.stderr)
            return EXIT_BAD_INPUT
        if args.command not in COMMANDS:
            return int(args.plugin_command(args))
        return COMMANDS[args.command](args)
    except SpecError as error:
        for problem in error.problems:
            print(problem, file=sys.stderr)
        return EXIT_BAD_INPUT
    except InputError as error:
        print(f"manipipe: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("manipipe: interrupted", file=sys.stderr)
        return 130
    except Exception as error:
        from .runner import interrupted_by

        if interrupted_by(error) is not None:  # Ctrl-C inside an import that turned it into an ImportError
            print("manipipe: interrupted", file=sys.stderr)
            return 130
        if isinstance(error, ManipipeError):
            print(f"manipipe: error: {error}", file=sys.stderr)
            return EXIT_FAILURE
        if os.environ.get("MANIPIPE_DEBUG"):
            raise
        print(f"manipipe: internal error: {type(error).__name__}: {error} (set MANIPIPE_DEBUG=1 for a traceback)",
              file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
