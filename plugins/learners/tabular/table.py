"""A tabular Q-function: state keys -> one float64 row of Q-values per state, and its ``.npz`` format.

States are keyed by :func:`state_key`, a digest of an array's dtype, shape and bytes, so that a
discrete state (a 0-d or 1-element integer array) and a small array (the 10 x 16 rope grid) both
work, and equal arrays share a key. The checkpoint is a plain numpy ``.npz`` (no pickle) holding a
JSON header, the keys as one ``uint8`` buffer with ``offsets``, the ``(K, n)`` value matrix and the
learning step.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from manipipe.core.errors import InvalidInputError

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "KEY_SCHEME",
    "QTable",
    "read_checkpoint",
    "state_key",
    "write_checkpoint",
]

FORMAT = "manipipe.qtable"
"""The ``format`` entry of a Q-table checkpoint header."""
FORMAT_VERSION = 1
"""The ``version`` entry of a Q-table checkpoint header."""
KEY_SCHEME = "blake2b-20:dtype,shape,bytes"
"""How :func:`state_key` builds keys; a checkpoint made with another scheme is refused."""

_KEY_BYTES = 20
_MEMBERS = ("header", "keys", "offsets", "values", "step")

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def state_key(values: ArrayLike) -> bytes:
    """A hashable key of an array: a BLAKE2b digest of its dtype, shape and C-contiguous bytes.

    Equal arrays of the same dtype and shape give equal keys (``-0.0`` and ``0.0`` too, and
    byte order does not matter); a different dtype or shape gives a different key.

    Raises:
        InvalidInputError: For object arrays, which have no stable bytes.
    """
    arr = np.asarray(values)
    if arr.dtype.hasobject:
        raise InvalidInputError("state values of dtype object cannot be used as a Q-table key")
    if arr.dtype.kind in "fc":
        arr = arr + arr.dtype.type(0)  # -0.0 + 0 == +0.0: equal values, equal bytes
    arr = arr.astype(arr.dtype.newbyteorder("="), copy=False)
    digest = hashlib.blake2b(digest_size=_KEY_BYTES)
    digest.update(repr((np.lib.format.dtype_to_descr(arr.dtype), arr.shape)).encode("ascii"))
    digest.update(b"\0")
    digest.update(arr.tobytes(order="C"))
    return digest.digest()


def _as_mask(among: ArrayLike | None, n: int) -> BoolArray | None:
    """``among`` as a flat boolean mask of ``n`` actions, or None when it selects nothing."""
    if among is None:
        return None
    mask = np.asarray(among)
    if mask.size != n or mask.dtype.kind not in "biu":
        raise InvalidInputError(
            f"action mask: expected {n} booleans (one per action), got shape {mask.shape} of {mask.dtype}"
        )
    flat = mask.reshape(n).astype(bool)
    return flat if flat.any() else None


class QTable:
    """Q-values of ``n_actions`` actions for each state key seen so far.

    A state never updated reads as ``initial`` for every action; reading never inserts.
    """

    def __init__(self, n_actions: int, *, initial: float = 0.0) -> None:
        if isinstance(n_actions, bool) or not isinstance(n_actions, numbers.Integral) or int(n_actions) < 1:
            raise InvalidInputError(f"Q-table: n_actions must be an integer >= 1, got {n_actions!r}")
        if not math.isfinite(float(initial)):
            raise InvalidInputError(f"Q-table: initial value must be finite, got {initial!r}")
        self._n: int = int(n_actions)
        self._initial: float = float(initial)
        self._rows: dict[bytes, FloatArray] = {}

    @property
    def n_actions(self) -> int:
        """Number of actions (the length of every row)."""
        return self._n

    @property
    def initial(self) -> float:
        """Q-value of the actions of unseen states."""
        return self._initial

    def __len__(self) -> int:
        return len(self._rows)

    def __contains__(self, key: object) -> bool:
        return key in self._rows

    def __iter__(self) -> Iterator[bytes]:
        return iter(self._rows)

    def values(self, key: bytes) -> FloatArray:
        """A copy of the Q-values of ``key`` (``initial`` everywhere for an unseen state)."""
        row = self._rows.get(key)
        if row is None:
            return np.full(self._n, self._initial, dtype=np.float64)
        return row.copy()

    def row(self, key: bytes) -> FloatArray:
        """The stored, writable row of ``key``, inserted (filled with ``initial``) when missing."""
        row = self._rows.get(key)
        if row is None:
            row = np.full(self._n, self._initial, dtype=np.float64)
            self._rows[key] = row
        return row

    def max_value(self, key: bytes) -> float:
        """``max_a Q(key, a)``."""
        row = self._rows.get(key)
        return self._initial if row is None else float(row.max())

    def greedy(self, key: bytes, rng: np.random.Generator, *, among: ArrayLike | None = None) -> int:
        """An action of maximal Q-value; ties are broken uniformly with ``rng``.

        Args:
            key: the state key.
            rng: the generator that breaks ties (drawn from only when there is a tie).
            among: optional boolean mask; among tied actions, those it selects are preferred.
        """
        q = self._rows.get(key)
        tied = np.arange(self._n) if q is None else np.flatnonzero(q == q.max())
        mask = _as_mask(among, self._n)
        if mask is not None:
            preferred = tied[mask[tied]]
            if preferred.size:
                tied = preferred
        if tied.size == 1:
            return int(tied[0])
        return int(tied[rng.integers(tied.size)])

    def epsilon_greedy(
        self, key: bytes, epsilon: float, rng: np.random.Generator, *, among: ArrayLike | None = None
    ) -> int:
        """With probability ``epsilon`` a uniform action (among ``among`` if it selects any), else greedy."""
        if not 0.0 <= epsilon <= 1.0:
            raise InvalidInputError(f"epsilon must be in [0, 1], got {epsilon!r}")
        if epsilon > 0.0 and rng.random() < epsilon:
            mask = _as_mask(among, self._n)
            if mask is None:
                return int(rng.integers(self._n))
            choices = np.flatnonzero(mask)
            return int(choices[rng.integers(choices.size)])
        return self.greedy(key, rng, among=among)

    def to_arrays(self) -> tuple[NDArray[np.uint8], NDArray[np.int64], FloatArray]:
        """The table as ``(keys, offsets, values)``: key ``i`` is ``keys[offsets[i]:offsets[i+1]]``."""
        keys = list(self._rows)
        lengths = np.array([len(k) for k in keys], dtype=np.int64)
        offsets = np.concatenate([np.zeros(1, dtype=np.int64), np.cumsum(lengths, dtype=np.int64)])
        buffer = np.frombuffer(b"".join(keys), dtype=np.uint8).copy()
        if keys:
            values = np.stack([self._rows[k] for k in keys]).astype(np.float64)
        else:
            values = np.zeros((0, self._n), dtype=np.float64)
        return buffer, offsets, values

    @classmethod
    def from_arrays(
        cls, keys: ArrayLike, offsets: ArrayLike, values: ArrayLike, *, n_actions: int, initial: float = 0.0
    ) -> QTable:
        """Rebuild a table from :meth:`to_arrays` output, validating it.

        Raises:
            InvalidInputError: On a malformed buffer, offsets or value matrix, or a wrong action count.
        """
        key_buf = np.asarray(keys)
        offs = np.asarray(offsets)
        vals = np.asarray(values)
        if key_buf.ndim != 1 or key_buf.dtype.kind not in "iu" or (
            key_buf.size and (key_buf.min() < 0 or key_buf.max() > 255)
        ):
            raise InvalidInputError(
                f"Q-table keys: expected a 1-D uint8 buffer, got {key_buf.dtype} {key_buf.shape}"
            )
        if offs.ndim != 1 or offs.dtype.kind not in "iu" or offs.size < 1:
            raise InvalidInputError(
                f"Q-table offsets: expected a 1-D integer array, got {offs.dtype} {offs.shape}"
            )
        if vals.ndim != 2 or vals.dtype.kind not in "iuf":
            raise InvalidInputError(
                f"Q-table values: expected a 2-D float matrix, got {vals.dtype} {vals.shape}"
            )
        if vals.shape[1] != n_actions:
            raise InvalidInputError(
                f"Q-table has {vals.shape[1]} actions per state, the policy's action space has {n_actions}"
            )
        if offs.size != vals.shape[0] + 1:
            raise InvalidInputError(
                f"Q-table offsets: expected {vals.shape[0] + 1} offsets for {vals.shape[0]} states, "
                f"got {offs.size}"
            )
        offs = offs.astype(np.int64)
        if offs[0] != 0 or offs[-1] != key_buf.size or np.any(np.diff(offs) <= 0):
            raise InvalidInputError(
                "Q-table offsets: expected increasing offsets from 0 to the key buffer length"
            )
        if not np.all(np.isfinite(vals)):
            raise InvalidInputError("Q-table values: expected finite values, found NaN or infinity")
        table = cls(n_actions, initial=initial)
        raw = key_buf.astype(np.uint8).tobytes()
        for i in range(vals.shape[0]):
            key = raw[int(offs[i]) : int(offs[i + 1])]
            if key in table._rows:
                raise InvalidInputError(f"Q-table keys: state {i} repeats an earlier key")
            table._rows[key] = vals[i].astype(np.float64, copy=True)
        return table


def _header(algorithm: str, n_actions: int, entries: int) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "algorithm": algorithm,
        "n_actions": n_actions,
        "entries": entries,
        "key_scheme": KEY_SCHEME,
    }


def write_checkpoint(path: Path, *, algorithm: str, state: Mapping[str, Any]) -> None:
    """Write a policy's ``state_dict`` (keys, offsets, values, step, n_actions) to ``path`` as ``.npz``.

    The file is written to exactly ``path`` (numpy adds no suffix).
    """
    values = np.asarray(state["values"], dtype=np.float64)
    header = _header(algorithm, int(state["n_actions"]), int(values.shape[0]))
    with Path(path).open("wb") as stream:
        np.savez(
            stream,
            header=np.array(json.dumps(header, sort_keys=True)),
            keys=np.asarray(state["keys"], dtype=np.uint8),
            offsets=np.asarray(state["offsets"], dtype=np.int64),
            values=values,
            step=np.asarray(int(state["step"]), dtype=np.int64),
        )


def read_checkpoint(path: Path, *, algorithm: str, n_actions: int) -> dict[str, Any]:
    """Read a file written by :func:`write_checkpoint` back into a ``state_dict``.

    Raises:
        InvalidInputError: Naming ``path`` and the problem, for a file that is not a manipipe
            Q-table (corrupt, foreign, another format version or key scheme), or one made by
            another algorithm or for another number of actions.
    """
    where = str(path)

    def fail(problem: str) -> InvalidInputError:
        return InvalidInputError(f"{where}: not a usable {algorithm} Q-table checkpoint: {problem}")

    try:
        loaded = np.load(path, allow_pickle=False)
    except ValueError:  # neither .npz nor .npy: numpy would only try pickle, which is never allowed
        raise fail("not a numpy .npz archive (unrecognised content)") from None
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error) as error:
        raise fail(f"unreadable ({type(error).__name__}: {error})") from None
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        raise fail(f"not an .npz archive (found a {type(loaded).__name__})")
    try:
        missing = [m for m in _MEMBERS if m not in loaded.files]
        if missing:
            raise fail(f"missing entries {missing} (found {sorted(loaded.files)})")
        arrays = {m: loaded[m] for m in _MEMBERS}
    except InvalidInputError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as error:
        raise fail(f"unreadable ({type(error).__name__}: {error})") from None
    finally:
        loaded.close()

    raw_header = arrays["header"]
    if raw_header.dtype.kind != "U" or raw_header.shape != ():
        raise fail("the header is not a JSON string")
    try:
        header = json.loads(str(raw_header[()]))
    except json.JSONDecodeError as error:
        raise fail(f"the header is not JSON ({error})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        found = header.get("format") if isinstance(header, dict) else None
        raise fail(f"header format is {found!r}, expected {FORMAT!r}")
    if header.get("version") != FORMAT_VERSION:
        raise fail(f"format version {header.get('version')!r}, this manipipe reads version {FORMAT_VERSION}")
    if header.get("key_scheme") != KEY_SCHEME:
        raise fail(f"state keys made with {header.get('key_scheme')!r}, expected {KEY_SCHEME!r}")
    if header.get("algorithm") != algorithm:
        raise fail(f"it was saved by algorithm {header.get('algorithm')!r}, not {algorithm!r}")
    if header.get("n_actions") != n_actions:
        raise fail(f"it has {header.get('n_actions')!r} actions, the policy's action space has {n_actions}")
    step = arrays["step"]
    if step.shape != () or step.dtype.kind not in "iu" or int(step) < 0:
        raise fail(f"step must be a non-negative integer scalar, got {step.dtype} {step.shape}")
    state: dict[str, Any] = {
        "keys": arrays["keys"],
        "offsets": arrays["offsets"],
        "values": arrays["values"],
        "step": int(step),
        "n_actions": n_actions,
    }
    try:
        QTable.from_arrays(state["keys"], state["offsets"], state["values"], n_actions=n_actions)
    except InvalidInputError as error:
        raise fail(str(error)) from None
    if header.get("entries") != state["values"].shape[0]:
        raise fail(f"header says {header.get('entries')!r} states, the file holds {state['values'].shape[0]}")
    return state
