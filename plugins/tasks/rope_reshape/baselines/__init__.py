"""The rope paper's baselines and the oracle demonstrator (they read the rope state's grids and paths)."""
