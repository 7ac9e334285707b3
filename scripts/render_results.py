"""Render the documentation's results pages (``docs/results/*.md``) and the README's expected-cost table from the
committed result files (``redgraf_env.train.report.pages``); ``--check`` only says which pages differ.

Run: ``.venv/bin/python scripts/render_results.py [--check]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from redgraf_env.io import atomic_write
from redgraf_env.train.report.pages import render_pages

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 when a page is stale")
    args = parser.parse_args()
    stale = []
    for path, text in render_pages(ROOT / "docs" / "results", ROOT / "README.md").items():
        if path.exists() and path.read_text() == text:
            continue
        stale.append(path.relative_to(ROOT))
        if not args.check:
            atomic_write(path, text)
    print(("stale: " if args.check else "rendered: ") + (", ".join(map(str, stale)) or "nothing"))
    sys.exit(1 if args.check and stale else 0)


if __name__ == "__main__":
    main()
