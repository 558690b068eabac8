"""Seeded random streams: one independent ``numpy.random.Generator`` per named purpose.

Every stream is derived from the spec's master seed and a path of names, so adding a component or
drawing more numbers in one place never shifts the numbers of another: same spec + same seed ->
same numbers.
"""

from __future__ import annotations

import zlib

import numpy as np


def stream_key(*names: str | int) -> tuple[int, ...]:
    """A stable spawn key for ``names`` (CRC32 of each name; integers are used as they are)."""
    return tuple(n if isinstance(n, int) else zlib.crc32(n.encode("utf-8")) for n in names)


def spawn_rng(seed: int, *names: str | int) -> np.random.Generator:
    """The generator of stream ``names`` under master ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=stream_key(*names)))


def spawn_seed(seed: int, *names: str | int) -> int:
    """A 31-bit integer seed for stream ``names`` (for engines that take an int)."""
    return int(np.random.SeedSequence(seed, spawn_key=stream_key(*names)).generate_state(1)[0] & 0x7FFFFFFF)
