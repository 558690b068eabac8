"""manipipe core: interfaces, specs, domain math, CLI and contract-test kit."""

__version__ = "0.1.0"
