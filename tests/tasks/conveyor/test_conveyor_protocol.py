"""The paper's protocol at its smoke size: real jobs in worker processes, tables beside the paper's, resumption."""

from __future__ import annotations

import json
from pathlib import Path

from manipipe.plugins.tasks.conveyor.protocol import QUICK, merge_tables, run_protocol


def test_the_quick_protocol_writes_every_table_beside_the_papers(tmp_path: Path) -> None:
    calls: list[tuple[int, int]] = []
    tables = run_protocol("mujoco", tmp_path, size=QUICK, workers=2, progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (8, 8)
    markdown = (tmp_path / "tables.md").read_text()
    assert "## Table II: q_learning at medium speed" in markdown and "## Table V: sarsa at medium speed" in markdown
    assert "| cuboid | - | " in markdown and "(93)" in markdown and "(98)" in markdown  # paper: train / test centre
    assert "## Table VII" in markdown and "q_learning on mujoco" in markdown and "(83)" in markdown
    assert "## Targets" in markdown and "simulated s per wall s" in markdown
    assert (tmp_path / "figures" / "reward_schemes_q_learning.png").is_file()
    cell = tables["individual"]["q_learning/medium"]["rows"]["cuboid"]["test_center"]
    assert cell["n"] == 1 and 0.0 <= cell["mean"] <= 1.0 and cell["paper"] == 0.98
    assert tables["sim_seconds_per_wall_second"] > 1.0
    assert tables["perception"]["shape"]["accuracy"] == 1.0
    journal = (tmp_path / "jobs.jsonl").read_text().splitlines()
    assert len(journal) == 8
    # A second run finds every job in the journal: nothing runs again, the same tables come out.
    again = run_protocol("mujoco", tmp_path, size=QUICK, workers=2)
    assert (tmp_path / "jobs.jsonl").read_text().splitlines() == journal
    assert again["individual"] == tables["individual"] and again["random"] == tables["random"]


def test_merged_q_tables_keep_every_state() -> None:
    def table(keys: list[bytes], rows: list[list[float]], step: int) -> dict[str, object]:
        offsets = [0]
        for key in keys:
            offsets.append(offsets[-1] + len(key))
        return {"keys": list(b"".join(keys)), "offsets": offsets, "values": rows, "step": step, "n_actions": 2}

    merged = merge_tables([table([b"aa", b"bb"], [[1, 2], [3, 4]], 5), table([b"cc", b"aa"], [[5, 6], [3, 0]], 2)])
    keys = bytes(merged["keys"])
    assert merged["step"] == 7 and merged["values"].shape == (3, 2)
    found = {keys[int(a):int(b)]: list(row) for a, b, row in zip(merged["offsets"][:-1], merged["offsets"][1:],
                                                                  merged["values"], strict=True)}
    assert found == {b"aa": [2.0, 1.0], b"bb": [3.0, 4.0], b"cc": [5.0, 6.0]}
    assert json.dumps(found.keys().__len__()) == "3"
