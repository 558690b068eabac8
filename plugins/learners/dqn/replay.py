r"""Prioritized experience replay samplers in pure PyTorch for TorchRL replay buffers.

Both samplers follow Schaul, Quan, Antonoglou and Silver, "Prioritized Experience Replay", ICLR 2016
(arXiv:1511.05952). Let :math:`\delta_i` be the last TD error reported for transition :math:`i` and :math:`N` the
number of transitions in the buffer (``len(storage)``).

**Proportional prioritization** (:class:`ProportionalPrioritizedSampler`)::

    p_i  = |delta_i| + eps
    P(i) = p_i ** alpha / sum_k p_k ** alpha

**Rank-based prioritization** (:class:`RankBasedPrioritizedSampler`), the variant used by the DLO paper
("stochastic rank-based prioritization, approximated with a power-law distribution")::

    rank(i) = position of i when the buffer is sorted by |delta| in descending order (rank 1 = largest |delta|)
    p_i     = 1 / rank(i)
    P(i)    = p_i ** alpha / sum_k p_k ** alpha  =  rank(i) ** -alpha / sum_{r=1..N} r ** -alpha

Rank-based sampling depends on the *order* of the priorities only, so it is invariant to any strictly increasing
transform of them (rescaling, squaring, ...) and insensitive to outliers. Items with equal priority (for instance
freshly inserted ones, which all carry the maximum priority) share the mean of the power-law mass of the ranks they
span, so the distribution does not depend on where items sit in the storage.

**Importance-sampling weights** (both samplers), normalised by the largest weight over the buffer::

    w_i = (N * P(i)) ** -beta / max_j (N * P(j)) ** -beta  =  (P(i) / min_j P(j)) ** -beta

**Stratified sampling** (``stratified=True``, as in Schaul et al.): the cumulative distribution of ``P`` is split into
``batch_size`` segments of equal probability mass and one item is drawn from each segment; for the rank-based sampler
the cumulative distribution runs over the ranks (each segment is a band of the power law), for the proportional sampler
it runs over the storage order (the layout of Schaul et al.'s sum tree). The batch is then shuffled, so every batch
slot has marginal distribution ``P`` exactly, the same as with i.i.d. draws (``stratified=False``); stratification
only lowers the variance of the batch composition.

New items get the largest priority seen so far (initially ``initial_priority``), so that each is replayed soon with
high probability. Sampling uses the sampler's own :class:`torch.Generator` (``seed`` argument), independent of the
global torch RNG and of the buffer's generator.

**TorchRL integration.** The samplers subclass :class:`torchrl.data.replay_buffers.samplers.PrioritizedSampler`
(TorchRL's own version needs its compiled segment trees, which do not load against every torch build), without
calling its constructor and overriding every method that touches the trees, so that
``TensorDictReplayBuffer(..., sampler=sampler, priority_key="td_error")`` treats them as prioritized:

* ``buffer.sample()`` puts the weights in the sample under ``"priority_weight"`` (:data:`PRIORITY_WEIGHT_KEY`) and
  the storage indices under ``"index"``; TorchRL's ``DQNLoss`` reads ``"priority_weight"`` by default.
* ``buffer.update_tensordict_priority(sample)`` reads ``sample["td_error"]`` (reduced over trailing dimensions with
  ``reduction``) and calls :meth:`PrioritizedSamplerBase.update_priority`.
* TorchRL's ``DQNLoss`` writes the *squared* TD error ``delta ** 2`` under ``"td_error"``: pass
  ``squared_td_error=True`` so that the proportional sampler uses ``p_i = |delta_i| + eps`` (the rank-based sampler
  is unaffected either way).
* ``beta`` (and ``alpha``) are plain settable properties; TorchRL's ``LinearScheduler(buffer, "beta", ...)`` anneals
  them.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping
from multiprocessing.context import get_spawning_popen
from os import PathLike
from pathlib import Path
from typing import Any, ClassVar, Final

import torch
from torchrl.data.replay_buffers.samplers import PrioritizedSampler
from torchrl.data.replay_buffers.storages import Storage

__all__ = [
    "INDEX_KEY",
    "PRIORITY_WEIGHT_KEY",
    "PrioritizedSamplerBase",
    "ProportionalPrioritizedSampler",
    "RankBasedPrioritizedSampler",
]

PRIORITY_WEIGHT_KEY: Final = "priority_weight"
"""Info-dict key of the importance-sampling weights; ``TensorDictReplayBuffer.sample()`` copies it into the sample."""

INDEX_KEY: Final = "index"
"""Key under which TorchRL's replay buffers store the sampled storage indices in the info dict and the sample."""

