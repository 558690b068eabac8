"""The DLO paper's reported results (Sec. VI), which the rope application's reports are set beside."""

from __future__ import annotations

from manipipe.core.types import PublishedResult

PAPER_RESULTS = {12: 0.767, 18: 0.867}
"""The DLO paper's success rates (DQN, 30 scenarios): 76.7 % within 12 steps, 86.7 % within 18."""
PAPER_TRANSITIONS = 500
"""The DLO paper's training budget: 200 demonstrated and 300 autonomous transitions."""

PAPER_DQN = PublishedResult(
    label="paper (DQN, real robot, < N steps)", short="paper DQN", success_within=PAPER_RESULTS,
    budget=PAPER_TRANSITIONS, failures="tangled: 4/30",
    summary="Paper (DQN, 200 + 300 transitions, 30 scenarios): 76.7 % within 12 (< 12 steps), 86.7 % within 18",
)
"""The paper's DQN on the real robot."""
