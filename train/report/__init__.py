"""The reporting layer: tables (rich), figures (matplotlib) and markdown rendered from an experiment's results.

It imports the experiments (``redgraf_env.train``); no experiment imports it, so that every experiment is a library
call that returns its results and prints nothing of its own (``tests/test_layers.py`` checks the direction).
"""


def fmt(value, digits: int = 3, missing: str = "n/a") -> str:
    """A table cell: ``missing`` for None, a float to ``digits`` significant digits, anything else as text."""
    return missing if value is None else f"{value:.{digits}g}" if isinstance(value, float) else str(value)


def markdown_table(columns, rows) -> list[str]:
    """A markdown table's lines: the header, its rule and one line per row of cells."""
    return [
        "| " + " | ".join(columns) + " |",
        "|" + "---|" * len(columns),
        *("| " + " | ".join(r) + " |" for r in rows),
    ]