STATE_SCHEMA_VERSION: Final = 1
"""Version of the :meth:`PrioritizedSamplerBase.state_dict` layout."""

_STATE_FILENAME: Final = "sampler_state.pt"
_REDUCTIONS: Final = frozenset({"max", "min", "mean", "median", "sum"})
_UNSET: Final = -1.0  # priority of a slot that never received one


def _check_non_negative(name: str, owner: str, value: float) -> float:
    """Return ``value`` as a float after checking that it is finite and non-negative."""
    value = float(value)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{owner}: {name} must be finite and >= 0, got {value}")
    return value


class PrioritizedSamplerBase(PrioritizedSampler):  # type: ignore[misc]  # torchrl ships no type information
    """Shared machinery of the pure-PyTorch prioritized samplers.

    Stores one priority per storage slot in a flat tensor (the value as reported, i.e. ``|delta|``, or ``delta ** 2``
    with ``squared_td_error=True``); subclasses turn the priorities of the filled slots into the sampling distribution
    in :meth:`_layout`. Only one-dimensional storages are supported.

    Args:
        max_capacity: Number of priority slots; at least the capacity of the storage.
        alpha: Prioritization exponent; ``0`` gives uniform sampling.
        beta: Importance-sampling exponent; ``0`` gives unit weights, ``1`` full bias correction.
        stratified: Draw one item from each of ``batch_size`` segments of equal probability mass (Schaul et al.)
            instead of i.i.d. draws. Both give every batch slot the marginal distribution ``P``.
        squared_td_error: The reported priorities are squared TD errors ``delta ** 2`` (what TorchRL's ``DQNLoss``
            writes under ``"td_error"``); the sampler uses their square root as ``|delta|``.
        initial_priority: Priority of new items before any priority has been seen.
        seed: Seed of the sampler's own random generator; ``None`` draws a non-deterministic seed.
        dtype: Floating dtype of the stored priorities and of the returned weights.
        reduction: How ``TensorDictReplayBuffer`` reduces a multi-element priority of one item (``"max"``, ``"min"``,
            ``"mean"``, ``"median"`` or ``"sum"``); TorchRL's ``DQNLoss`` writes ``td_error`` with shape ``[B, 1]``.

    Raises:
        ValueError: On an invalid argument.
    """

    default_alpha: ClassVar[float] = 0.6
    """alpha when the constructor is given none (Schaul et al.'s value for the variant)."""
    default_beta: ClassVar[float] = 0.4
    """beta when the constructor is given none."""

    def __init__(
        self,
        max_capacity: int,
        alpha: float | None = None,
        beta: float | None = None,
        *,
        stratified: bool = True,
        squared_td_error: bool = False,
        initial_priority: float = 1.0,
        seed: int | None = None,
        dtype: torch.dtype = torch.float32,
        reduction: str = "max",
    ) -> None:
        # The parent constructor is deliberately not called: it builds TorchRL's compiled segment trees.
        name = type(self).__name__
        if isinstance(max_capacity, bool) or not isinstance(max_capacity, int) or max_capacity < 1:
            raise ValueError(f"{name}: max_capacity must be a positive int, got {max_capacity!r}")
        if dtype not in (torch.float32, torch.float64):
            raise ValueError(f"{name}: dtype must be torch.float32 or torch.float64, got {dtype}")
        if reduction not in _REDUCTIONS:
            raise ValueError(f"{name}: reduction must be one of {sorted(_REDUCTIONS)}, got {reduction!r}")
        self._max_capacity = max_capacity
        self._alpha = _check_non_negative("alpha", name, self.default_alpha if alpha is None else alpha)
        self._beta = _check_non_negative("beta", name, self.default_beta if beta is None else beta)
        self._stratified = bool(stratified)
        self._squared_td_error = bool(squared_td_error)
        initial = _check_non_negative("initial_priority", name, initial_priority)
        self._initial_priority = float(torch.tensor(initial, dtype=dtype))  # representable in dtype
        self.dtype = dtype
        self.reduction = reduction
        self._generator = torch.Generator()
        if seed is None:
            self._generator.seed()
        else:
            self._generator.manual_seed(seed)
        self._priority = torch.full((max_capacity,), _UNSET, dtype=dtype)
        self._max_priority_value: float | None = None
        self._size = 0
        self._version = 0
        self._cache_key: tuple[int, int] | None = None
        self._cache: tuple[torch.Tensor, torch.Tensor | None, torch.Tensor, torch.Tensor] | None = None

    # --- configuration -----------------------------------------------------------------------------------------

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(max_capacity={self._max_capacity}, alpha={self._alpha}, beta={self._beta}, "
            f"stratified={self._stratified}, size={self._size})"
        )

    @property
    def max_size(self) -> int:
        """Number of priority slots."""
        return self._max_capacity

    @property
    def device(self) -> torch.device:
        """Device of the priorities (always the CPU; indices and weights are returned there)."""
        return torch.device("cpu")

    @property
    def alpha(self) -> float:
        """Prioritization exponent; settable at any time (priorities are stored untransformed)."""
        return self._alpha

    @alpha.setter
    def alpha(self, value: float) -> None:
        self._alpha = _check_non_negative("alpha", type(self).__name__, value)
        self._version += 1

    @property
    def beta(self) -> float:
        """Importance-sampling exponent; settable, e.g. annealed towards 1 over training."""
        return self._beta

    @beta.setter
    def beta(self, value: float) -> None:
        self._beta = _check_non_negative("beta", type(self).__name__, value)

    @property
    def stratified(self) -> bool:
        """Whether batches are drawn by stratification over the cumulative distribution."""
        return self._stratified

    @property
    def squared_td_error(self) -> bool:
        """Whether reported priorities are squared TD errors."""
        return self._squared_td_error

    @property
    def generator(self) -> torch.Generator:
        """The sampler's own random generator."""
        return self._generator

    @property
    def size(self) -> int:
        """One past the highest slot that ever received a priority."""
        return self._size

    @property
    def max_priority(self) -> float:
        """Largest priority seen so far, in the reported domain; new items get this value."""
        return self._initial_priority if self._max_priority_value is None else self._max_priority_value

    @property
    def default_priority(self) -> float:
        """Priority TorchRL gives items without a priority of their own: :attr:`max_priority`.

        In the reported domain (as :meth:`update_priority` expects it), so feeding it back is exact.
        """
        return self.max_priority

    @property
    def _max_priority(self) -> tuple[float | None, int | None]:
        """TorchRL's ``(max priority, index)`` pair; the index is not tracked."""
        return (self._max_priority_value, None)

    @_max_priority.setter
    def _max_priority(self, value: tuple[float | None, int | None] | None) -> None:
        mp = None if value is None else value[0]
        self._max_priority_value = None if mp is None else float(mp)

    def __getstate__(self) -> dict[str, Any]:
        if get_spawning_popen() is not None:
            raise RuntimeError(
                f"{type(self).__name__} cannot be shared between processes: priority updates would not propagate."
            )
        state = dict(self.__dict__)
        state["_rng"] = None
        return state

    # --- TorchRL tree hooks, reimplemented without trees ---------------------------------------------------------

    def _tree_device_from_storage(self, storage: Storage | None) -> torch.device | None:
        return None

    def _maybe_init_from_storage(self, storage: Storage | None) -> None:
        return None

    def _init(self) -> None:
        """Forget every priority and the max priority (the generator keeps its state)."""
        self._priority.fill_(_UNSET)
        self._max_priority_value = None
        self._size = 0
        self._version += 1

    def _empty(self) -> None:
        self._init()

    def _maybe_erase_max_priority(self, index: torch.Tensor | int | slice | tuple[Any, ...]) -> None:
        # The max priority is tracked since instantiation (TorchRL's max_priority_within_buffer=False).
        return None

    def _tree_argmax(self) -> tuple[torch.Tensor, torch.Tensor]:
        values = torch.where(self._priority < 0, 0.0, self._priority)
        out = values.max(0)
        return out.values, out.indices

    def _retransform_priority_trees(self, old_alpha: float, new_alpha: float) -> None:
        # Priorities are stored untransformed: nothing to rewrite, only the cached distribution to drop.
        self._version += 1

    def _recompute_max_priority_from_tree(self) -> None:
        set_slots = self._priority[self._priority >= 0]
        self._max_priority_value = float(set_slots.max()) if set_slots.numel() else None

    # --- distribution --------------------------------------------------------------------------------------------

    def _effective_priorities(self, n: int) -> torch.Tensor:
        """Priorities of slots ``0..n-1`` in the reported domain, unset ones at the max priority (float64)."""
        p = self._priority[:n].to(torch.float64)
        return torch.where(p < 0, self.max_priority, p)

    @abc.abstractmethod
    def _layout(self, n: int) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Sampling distribution over slots ``0..n-1``, laid out in stratification order.

        Args:
            n: Number of filled slots (``>= 1``).

        Returns:
            ``(probs, order)``: float64 probabilities summing to 1 in layout order, and the storage index at each
            layout position (``None`` means the identity).
        """

    def _distribution(self, n: int) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor, torch.Tensor]:
        """``(probs, order, cdf, min prob)`` for ``n`` filled slots, cached until priorities or alpha change."""
        key = (self._version, n)
        if self._cache is None or self._cache_key != key:
            probs, order = self._layout(n)
            self._cache = (probs, order, torch.cumsum(probs, 0), probs.min())
            self._cache_key = key
        return self._cache

    def probabilities(self, n: int | None = None) -> torch.Tensor:
        """Sampling probabilities ``P(i)`` of slots ``0..n-1``, in storage order.

        Args:
            n: Number of filled slots; defaults to :attr:`size`.

        Returns:
            A float64 tensor of shape ``[n]`` summing to 1.
        """
        n = self._check_n(self._size if n is None else n)
        probs, order, _, _ = self._distribution(n)
        if order is None:
            return probs.clone()
        out = torch.empty_like(probs)
        out[order] = probs
        return out

    def importance_weights(self, n: int | None = None) -> torch.Tensor:
        """Normalised importance-sampling weights ``(N P(i))^-beta / max_j (N P(j))^-beta`` of slots ``0..n-1``.

        Args:
            n: Number of filled slots; defaults to :attr:`size`.

        Returns:
            A float64 tensor of shape ``[n]`` with maximum 1.
        """
        probs = self.probabilities(n)
        return (probs / probs.min()).pow(-self._beta)

    def priorities(self, n: int | None = None) -> torch.Tensor:
        """Priorities of slots ``0..n-1`` as reported (unset slots at the max priority).

        Args:
            n: Number of filled slots; defaults to :attr:`size`.

        Returns:
            A float64 tensor of shape ``[n]``.
        """
        n = self._check_n(self._size if n is None else n, allow_empty=True)
        return self._effective_priorities(n)

    def _check_n(self, n: int, *, allow_empty: bool = False) -> int:
        if n < (0 if allow_empty else 1) or n > self._max_capacity:
            raise ValueError(
                f"{type(self).__name__}: number of filled slots must be in [{0 if allow_empty else 1}, "
                f"{self._max_capacity}], got {n}"
            )
        return n

    # --- sampling ------------------------------------------------------------------------------------------------

    @torch.no_grad()
    def sample(self, storage: Storage, batch_size: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Draw ``batch_size`` storage indices from the filled part of ``storage``.

        Args:
            storage: The replay buffer's (one-dimensional) storage; only its first ``len(storage)`` slots are drawn.
            batch_size: Number of indices to draw.

        Returns:
            ``(index, info)``: int64 indices of shape ``[batch_size]`` and ``{"priority_weight": weights}``.

        Raises:
            RuntimeError: If the storage is empty.
            ValueError: If ``batch_size < 1`` or the storage is larger than ``max_capacity``.
            ValueError: For a multi-dimensional storage (these samplers rank a flat list of transitions).
        """
        name = type(self).__name__
        if getattr(storage, "ndim", 1) > 1:
            raise ValueError(f"{name} supports one-dimensional storages only (one transition per slot), as a "
                             "TensorDictReplayBuffer over a LazyTensorStorage gives")
        n = len(storage)
        if n == 0:
            raise RuntimeError(f"{name}: cannot sample from an empty storage; add transitions to the buffer first")
        if n > self._max_capacity:
            raise ValueError(f"{name}: storage holds {n} items but max_capacity is {self._max_capacity}")
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"{name}: batch_size must be a positive int, got {batch_size!r}")
        probs, order, cdf, p_min = self._distribution(n)
        u = torch.rand(batch_size, generator=self._generator, dtype=torch.float64)
        if self._stratified:
            u = (u + torch.arange(batch_size, dtype=torch.float64)) / batch_size
        pos = torch.searchsorted(cdf, u * cdf[-1], right=True).clamp_(max=n - 1)
        if self._stratified and batch_size > 1:
            pos = pos[torch.randperm(batch_size, generator=self._generator)]
        weight = (probs[pos] / p_min).pow_(-self._beta).to(self.dtype)
        index = pos if order is None else order[pos]
        return index, {PRIORITY_WEIGHT_KEY: weight}

    # --- priority updates ----------------------------------------------------------------------------------------

    def _flat_index(self, index: Any, storage: Storage | None) -> tuple[torch.Tensor, torch.Tensor]:
        """Return ``(valid indices, mask of valid entries)``; ``-1`` entries (TorchRL: skip) are masked out."""
        name = type(self).__name__
        if isinstance(index, tuple) or (storage is not None and getattr(storage, "ndim", 1) > 1):
            raise ValueError(f"{name} supports one-dimensional storages only (one transition per slot), as a "
                             "TensorDictReplayBuffer over a LazyTensorStorage gives")
        idx = torch.as_tensor(index).detach().to(device="cpu").reshape(-1)
        if idx.dtype.is_floating_point or idx.dtype == torch.bool:
            raise TypeError(f"{name}: indices must be integers, got dtype {idx.dtype}")
        idx = idx.long()
        valid = idx >= 0
        idx = idx[valid]
        if idx.numel() and int(idx.max()) >= self._max_capacity:
            raise IndexError(f"{name}: index {int(idx.max())} out of range for max_capacity {self._max_capacity}")
        return idx, valid

    def _write(self, idx: torch.Tensor, values: torch.Tensor) -> None:
        """Write priorities (duplicates keep their maximum) and update max priority, size and version."""
        self._priority.scatter_reduce_(0, idx, values, reduce="amax", include_self=False)
        top = float(values.max())
        if self._max_priority_value is None or top > self._max_priority_value:
            self._max_priority_value = top
        self._size = max(self._size, int(idx.max()) + 1)
        self._version += 1

    def _assign_max(self, index: Any, storage: Storage | None = None) -> None:
        """Give the slots at ``index`` (newly written items) the max priority."""
        idx, _ = self._flat_index(index, storage)
        if idx.numel():
            self._write(idx, torch.full(idx.shape, self.max_priority, dtype=self.dtype))

    @torch.no_grad()
    def update_priority(
        self,
        index: int | torch.Tensor,
        priority: float | torch.Tensor,
        *,
        storage: Storage | None = None,
    ) -> None:
        """Set the priorities of the items at ``index``.

        ``TensorDictReplayBuffer.update_tensordict_priority(sample)`` calls this with ``sample["index"]`` and
        ``sample["td_error"]``. Indices equal to ``-1`` are skipped (TorchRL's convention); an index repeated in one
        call keeps the largest of its priorities.

        Args:
            index: Storage indices (int or integer tensor of any shape).
            priority: ``|delta|`` (or ``delta ** 2`` with ``squared_td_error=True``), a scalar or one value per index.
            storage: The buffer's storage, used only to reject multi-dimensional storages.

        Raises:
            ValueError: If a priority is NaN, infinite or negative, or the shapes do not match.
            IndexError: If an index is out of ``[0, max_capacity)``.
        """
        name = type(self).__name__
        idx, valid = self._flat_index(index, storage)
        values = torch.as_tensor(priority).detach().to(device="cpu")
        if values.dtype == torch.bool or values.dtype.is_complex:
            raise TypeError(f"{name}: priorities must be real numbers, got dtype {values.dtype}")
        values = values.reshape(-1).to(torch.float64)
        if values.numel() == 1:
            values = values.expand(valid.shape)
        elif values.numel() != valid.numel():
            raise ValueError(
                f"{name}: got {values.numel()} priorities for {valid.numel()} indices; pass one per index or a scalar"
            )
        values = values[valid]
        if not idx.numel():
            return
        bad = ~torch.isfinite(values) | (values < 0)
        if bool(bad.any()):
            raise ValueError(
                f"{name}: priorities must be finite and >= 0 (|TD error|); got {int(bad.sum())} invalid value(s), "
                f"e.g. {float(values[bad][0])} (NaN {int(values.isnan().sum())}, inf {int(values.isinf().sum())}, "
                f"negative {int((values < 0).sum())})"
            )
        stored = values.to(self.dtype)
        if not bool(torch.isfinite(stored).all()):
            raise ValueError(f"{name}: priorities overflow {self.dtype}; got max {float(values.max())}")
        self._write(idx, stored)

    def mark_update(self, index: int | torch.Tensor, *, storage: Storage | None = None) -> None:
        """Give newly written slots the max priority (TorchRL's writers call this on every write)."""
        self._assign_max(index, storage)

    def add(self, index: int | torch.Tensor) -> None:
        """Give a newly added slot the max priority."""
        self._assign_max(index)

    def extend(self, index: torch.Tensor | tuple[torch.Tensor, ...]) -> None:
        """Give newly written slots the max priority."""
        self._assign_max(index)

    # --- persistence ---------------------------------------------------------------------------------------------

    def _extra_state(self) -> dict[str, Any]:
        """Subclass-specific entries of :meth:`state_dict`."""
        return {}

    def _load_extra_state(self, state_dict: Mapping[str, Any]) -> None:
        """Restore the entries written by :meth:`_extra_state`."""
        return None

    def state_dict(self) -> dict[str, Any]:
        """The sampler's state, made of tensors, ints, floats, bools and strings only.

        Safe to save inside a checkpoint loaded with ``torch.load(..., weights_only=True)``. Holds the
        hyperparameters, the priorities, the max priority, the size and the generator state (uint8 tensor).

        Returns:
            A new dict; its tensors are copies.
        """
        return {
            "schema_version": STATE_SCHEMA_VERSION,
            "sampler": type(self).__name__,
            "max_capacity": self._max_capacity,
            "alpha": self._alpha,
            "beta": self._beta,
            "stratified": self._stratified,
            "squared_td_error": self._squared_td_error,
            "initial_priority": self._initial_priority,
            "reduction": self.reduction,
            "priorities": self._priority.clone(),
            "max_priority": self.max_priority,
            "max_priority_set": self._max_priority_value is not None,
            "size": self._size,
            "generator_state": self._generator.get_state().clone(),
            **self._extra_state(),
        }

    def load_state_dict(self, state_dict: Mapping[str, Any]) -> None:
        """Restore a state written by :meth:`state_dict` (hyperparameters included, e.g. an annealed beta).

        Args:
            state_dict: The state.

        Raises:
            ValueError: If the state belongs to another sampler class, capacity or schema version.
        """
        name = type(self).__name__
        if state_dict.get("schema_version") != STATE_SCHEMA_VERSION:
            raise ValueError(f"{name}: unsupported state schema version {state_dict.get('schema_version')!r}")
        if state_dict.get("sampler") != name:
            raise ValueError(f"{name}: cannot load the state of a {state_dict.get('sampler')!r}")
        if state_dict["max_capacity"] != self._max_capacity:
            raise ValueError(
                f"{name}: state has max_capacity {state_dict['max_capacity']}, this sampler {self._max_capacity}"
            )
        priorities = torch.as_tensor(state_dict["priorities"])
        if priorities.shape != (self._max_capacity,):
            raise ValueError(f"{name}: priorities of shape {tuple(priorities.shape)}, expected ({self._max_capacity},)")
        self._alpha = _check_non_negative("alpha", name, state_dict["alpha"])
        self._beta = _check_non_negative("beta", name, state_dict["beta"])
        self._stratified = bool(state_dict["stratified"])
        self._squared_td_error = bool(state_dict["squared_td_error"])
        self._initial_priority = float(state_dict["initial_priority"])
        self.reduction = str(state_dict["reduction"])
        self._load_extra_state(state_dict)
        self._priority = priorities.detach().to(device="cpu", dtype=self.dtype, copy=True)
        self._max_priority_value = float(state_dict["max_priority"]) if state_dict["max_priority_set"] else None
        self._size = int(state_dict["size"])
        self._generator.set_state(torch.as_tensor(state_dict["generator_state"], dtype=torch.uint8).clone())
        self._version += 1

    def dumps(self, path: str | PathLike[str]) -> None:
        """Save :meth:`state_dict` under the folder ``path`` (used by ``ReplayBuffer.dumps``).

        Args:
            path: Folder, created if missing.
        """
        folder = Path(path)
        folder.mkdir(parents=True, exist_ok=True)
        torch.save(self.state_dict(), folder / _STATE_FILENAME)

    def loads(self, path: str | PathLike[str]) -> None:
        """Restore a state saved by :meth:`dumps` (loaded with ``weights_only=True``).

        Args:
            path: Folder given to :meth:`dumps`.
        """
        self.load_state_dict(torch.load(Path(path) / _STATE_FILENAME, weights_only=True))


