"""Deterministic random streams derived from one seed and a few tags."""

from __future__ import annotations

import zlib

import numpy as np


def derive_rng(seed: int, *tags: object) -> np.random.Generator:
    """A generator determined by ``seed`` and the tags (e.g. an algorithm name and a step size), independent of the
    order in which streams are created."""
    words = [int(seed)] + [zlib.crc32(repr(tag).encode()) for tag in tags]
    return np.random.default_rng(np.random.SeedSequence(words))
