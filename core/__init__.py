"""manipipe core: interfaces, specs, domain math, the pipeline loop, CLI and contract-test kit.

Importing it registers the Gymnasium environment ``manipipe/RopeReshape-v0`` (built lazily).
"""

__version__ = "0.1.0"


def _register_gym_env() -> None:
    import gymnasium

    if "manipipe/RopeReshape-v0" not in gymnasium.registry:
        gymnasium.register(id="manipipe/RopeReshape-v0", entry_point="manipipe.core.gym_env:RopeReshapeEnv")


_register_gym_env()
