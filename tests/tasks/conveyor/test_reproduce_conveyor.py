"""``manipipe reproduce conveyor``: the conveyor paper's protocol behind the core's ``reproduce`` command."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path


def test_reproduce_lists_both_papers() -> None:
    manipipe = str(Path(sys.executable).with_name("manipipe"))
    listed = subprocess.run([manipipe, "reproduce", "--help"], capture_output=True, text=True, check=False)
    assert listed.returncode == 0
    assert re.search(r"conveyor\s+the conveyor paper's Tables I-VII", listed.stdout)
    assert re.search(r"dlo\s+the DLO reshaping paper", listed.stdout)
    bare = subprocess.run([manipipe, "reproduce"], capture_output=True, text=True, check=False)
    assert bare.returncode == 2 and "NAME" in bare.stderr


def test_bad_workers_is_one_line(cli) -> None:
    code, _, err = cli("reproduce", "conveyor", "--quick", "--workers", "0")
    assert code == 2
    assert err.strip() == "manipipe: error: --workers must be at least 1, got 0"


def test_quick_conveyor_reproduction_writes_the_tables(cli, tmp_path) -> None:
    code, out, err = cli("reproduce", "conveyor", "--quick", "--workers", "2", "--out", str(tmp_path))
    assert code == 0, err
    assert f"tables: {tmp_path / 'tables.md'}" in out
    tables = (tmp_path / "tables.md").read_text()
    assert "Table I" in tables and "Table VII" in tables
