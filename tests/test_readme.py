"""Every Python snippet of the README and of the documentation's guides runs as written (in a scratch folder with a
``runs/`` folder, as a user would)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
SNIPPETS = [
    (f"{page.relative_to(ROOT)} snippet {i}", code)
    for page in PAGES
    for i, code in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S))
]


def test_the_readme_has_snippets():
    assert len(SNIPPETS) >= 3


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(SNIPPETS)), ids=[name for name, _ in SNIPPETS])
def test_snippet_runs(index, tmp_path, monkeypatch, capsys):
    from redgraf_env.agents.registry import PLUGGED
    from redgraf_env.algorithms import ALGORITHMS
    from redgraf_env.scenario import SCENARIOS

    saved = [(registry, dict(registry)) for registry in (ALGORITHMS, SCENARIOS, PLUGGED)]
    monkeypatch.chdir(tmp_path)
    os.makedirs("runs", exist_ok=True)
    try:
        name, code = SNIPPETS[index]
        exec(compile(code, name, "exec"), {"__name__": "__readme__"})
    finally:  # a snippet may register its own parts: undone after it
        for registry, copy in saved:
            registry.clear()
            registry.update(copy)
    out = capsys.readouterr().out
    if "learned" in code:  # the environments' example: the learned attacker beats the random one
        learned, random = (
            float(re.search(rf"^{n} .*'mean': ([0-9.e-]+)", out, re.M).group(1)) for n in ("learned", "random")
        )
        assert learned > 1.2 * random, out