class ProportionalPrioritizedSampler(PrioritizedSamplerBase):
    """Proportional prioritization: ``P(i) = (|delta_i| + eps)^alpha / sum_k (|delta_k| + eps)^alpha``.

    Schaul et al. 2016, section 3.3. Stratification (``stratified=True``) runs over the storage order, like the
    sum-tree segments of the paper.

    Args:
        max_capacity: Number of priority slots; at least the capacity of the storage.
        alpha: Prioritization exponent; ``0`` gives uniform sampling (default 0.6).
        beta: Importance-sampling exponent (default 0.4).
        eps: Positive constant added to ``|delta|`` so that no item has zero probability.
        **options: The keyword options of :class:`PrioritizedSamplerBase` (``stratified``, ``squared_td_error``
            (use ``True`` with TorchRL's ``DQNLoss``), ``initial_priority``, ``seed``, ``dtype``, ``reduction``).

    Raises:
        ValueError: On an invalid argument.
    """

    def __init__(
        self, max_capacity: int, alpha: float | None = None, beta: float | None = None, eps: float = 1e-6,
        **options: Any,
    ) -> None:
        super().__init__(max_capacity, alpha, beta, **options)
        self._eps = self._check_eps(eps)

    def _check_eps(self, eps: float) -> float:
        eps = float(eps)
        if not math.isfinite(eps) or eps <= 0:
            raise ValueError(f"{type(self).__name__}: eps must be finite and > 0, got {eps}")
        return eps

    def __repr__(self) -> str:
        return super().__repr__()[:-1] + f", eps={self._eps})"

    @property
    def eps(self) -> float:
        """Constant added to ``|delta|``."""
        return self._eps

    def _layout(self, n: int) -> tuple[torch.Tensor, torch.Tensor | None]:
        magnitude = self._effective_priorities(n)
        if self._squared_td_error:
            magnitude = magnitude.sqrt()
        mass = (magnitude + self._eps).pow(self._alpha)
        return mass / mass.sum(), None

    def _extra_state(self) -> dict[str, Any]:
        return {"eps": self._eps}

    def _load_extra_state(self, state_dict: Mapping[str, Any]) -> None:
        self._eps = self._check_eps(state_dict["eps"])


