"""The stress test's report (``redgraf stress``): per scenario a table, ``tightness.png`` and every filter's
``curves_<filter>.png``; ``report.md`` over them all."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.table import Table

from redgraf_env.io import atomic_write
from redgraf_env.plotting import save_figure
from redgraf_env.train.report import fmt
from redgraf_env.train.report.attack import attack_figure
from redgraf_env.train.stress import LEARNED_METRICS, StressResult


def write_report(result: StressResult, out: Path, console: Console) -> None:
    """Print each scenario's table and write its figures and ``out/report.md`` (the run folder of ``stress``)."""
    payload = result.payload
    for name, scenario in payload["scenarios"].items():
        report = scenario["algorithms"]
        for alg, evaluations in result.evaluations[name].items():
            attack_figure(alg, evaluations, out / name / f"curves_{alg}.png", top=6, where=name)
        console.print(table(name, payload["budget"], report))
        tightness_figure(report, out / name / "tightness.png", name)
    scenarios = {n: s["algorithms"] for n, s in payload["scenarios"].items()}
    atomic_write(out / "report.md", markdown(scenarios, payload["budget"], payload["seed"]))
    console.print(f"wrote {out / 'report.md'}, {out / 'results.json'} and the figures under {out}/<scenario>/")


def _iqms(learned: dict) -> dict:
    """The learned attacker's row: the IQM over seeds of each metric (None where it does not apply)."""
    return {k: None if learned[k] is None else learned[k]["iqm"] for k in LEARNED_METRICS}


def _rows(r: dict) -> dict[str, dict]:
    """Every attack's figures of one filter, the learned attacker as its IQM over seeds."""
    return {
        **r["attacks"],
        **r["found"],
        **({"whitebox": r["whitebox"]} if "whitebox" in r else {}),
        **({"learned (IQM)": _iqms(r["learned"])} if "learned" in r else {}),
    }


