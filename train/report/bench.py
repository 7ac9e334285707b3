"""``redgraf bench``'s report: ``Simulator.step``'s throughput against the numpy baseline, the composition of the
standard operations and the reference code, as a table and as the documentation's speed page."""

from __future__ import annotations

from rich.table import Table

from redgraf_env.train.report import markdown_table

COLUMNS = ("algorithm", "batch", "ms / step", "env-steps/s", "x numpy", "x composition", "x reference code")


def _cells(r: dict) -> list[str]:
    own = r["numpy_baseline"] == r["algorithm"]
    return [
        r["algorithm"],
        str(r["batch"]),
        f"{r['ms_per_step']:.3f}",
        f"{r['env_steps_per_s']:,.0f}",
        f"{r['ratio_to_numpy']:.1f}x" + ("" if own else f" (of {r['numpy_baseline'].upper()}'s)"),
        f"{r['ratio_to_composition']:.2f}x",
        "-" if r["ratio_to_reference"] is None else f"{r['ratio_to_reference']:.0f}x",
    ]


def table(payload: dict) -> Table:
    table = Table(
        title=f"Simulator.step on the paper scenario (N = 40, d = 2), {payload['weights']} weights, median of "
        f"{payload['repeats']}"
    )
    for col in COLUMNS:
        table.add_column(col, justify="right")
    for r in payload["results"]:
        table.add_row(*_cells(r))
    return table


def markdown(payload: dict) -> str:
    """The speed page: env-steps/s of one network advanced one step, and the ratios measured in the same run."""
    lines = [
        "# Speed of the simulator's step",
        "",
        f"`Simulator.step` on the paper scenario (N = 40, d = 2), {payload['weights']} weights, one thread; each "
        f"contender timed alternately, median of {payload['repeats']} repeats of at least 0.2 s, messages prepared "
        "outside the timed loop. x numpy: against the plain numpy step (`train/baseline.py`; RVO against CWTM's, it "
        "has none); x composition: against the composition of the standard operations (`Simulator(..., "
        "fused=False)`); x reference code: against the authors' numba time per iteration (pure Python for RVO). "
        "Compare ratios measured in one run: this is a shared machine.",
        "",
        *markdown_table(COLUMNS, [_cells(r) for r in payload["results"]]),
    ]
    return "\n".join(lines) + "\n"


ENV_COLUMNS = ("view", "n_envs", "steps/s", "simulator steps/s", "vec / simulator")
BUILD_COLUMNS = ("n_envs", "view", "build s", "reset s")


def _env_rows(payload: dict) -> list[list[str]]:
    rows = []
    for r in payload["env"]:
        sim = r.get("simulator_steps_per_s")
        cells = ["-", "-"] if sim is None else [f"{sim:,.0f}", f"{r['steps_per_s'] / sim:.2f}"]
        rows.append([r["view"], str(r["n_envs"]), f"{r['steps_per_s']:,.0f}", *cells])
    native, supersuit = payload["ppo"]["native"], payload["ppo"]["supersuit"]
    rows.append(["PPO native (shared)", "64", f"{native:,.0f}", "", ""])
    rows.append(["PPO SuperSuit", "64", "not installed" if supersuit is None else f"{supersuit:,.0f}", "", ""])
    return rows


def _build_rows(payload: dict) -> list[list[str]]:
    return [
        [n, view, f"{t['build_s']:.2f}", f"{t['reset_s']:.2f}"]
        for n, views in payload["build"].items()
        for view, t in views.items()
    ]


def _table(title: str, columns: tuple[str, ...], rows: list[list[str]]) -> Table:
    table = Table(title=title)
    for col in columns:
        table.add_column(col, justify="right")
    for row in rows:
        table.add_row(*row)
    return table


def env_table(payload: dict) -> Table:
    """``redgraf bench --env``: env-steps/s per view beside the bare simulator's, PPO's agent-steps/s, and the
    seconds to build and reset a large batch."""
    title = (
        f"Environment throughput, {payload['algorithm']} on paper (env-steps/s; PPO: agent-steps/s, 64 networks), "
        f"median of {payload['repeats']}"
    )
    return _table(title, ENV_COLUMNS, _env_rows(payload))


def build_table(payload: dict) -> Table:
    """Seconds to build a batch and to reset it once (the default warm start of 100 random-attack steps)."""
    title = "Building a batch of networks (seconds; reset: the first, with the default warm start)"
    return _table(title, BUILD_COLUMNS, _build_rows(payload))


def env_markdown(payload: dict) -> str:
    """The environments' speed page: ``env_table`` and ``build_table`` in markdown."""

    lines = [
        "# Speed of the environments",
        "",
        f"{payload['algorithm'].upper()} on the paper scenario, one thread, median of {payload['repeats']} repeats "
        "after an untimed warm-up: env-steps/s of each view beside the bare simulator's at the same batch, and PPO's "
        "agent-steps/s (training included) on 64 networks.",
        "",
        *markdown_table(ENV_COLUMNS, _env_rows(payload)),
        "",
        "Building a batch of networks and resetting it once (the reset runs the default warm start: 100 steps of the "
        "paper's random attack), in seconds:",
        "",
        *markdown_table(BUILD_COLUMNS, _build_rows(payload)),
    ]
    return "\n".join(lines) + "\n"
