"""``manipipe reproduce dlo --quick``: the paper's evaluation as an ablation, end to end at smoke size.

Real MuJoCo (10-segment rope), the real TorchRL DQN and tabular Q-learning, 3 seeds on 2 local
workers: every run finishes, the reproduction sets each policy's success over the seeds beside the
paper's on both protocols, draws the DQN's budget curve and links its Q-value montages and
binarized sequences; the demonstrations are recorded once per seed and replayed into the other learner.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

MANIPIPE = str(Path(sys.executable).with_name("manipipe"))


def test_quick_reproduction(tmp_path: Path) -> None:
    done = subprocess.run([MANIPIPE, "reproduce", "dlo", "--quick", "--workers", "2", "--out", str(tmp_path)],
                          capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"}, timeout=900,
                          check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    directory = Path(done.stdout.splitlines()[0].removeprefix("ablation directory: "))
    state = json.loads((directory / "ablation.json").read_text())
    assert [(r["labels"]["policy"], r["seed"], r["status"]) for r in state["runs"]] == [
        (p, s, "ok") for p in ("dqn", "q_learning") for s in (7, 8, 9)]
    text = (directory / "reproduction.md").read_text()
    for protocol in ("paper", "held_out"):
        section = text.split(f"### Protocol `{protocol}`")[1].split("###")[0]
        for policy in ("dqn", "q_learning", "random", "random_free_point"):
            assert f"| `{policy}` | 3 |" in section, section
        assert "paper (DQN" in section
    assert (directory / "figures" / "dqn_budget_curve.png").stat().st_size > 1000
    assert "## Fig. 4" in text and "## Fig. 7-8" in text
    for link in [line[line.index("(") + 1:-1] for line in text.splitlines() if line.startswith("![")]:
        assert (directory / link).is_file(), link
    recorded = sorted((tmp_path / "demonstrations").iterdir())
    assert len(recorded) == 3, "one demonstration log per seed, shared by both learners"
    replayed = [r for r in state["runs"] if r["labels"]["policy"] == "q_learning"]
    for run in replayed:
        assert "replaying" in (directory / "logs" / f"{run['key']}.log").read_text()
