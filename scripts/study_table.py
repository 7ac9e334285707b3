"""Print `redgraf tune` studies as the README's markdown table: the default trial, the best, every trial.

    python scripts/study_table.py runs/tune200k_ppo_CWTM_tight.db [more .db files]

Each row is one study (one storage file): the last evaluation of trial 0 (the algorithm's default configuration), the
best complete trial with its number, learning rate and actor init, and every trial's last evaluation in order (``p``:
pruned at the value shown, ``f``: failed, no value).
"""

from __future__ import annotations

import sys

import optuna


def _value(trial: optuna.trial.FrozenTrial) -> str:
    if trial.state == optuna.trial.TrialState.COMPLETE:
        return f"{trial.value:.4g}"
    if trial.state == optuna.trial.TrialState.PRUNED and trial.intermediate_values:
        return f"{trial.intermediate_values[max(trial.intermediate_values)]:.4g}p"
    return "f"


def row(storage: str) -> str:
    summaries = optuna.get_all_study_summaries(storage, include_best_trial=False)
    if len(summaries) != 1:
        raise SystemExit(f"{storage} holds {len(summaries)} studies; a row reads one study per file")
    (summary,) = summaries
    study = optuna.load_study(study_name=summary.study_name, storage=storage)
    trials = sorted(study.trials, key=lambda t: t.number)
    best = study.best_trial
    lr, init = best.params["learning_rate"], best.params.get("actor_init")
    return (
        f"| {summary.study_name} | {_value(trials[0])} | {best.value:.4g} ({best.number}, {lr:.1e}, {init}) | "
        f"{', '.join(_value(t) for t in trials)} |"
    )


def main(paths: list[str]) -> None:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    print("| study | default (trial 0) | best (trial, learning rate, init) | every trial |")
    print("|---|---|---|---|")
    for path in paths:
        print(row(f"sqlite:///{path}"))


if __name__ == "__main__":
    main(sys.argv[1:])