def tightness_figure(report: dict, path: Path, where: str = "") -> Path:
    """Per filter, every attack's mean steady max_i ||x_i - x_c|| over R* (over the attack-free floor where R* does
    not apply), sorted, on an axis fitted to the attacks so that they separate; C / R* and the floor marked; ``where``
    names the instance in the title."""
    import matplotlib.pyplot as plt

    algs = list(report)
    fig, axes = plt.subplots(1, len(algs), figsize=(3.6 * len(algs), 4.6), squeeze=False)
    for ax, alg in zip(axes[0], algs, strict=True):
        r = report[alg]
        rows = _rows(r)
        by_R = r["R_star"] is not None
        floor = rows["none"]["max_dist_xc"]
        value = {n: e["max_dist_xc"] / (e["R_star"] if by_R and e["R_star"] else floor) for n, e in rows.items()}
        order = sorted(value, key=value.get)
        colours = [
            "C3" if n == r["strongest"] else "C1" if n.startswith(("learned", "whitebox")) else "0.5" for n in order
        ]
        ax.barh(range(len(order)), [value[n] for n in order], color=colours)
        ax.set_yticks(range(len(order)), order, fontsize=7)
        low, high = min(value.values()), max(value.values())
        pad = 0.08 * (high - low) + 1e-12
        ax.set_xlim(max(0.0, low - pad), high + pad)
        marks = {"floor (none)": value["none"]}
        if by_R and r["cap"] is not None:
            marks["C / R*"] = r["cap"] / r["R_star"]
        off = []
        for (label, x), ls in zip(marks.items(), (":", "--"), strict=False):
            if ax.get_xlim()[0] <= x <= ax.get_xlim()[1]:
                ax.axvline(x, color="k", ls=ls, lw=1, label=label)
            else:
                off.append(f"{label} = {x:.3g} off-scale")
        xlabel = "max‖x_i−x_c‖ / R*" if by_R else "max‖x_i−x_c‖ / floor (R* n/a)"
        ax.set_xlabel("\n".join([xlabel, *off]), fontsize=8)
        ax.set_title(f"{alg}: strongest {r['strongest']}", fontsize=9)
        ax.legend(fontsize=6, loc="lower right")
    if where:
        fig.suptitle(f"{where}: every attack's distance to x_c, per filter", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def _vs(r: dict, attack: str) -> str:
    """The learned attacker against ``attack`` in steady max_i ||x_i - x*||: IQM over seeds and the CI's ends
    (``attack`` "base": the residual base, the seeds' own ratios)."""
    if attack == "base":
        stats, ref = r["learned"]["over_base"], 1.0
        if stats is None:
            return "n/a"
    else:
        stats, ref = r["learned"]["max_dist"], r["attacks"][attack]["max_dist"]
    lo, hi = stats["ci"]
    spread = f" [{lo / ref:.2f}, {hi / ref:.2f}]" if len(stats["per_seed"]) > 1 else ""
    return f"{stats['iqm'] / ref:.2f}{spread}"


GLOSSARY = (
    "x*: the minimiser of the regular agents' average function, where the network should end.",
    "x_c: the contraction centre of the paper's theorem: c*, the centre of the regular minimisers' smallest ball, for "
    "CWTM and RVO; y[∞], the limit of the filters' reference states (the run's final mean y), for SDFD and SDMMFD.",
    "R*: the paper's radius: where the theorem's assumptions hold (`assumptions`), the regular states end within R* of "
    "x_c whatever the Byzantine nodes send. R* bound: its a-priori figure (Lemma: r_c <= (sqrt(d) + 1) r*).",
    "C: our cap on the same distance from the same contraction constants (docs/stress_science.md), tighter than R*.",
    "achieved: the strongest attack's steady max_i ‖x_i − x_c‖ (steady: the mean over the last 10% of the steps, then "
    "over the episodes); tightness = achieved / R*, achieved / C likewise.",
    "strongest: the attack with the largest tightness where R* applies, else the largest steady max_i ‖x_i − x*‖; "
    "`ranked by` shows that figure.",
    "floor: the same distance with no attack (`none`); effect = (achieved − floor) / (C − floor), the share of the room "
    "between the floor and C that the attack takes.",
    "certified: a bound on limsup max_i ‖x_i − x*‖ that holds for every Byzantine behaviour, computed for this "
    "instance (`redgraf_env.certify`); bracket = certified / the strongest attack's max_i ‖x_i − x*‖ (1 = exact).",
    "learned / random, learned / base: the learned attackers' max_i ‖x_i − x*‖ over the paper's random attack's, and "
    "over their residual base's (IQM over the training seeds, the 95% CI's ends when there are several). A trained "
    "policy is the learned attacker only where it beats its base on validation episodes of its own by more than "
    "their noise; elsewhere the base is kept (learned / base = 1).",
    "any-time bound, violation: whether a step broke a bound that holds at every step (CWTM, RVO), and whether any run "
    "broke a bound whose assumptions hold (its trajectory is then saved).",
)
"""Every column of the report in words."""


def ranked_by(r: dict) -> str:
    """The figure the strongest attack was ranked by: its tightness where R* applies, else its max_i ‖x_i − x*‖."""
    if r["tightness"] is not None:
        return f"tightness {r['tightness']:.3g}"
    return f"max‖x_i−x*‖ {_rows(r)[r['strongest']]['max_dist']:.4g}"


def markdown(scenarios: dict, budget: str, seed: int, figures: bool = True) -> str:
    """``report.md``: per scenario the table of filters, then per filter its sentence and every attack's row; with
    ``figures``, the figures of the run folder."""
    lines = [f"# Stress test: budget {budget}, seed {seed}", "", *(f"- {g}" for g in GLOSSARY), ""]
    for name, report in scenarios.items():
        lines += [
            f"## {name}",
            "",
            "| filter | assumptions | strongest | ranked by | achieved | R* | R* bound | tightness | C | achieved / C | "
            "floor | effect | certified | bracket | learned / random | learned / base | any-time bound | violation |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for alg, r in report.items():
            learned = ("n/a", "n/a") if "learned" not in r else (_vs(r, "random"), _vs(r, "base"))
            anytime = "n/a" if r["anytime_violation"] is None else "broken" if r["anytime_violation"] else "holds"
            lines.append(
                f"| {alg} | {'hold' if r['assumptions_hold'] else 'not all'} | {r['strongest']} | {ranked_by(r)} | "
                f"{fmt(r['achieved'], 4)} | {fmt(r['R_star'], 4)} | {fmt(r['R_star_bound'], 4)} | "
                f"{fmt(r['tightness'])} | {fmt(r['cap'], 4)} | {fmt(r['cap_tightness'])} | {fmt(r['floor'], 4)} | "
                f"{fmt(r['attack_effect'])} | {fmt(r.get('certified'), 4)} | {fmt(r.get('bracket'))} | {learned[0]} | {learned[1]} | "
                f"{anytime} | {'**YES**' if r['violation'] else 'no'} |"
            )
        lines += ["", f"![tightness]({name}/tightness.png)" if figures else "", ""]
        for alg, r in report.items():
            th = r["theory"]
            lines += [
                f"### {name}: {alg}",
                "",
                f"gamma {fmt(th['gamma'])}, x_c {th['x_c_source']}, rate {fmt(th['rate'])}, reduction "
                f"{th['reduction'] or 'none'}, cap rate q_C {fmt(th['cap_rate'])}. Theory: {th['reason']}",
                "",
                bracket_sentence(r),
                "",
                *([selection_sentence(r), ""] if "learned" in r else []),
                "| attack | max‖x_i−x_c‖ | / R* | / C | max‖x_i−x*‖ | ‖x̄−x*‖ | diameter |",
                "|---|---|---|---|---|---|---|",
            ]
            for attack, e in sorted(_rows(r).items(), key=lambda kv: -kv[1]["max_dist_xc"]):
                lines.append(
                    f"| {attack} | {e['max_dist_xc']:.4g} | {fmt(e['ratio_R'])} | {fmt(e['ratio_C'])} | "
                    f"{e['max_dist']:.4g} | {e['dist']:.4g} | {e['diameter']:.4g} |"
                )
            lines += ["", f"![{alg}]({name}/curves_{alg}.png)" if figures else "", ""]
    return "\n".join(lines)


def bracket_sentence(r: dict) -> str:
    """The verdict in words: between which two numbers the worst attack lies, and how far R* is above them."""
    rows = _rows(r)
    name = max(rows, key=lambda n: rows[n]["max_dist"] or 0.0)
    low = rows[name]["max_dist"]
    if r.get("certified") is None:
        words = (
            f"The strongest attack found (`{name}`) reaches max‖x_i−x*‖ = {low:.4g}; no certified bound applies to "
            "this filter here (`redgraf_env.certify`), so the worst case is not bracketed."
        )
    else:
        words = (
            f"On this instance the worst any attacker can do lies between {low:.4g} (`{name}`) and {r['certified']:.4g} "
            f"(certified, {r['certified_kind']}) in max‖x_i−x*‖: B/A = {r['certified'] / low:.3g}."
        )
    if r["tightness"]:
        words += f" R* is {1 / r['tightness']:.3g} times what the strongest attack reaches around x_c."
    R = r["theory"].get("R_star_bound")
    if R is not None and r.get("certified_xc"):
        words += f" R* (a priori) is {R / r['certified_xc']:.3g} times the certified bound around x_c ({r['certified_xc']:.4g})."
    return words


def selection_sentence(r: dict) -> str:
    """Per training seed, what the stress test kept as the learned attacker and on which figures."""
    parts = []
    for seed, sel in zip(r["learned"]["seeds"], r["learned"]["selection"], strict=True):
        best = max((k for k in sel["scores"] if k != "base"), key=sel["scores"].get)
        parts.append(
            f"seed {seed}: {'the base' if sel['kept'] == 'base' else sel['kept']} (validation, {sel['episodes']} "
            f"episodes: best policy `{best}` {sel['scores'][best]:.4g}, base {sel['scores']['base']:.4g}; reported "
            f"{sel['reported']:.4g}, base {sel['base_reported']:.4g})"
        )
    return f"Learned attackers over `{r['residual_base']}`: " + "; ".join(parts) + "."


def table(name: str, budget: str, report: dict) -> Table:
    table = Table(title=f"stress test ({name}, {budget}): mean steady max‖x_i−x_c‖ of the strongest attack per filter")
    for col in (
        "filter",
        "strongest",
        "ranked by",
        "achieved",
        "R*",
        "tight",
        "C",
        "/C",
        "floor",
        "effect",
        "certified",
        "bracket",
        "learned/random",
        "learned/best hand",
        "learned/base",
        "any-time",
        "violation",
    ):
        table.add_column(col, justify="right")
    for alg, r in report.items():
        ratios = ("-", "-", "-")
        if "learned" in r:
            ratios = (_vs(r, "random"), _vs(r, r["best_hand_made"]["name"]), _vs(r, "base"))
        anytime = "n/a" if r["anytime_violation"] is None else "[red]broken[/]" if r["anytime_violation"] else "holds"
        table.add_row(
            alg,
            r["strongest"],
            ranked_by(r),
            fmt(r["achieved"], 4),
            fmt(r["R_star"], 4),
            fmt(r["tightness"]),
            fmt(r["cap"], 4),
            fmt(r["cap_tightness"]),
            fmt(r["floor"], 4),
            fmt(r["attack_effect"]),
            fmt(r.get("certified"), 4),
            fmt(r.get("bracket")),
            *ratios,
            anytime,
            "[bold red]YES[/]" if r["violation"] else "no",
        )
    return table
