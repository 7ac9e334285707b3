"""Deterministic random streams derived from one seed and a few tags."""

from __future__ import annotations

import zlib

import numpy as np


def derive_rng(seed: int, *tags: object) -> np.random.Generator:
    """A generator determined by ``seed`` and the tags (e.g. an algorithm name and a step size), independent of the
    order in which streams are created. A tag with a ``name`` (an ``Algorithm``, an attack) counts by its name, so
    that a stream never depends on an object's address."""
    words = [int(seed)] + [zlib.crc32(repr(_stable(tag)).encode()) for tag in tags]
    return np.random.default_rng(np.random.SeedSequence(words))


def _stable(tag: object) -> object:
    """The part of a tag that names it across processes: an object with a ``name`` (not a string) by that name,
    anything else as it is (its repr: a string's or a number's is the same in every process)."""
    name = getattr(tag, "name", None)
    return name if isinstance(name, str) and not isinstance(tag, str) else tag
