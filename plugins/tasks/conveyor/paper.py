"""The conveyor paper's reported results (Sec. V, Tables I-VII), which this application's reports are set beside.

Success rates as fractions. ``INDIVIDUAL[learner][speed][phase][shape]`` is the row of Tables I-VI
(``phase`` ``train`` or ``test``; each row left, centre, right); ``RANDOM_CASES[learner]`` is
Table VII's column (test cases 1-5).
"""

from __future__ import annotations

from manipipe.core.types import PublishedResult

__all__ = ["INDIVIDUAL", "PAPER_AVERAGE", "PAPER_RESULTS", "RANDOM_CASES", "REWARD_SCHEMES", "TABLE_OF",
           "TRAINING_HOURS"]

Row = tuple[float, float, float]

INDIVIDUAL: dict[str, dict[str, dict[str, dict[str, Row]]]] = {
    "q_learning": {
        "slow": {"train": {"cuboid": (0.89, 0.95, 0.91), "cylinder": (0.92, 0.91, 0.88), "sphere": (0.83, 0.88, 0.85)},
                 "test": {"cuboid": (0.95, 0.99, 0.96), "cylinder": (0.94, 0.93, 0.93), "sphere": (0.92, 0.95, 0.91)}},
        "medium": {"train": {"cuboid": (0.91, 0.93, 0.93), "cylinder": (0.89, 0.94, 0.90),
                             "sphere": (0.84, 0.90, 0.87)},
                   "test": {"cuboid": (0.96, 0.98, 0.96), "cylinder": (0.96, 0.99, 0.97),
                            "sphere": (0.93, 0.94, 0.94)}},
        "fast": {"train": {"cuboid": (0.91, 0.95, 0.96), "cylinder": (0.93, 0.91, 0.90), "sphere": (0.78, 0.83, 0.85)},
                 "test": {"cuboid": (0.97, 0.99, 0.95), "cylinder": (0.95, 0.95, 0.96), "sphere": (0.90, 0.91, 0.93)}},
    },
    "sarsa": {
        "slow": {"train": {"cuboid": (0.83, 0.81, 0.80), "cylinder": (0.82, 0.80, 0.78), "sphere": (0.80, 0.79, 0.79)},
                 "test": {"cuboid": (0.82, 0.82, 0.80), "cylinder": (0.80, 0.81, 0.78), "sphere": (0.78, 0.79, 0.77)}},
        "medium": {"train": {"cuboid": (0.81, 0.78, 0.75), "cylinder": (0.80, 0.78, 0.76),
                             "sphere": (0.77, 0.77, 0.73)},
                   "test": {"cuboid": (0.79, 0.77, 0.73), "cylinder": (0.78, 0.80, 0.77),
                            "sphere": (0.78, 0.77, 0.72)}},
        "fast": {"train": {"cuboid": (0.79, 0.78, 0.72), "cylinder": (0.77, 0.78, 0.73), "sphere": (0.75, 0.72, 0.71)},
                 "test": {"cuboid": (0.78, 0.78, 0.71), "cylinder": (0.78, 0.77, 0.72), "sphere": (0.76, 0.71, 0.69)}},
    },
}
"""Tables I-VI."""

TABLE_OF = {("q_learning", "slow"): "I", ("q_learning", "medium"): "II", ("q_learning", "fast"): "III",
            ("sarsa", "slow"): "IV", ("sarsa", "medium"): "V", ("sarsa", "fast"): "VI"}
"""Which paper table holds each learner and speed."""

RANDOM_CASES: dict[str, tuple[float, float, float, float, float]] = {
    "q_learning": (0.93, 0.95, 0.99, 0.83, 0.97),
    "sarsa": (0.82, 0.81, 0.80, 0.77, 0.81),
}
"""Table VII: success over the five random test cases (50 objects each)."""

PAPER_AVERAGE = {"q_learning": 0.93, "sarsa": 0.80}
"""The averages the paper states for Table VII ("around 93 %" and "around 80 %")."""

TRAINING_HOURS = (4.0, 5.0)
"""The paper's training time per object class (Intel Core i7-3770 @ 3.40 GHz, 12 GB)."""

PAPER_RESULTS = [
    PublishedResult(label="paper Q-learning (V-REP, Table VII mean)", short="paper Q", success_within={2: 0.93},
                    summary="Paper: Q-learning 93 % average over the five random test cases (Table VII)"),
    PublishedResult(label="paper SARSA (V-REP, Table VII mean)", short="paper SARSA", success_within={2: 0.80},
                    summary="Paper: SARSA 80 % average over the five random test cases (Table VII)"),
]
"""The paper's Table VII averages as report rows (success within the episode's two decisions)."""

REWARD_SCHEMES: dict[str, str] = {
    "q_learning": "the variant trained with negative and bonus rewards performs better (Fig. 9)",
    "sarsa": "ups and downs of both schemes, neither clearly ahead (Fig. 10)",
}
"""Fig. 9-10 as the paper's text states them (Sec. V-C): the figures are images with no numbers and no scale
given in the text, so only these statements can be set beside our curves."""