class RankBasedPrioritizedSampler(PrioritizedSamplerBase):
    """Rank-based prioritization: ``P(i) = rank(i)^-alpha / sum_{r=1..N} r^-alpha``, rank 1 = largest ``|delta|``.

    Schaul et al. 2016, section 3.3, the variant of the DLO paper. Depends only on the order of the priorities, so
    ``squared_td_error`` does not change the distribution. Tied priorities share the mean mass of the ranks they
    span. Stratification (``stratified=True``) runs over the ranks, so a batch takes one item from each of
    ``batch_size`` bands of equal mass of the power law. Each draw sorts the priorities: ``O(N log N)``.

    Args:
        max_capacity: Number of priority slots; at least the capacity of the storage.
        alpha: Power-law exponent; ``0`` gives uniform sampling (default 0.7).
        beta: Importance-sampling exponent (default 0.5).
        stratified: See :class:`PrioritizedSamplerBase`.
        squared_td_error: See :class:`PrioritizedSamplerBase`.
        initial_priority: See :class:`PrioritizedSamplerBase`.
        seed: See :class:`PrioritizedSamplerBase`.
        dtype: See :class:`PrioritizedSamplerBase`.
        reduction: See :class:`PrioritizedSamplerBase`.

    Raises:
        ValueError: On an invalid argument.
    """

    default_alpha: ClassVar[float] = 0.7
    default_beta: ClassVar[float] = 0.5
    _rank_mass_alpha: float | None = None
    _rank_mass: torch.Tensor = torch.empty(0, dtype=torch.float64)

    def _power_law(self, n: int) -> torch.Tensor:
        """``r^-alpha`` for ranks ``r = 1..n`` (cached for the current alpha)."""
        if self._rank_mass_alpha != self._alpha:
            ranks = torch.arange(1, self._max_capacity + 1, dtype=torch.float64)
            self._rank_mass = ranks.pow(-self._alpha)
            self._rank_mass_alpha = self._alpha
        return self._rank_mass[:n]

    def _layout(self, n: int) -> tuple[torch.Tensor, torch.Tensor | None]:
        ordered, order = torch.sort(self._effective_priorities(n), descending=True, stable=True)
        mass = self._power_law(n)
        _, counts = torch.unique_consecutive(ordered, return_counts=True)
        if counts.numel() < n:  # ties: each tied item gets the mean mass of the ranks of its group
            group = torch.repeat_interleave(torch.arange(counts.numel()), counts)
            group_mass = torch.zeros(counts.numel(), dtype=torch.float64).index_add_(0, group, mass)
            mass = (group_mass / counts)[group]
        return mass / mass.sum(), order
