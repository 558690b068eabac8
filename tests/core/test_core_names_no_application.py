"""core/ is the framework: it names no application (the rope task and the conveyor live in plugins/tasks/)."""

from __future__ import annotations

import re

APPLICATION_WORDS = re.compile(r"\brope|dlo|overlap|\brho\b|conveyor", re.IGNORECASE)
"""What would name an application in core (``\\brope`` so that ``property`` does not count)."""


def test_no_file_in_core_names_an_application(repo):
    hits = []
    for path in sorted((repo / "core").rglob("*.py")):
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            if APPLICATION_WORDS.search(line):
                hits.append(f"{path.relative_to(repo)}:{number}: {line.strip()}")
    assert not hits, "core/ names an application:\n" + "\n".join(hits)


def test_core_imports_no_task_package(repo):
    imports = [f"{path.relative_to(repo)}" for path in sorted((repo / "core").rglob("*.py"))
               if "plugins.tasks" in path.read_text(encoding="utf-8")]
    assert not imports, f"core/ imports an application package: {imports}"
