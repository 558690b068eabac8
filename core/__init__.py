"""manipipe core: interfaces, specs, the generic episode loop and protocols, CLI and contract-test kit."""

__version__ = "0.1.0"
