"""One ``contract_examples`` classmethod for every conveyor component (the kit's inputs of this domain)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

    from manipipe.core.testing import ContractExamples

__all__ = ["ConveyorContractExamples"]


class ConveyorContractExamples:
    """Mixed into the conveyor's components: the contract kit checks them on a cuboid's pass under the beams."""

    @classmethod
    def contract_examples(cls, rng: np.random.Generator) -> ContractExamples:
        """A cuboid's pass under the beams, its percept and the states it leads to (see :mod:`.contract_examples`)."""
        from .contract_examples import conveyor_examples  # imports the kit: only when a check asks

        return conveyor_examples(rng)
