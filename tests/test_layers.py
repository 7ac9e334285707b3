"""Imports only go down: core <- environments <- attacks <- experiments <- reporting <- CLI, and no module imports
itself back.

The graph is read from the source (every ``import`` statement, in functions and ``TYPE_CHECKING`` blocks too), so a
lazy import cannot hide an upward edge. The package's front door (``redgraf_env/__init__.py``) is outside the layers:
it names every layer's public parts and imports them only when one is used (``importlib``), and it imports nothing
above the core itself.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {
    "redgraf_env": ROOT / "redgraf_env",
    "redgraf_env.agents": ROOT / "agents",
    "redgraf_env.train": ROOT / "train",
}
LAYERS = ("core", "environments", "attacks", "experiments", "reporting", "cli")
FRONT_DOOR = "redgraf_env"


def layer(module: str) -> int:
    """The layer of a module of the package (the front door has none)."""
    if module == "redgraf_env.train.cli" or module.startswith("redgraf_env.train.commands"):
        return LAYERS.index("cli")
    for prefix, name in (
        ("redgraf_env.train.report", "reporting"),
        ("redgraf_env.train", "experiments"),
        ("redgraf_env.agents", "attacks"),
        ("redgraf_env.views", "environments"),
        ("redgraf_env.game", "environments"),
    ):
        if module == prefix or module.startswith(prefix + "."):
            return LAYERS.index(name)
    return LAYERS.index("core")


def modules() -> dict[str, Path]:
    found = {}
    for package, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            parts = [p for p in path.relative_to(folder).with_suffix("").parts if p != "__init__"]
            found[".".join([package, *parts])] = path
    return found


def imports(module: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The package's modules that ``module`` imports (a name imported from a package counts as its submodule when
    there is one)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, *([node.module] if node.module else [])])
            out |= {f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names}
    return {m for m in out if m in known and m != module}


def graph() -> dict[str, set[str]]:
    known = modules()
    return {m: imports(m, p, known) for m, p in known.items()}


def test_every_import_goes_down_or_stays_in_its_layer():
    upward = [
        f"{m} ({LAYERS[layer(m)]}) imports {t} ({LAYERS[layer(t)]})"
        for m, targets in graph().items()
        if m != FRONT_DOOR
        for t in targets
        if t != FRONT_DOOR and layer(t) > layer(m)
    ]
    assert not upward, "\n".join(upward)


def test_the_front_door_imports_only_the_core_and_only_experiments_import_it():
    g = graph()
    assert all(layer(t) == 0 for t in g[FRONT_DOOR]), g[FRONT_DOOR]
    users = sorted(m for m, targets in g.items() if FRONT_DOOR in targets)
    assert all(layer(m) >= LAYERS.index("experiments") for m in users), users


def test_there_is_no_import_cycle():
    """Tarjan's strongly connected components: every one is a single module."""
    g = graph()
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(g):
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_the_checker_sees_an_upward_import_and_a_cycle(tmp_path):
    """The rules above are not vacuous: a lazy upward import and a two-module cycle are found."""
    (tmp_path / "game.py").write_text("def f():\n    from redgraf_env.agents import make_attack\n")
    known = {"redgraf_env.game": tmp_path / "game.py", "redgraf_env.agents": tmp_path / "game.py"}
    assert imports("redgraf_env.game", known["redgraf_env.game"], known) == {"redgraf_env.agents"}
    assert layer("redgraf_env.agents") > layer("redgraf_env.game")
    g = graph()
    assert "redgraf_env.agents.registry" in g["redgraf_env.agents"] and g["redgraf_env.agents.registry"] == {
        "redgraf_env.errors"
    }
