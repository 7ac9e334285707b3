"""The ``redgraf`` commands, one module each: ``NAME``, ``add_parser(sub)`` (its options) and ``run(args)``
(imports what it runs only when it runs)."""

from __future__ import annotations

from redgraf_env.train.commands import (
    attack,
    bench,
    benchmark,
    certify,
    compare,
    frontier,
    graph,
    reproduce,
    stress,
    tasks,
    train,
    tune,
    worstcase,
)

COMMANDS = (
    reproduce,
    bench,
    graph,
    certify,
    attack,
    compare,
    tune,
    tasks,
    benchmark,
    train,
    stress,
    worstcase,
    frontier,
)
"""The commands in the order ``redgraf --help`` lists them."""
