"""Shared fixtures: the repository root, the CLI in-process and the console script in a subprocess.

Tests import nothing from this folder: with ``--import-mode=importlib`` helpers are fixtures.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# The interrupt tests press Ctrl-C (SIGINT) on a manipipe process as a terminal does on a foreground one. A
# shell without job control starts a background job (`make test &`) with SIGINT ignored, and an ignored
# signal stays ignored through exec: the processes under test would never see the Ctrl-C. Give them the
# default a foreground command has (a handler, unlike SIG_IGN, is reset to the default on exec).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
MANIPIPE = Path(sys.executable).with_name("manipipe")

ONE_PROBLEM_LINE = r"^(?P<file>[^:\n]+):(?P<line>\d+):(?P<col>\d+): (?:(?P<field>[\w.\-\[\]]+): )?(?P<message>.+)$"
"""The one-line error format: ``FILE:LINE:COL: dotted.field[0].key: message``."""


@pytest.fixture(scope="session")
def repo() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture(scope="session")
def refused_params() -> Callable[[str, str, dict[str, object]], str]:
    """Build a component with bad params; returns the one-line refusal (fails unless it is one InputError line)."""
    from manipipe.core.errors import InputError
    from manipipe.registry import get_registry

    def refused(kind: str, name: str, params: dict[str, object]) -> str:
        with pytest.raises(InputError) as caught:
            get_registry().build(kind, name, params)
        message = str(caught.value)
        assert "\n" not in message, message
        return message

    return refused


@pytest.fixture(scope="session")
def problem_line() -> str:
    """The regular expression of one spec problem line."""
    return ONE_PROBLEM_LINE


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Callable[..., tuple[int, str, str]]:
    """Run ``manipipe ARGS`` in-process; returns (exit code, stdout, stderr)."""
    from manipipe.core.cli import main

    def run(*args: str) -> tuple[int, str, str]:
        code = main(list(args))
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture(scope="session")
def manipipe_cmd() -> Callable[..., subprocess.CompletedProcess[str]]:
    """Run the installed ``manipipe`` console script in a subprocess."""

    def run(*args: str, env: dict[str, str] | None = None, cwd: Path | None = None,
            ) -> subprocess.CompletedProcess[str]:
        full_env = {**os.environ, **(env or {})}
        return subprocess.run([str(MANIPIPE), *args], capture_output=True, text=True, env=full_env,
                              cwd=cwd or REPO, timeout=300, check=False)

    return run


def _interrupt_manipipe(args: list[str], *, ready: Callable[[], bool], cwd: Path | None = None,
                        env: dict[str, str] | None = None, wait_s: float = 120.0, finish_s: float = 120.0,
                        poll_s: float = 0.05, before: Callable[[subprocess.Popen[str]], None] | None = None,
                        ) -> subprocess.CompletedProcess[str]:
    """Run ``manipipe ARGS``; once ``ready()`` holds (at most ``wait_s``), SIGINT its main process only, as
    Ctrl-C or ``timeout -s INT`` does, and wait for it (``finish_s``). ``before(process)`` runs just before
    the signal (e.g. to list its workers). Fails if the command ended before it could be interrupted; a
    command still running at the end is killed."""
    process = subprocess.Popen([str(MANIPIPE), *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env)
    try:
        deadline = time.monotonic() + wait_s
        while not ready() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(poll_s)
        assert process.poll() is None, f"manipipe {' '.join(args)} ended before it could be interrupted"
        if before is not None:
            before(process)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=finish_s)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return subprocess.CompletedProcess(args, process.returncode, stdout, stderr)


@pytest.fixture(scope="session")
def interrupt_manipipe() -> Callable[..., subprocess.CompletedProcess[str]]:
    """:func:`_interrupt_manipipe`: a console-script run Ctrl-C'd once a condition holds."""
    return _interrupt_manipipe
