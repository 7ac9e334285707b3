"""The ``redgraf`` command line."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from redgraf_env.errors import ConfigurationError, RunFailedError


def _count(low: int):
    """An argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {value}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _floats(text: str) -> list[float]:
    values = [_positive(t) for t in text.split(",") if t.strip()]
    if not values:
        raise argparse.ArgumentTypeError("give at least one value")
    return values


def _scenario_names(text: str) -> list[str]:
    from redgraf_env.scenario import SCENARIOS

    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [n for n in names if n not in SCENARIOS]
    if not names or unknown or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"give distinct named scenarios from {sorted(SCENARIOS)}, got {text!r}")
    return names


def _task_names(text: str) -> list[str]:
    """Task ids, names or globs (``redgraf_env.tasks.select``), checked here."""
    from redgraf_env.tasks import select

    names = [t.strip() for t in text.split(",") if t.strip()]
    try:
        return select(names or ["?"])
    except ConfigurationError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _algos(text: str) -> list[str]:
    from redgraf_env.agents.policy import ALGOS

    names = [t.strip().lower() for t in text.split(",") if t.strip()]
    if not names or set(names) - set(ALGOS) or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"give distinct SB3 algorithms from {list(ALGOS)}, got {text!r}")
    return names


def _algorithm(text: str) -> str:
    """An argparse type: a registered filter's name (imported when given, so that ``--help`` stays light)."""
    names = _names(text)
    if len(names) != 1:
        raise argparse.ArgumentTypeError(f"give one algorithm, got {text!r}")
    return names[0]


def _names(text: str) -> list[str]:
    from redgraf_env.algorithms import ALGORITHMS

    names = [t.strip().lower() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError("give at least one algorithm")
    unknown = [n for n in names if n not in ALGORITHMS]
    if unknown:
        raise argparse.ArgumentTypeError(f"unknown algorithm(s) {unknown}; choose from {sorted(ALGORITHMS)}")
    return names


def _seeds(text: str) -> list[int]:
    """Distinct seeds >= 0: "0,1,2", "0-4" or a mix ("0-2,7")."""
    values = []
    for part in (t.strip() for t in text.split(",") if t.strip()):
        lo, sep, hi = part.partition("-")
        values += list(range(_count(0)(lo), _count(0)(hi) + 1)) if sep else [_count(0)(part)]
    if not values or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"give distinct seeds >= 0, got {text!r}")
    return values


def _ints(text: str) -> list[int]:
    values = [_count(1)(t) for t in text.split(",") if t.strip()]
    if not values:
        raise argparse.ArgumentTypeError("give at least one value")
    return values


def _allow_weak_graph(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--allow-weak-graph",
        action="store_const",
        const="warn",
        default="strict",
        dest="robustness_check",
        help="run even when the graph is certified less robust than the theory assumes (a warning, not an error)",
    )


def _scenario_option(text: str) -> tuple[str, object]:
    """KEY=VALUE, the value an int, a float or a string."""
    key, sep, value = text.partition("=")
    if not (sep and key):
        raise argparse.ArgumentTypeError(f"give KEY=VALUE (e.g. heterogeneity=1), got {text!r}")
    for cast in (int, float):
        try:
            return key, cast(value)
        except ValueError:
            pass
    return key, value


def _scenario(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="paper", help="a named scenario")
    _scenario_options(parser)


def _scenario_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario-option",
        type=_scenario_option,
        action="append",
        default=[],
        dest="scenario_options",
        metavar="KEY=VALUE",
        help="a scenario option (redgraf_env.scenario.ScenarioSpec), e.g. heterogeneity=1 or d=3; repeatable",
    )


def _instance(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--instance",
        type=Path,
        default=None,
        metavar="FILE.npz",
        help="an instance file (graph, Byzantine set, functions, alpha, F, optional x0/y0; see redgraf_env.instance) "
        "in place of --scenario and the instance seed",
    )


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("redgraf-env")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse output paths that cannot be written before any computation starts."""
    from redgraf_env.io import check_writable

    for name in ("json_path", "write", "reference_out") + (("plot",) if args.command in ("graph", "certify") else ()):
        check_writable(getattr(args, name, None), "--" + {"json_path": "json"}.get(name, name.replace("_", "-")))
    for name in ("out", "trace") + (("plot",) if args.command in ("attack", "compare") else ()):
        check_writable(getattr(args, name, None), f"--{name}", folder=True)


OPTION_HELP = {
    "algorithms": "filters, comma-separated",
    "algorithm": "the filter attacked",
    "budget": "episodes x steps per attack and training steps",
    "out": "a fresh folder for the run's files",
    "json_path": "also write the JSON payload here",
    "weights": "averaging weights",
    "scenario": "a named scenario",
    "batch": "batch sizes, comma-separated",
    "episodes": "networks per evaluation",
    "steps": "steps per episode",
}
"""Help of the options that state no more than their name."""


ALGORITHM_HELP = "the filter: dgd, cwtm, sdfd, sdmmfd, rvo, an aggregator (redgraf graph lists them) or a plug-in's"
PLUGIN_HELP = (
    "import a module (a name, or a .py path) that registers your own filter, attack or scenario before the command "
    "runs (redgraf_env.plugins); repeatable, anywhere on the line"
)


def _plugins(argv: list[str]) -> list[str]:
    """``--plugin MODULE`` options, wherever they are on the line, loaded (``redgraf_env.plugins.load_plugins``);
    the rest of the line is returned."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--plugin", action="append", default=[])
    found, rest = pre.parse_known_args(argv)
    if found.plugin:
        from redgraf_env.plugins import load_plugins

        load_plugins(found.plugin)
    return rest


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="redgraf", description="REDGRAF Byzantine-resilient optimisation toolkit")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    parser.add_argument("--plugin", metavar="MODULE", action="append", default=[], help=PLUGIN_HELP)
    sub = parser.add_subparsers(dest="command", required=True)

    rep = sub.add_parser("reproduce", help="reproduce the paper's Section 6 experiment (Figure 3)")
    rep.add_argument("--alpha", type=_floats, default=[0.02, 0.04], help="step sizes")
    rep.add_argument("--seed", type=_count(0), default=44, help="scenario seed")
    rep.add_argument("--rounds", type=_count(1), default=4, help="independent rounds, run as one batch")
    rep.add_argument("--steps", type=_count(1), default=300, help="steps per round")
    rep.add_argument("--algorithms", type=_names, default=["sdmmfd", "sdfd", "cwtm", "rvo"])
    rep.add_argument("--weights", choices=["random", "uniform"], default="random")
    _scenario(rep)
    rep.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="folder for the PNG figures")
    rep.add_argument("--json", type=Path, default=None, dest="json_path")
    rep.add_argument(
        "--trace", type=Path, default=None, help="write DIR/<algorithm>.npz for round 0 of the first alpha"
    )
    _instance(rep)
    rep.add_argument(
        "--fresh-init", action="store_true", help="draw x[0] even when the instance file carries initial states"
    )
    _allow_weak_graph(rep)

    ben = sub.add_parser("bench", help="simulator steps per second")
    ben.add_argument("--algorithms", type=_names, default=["cwtm", "sdfd", "sdmmfd", "rvo"])
    ben.add_argument("--batch", type=_ints, default=[1, 64, 1024])
    ben.add_argument("--weights", choices=["random", "uniform"], default="random")
    ben.add_argument("--repeats", type=_count(1), default=7, help="timed repeats")
    ben.add_argument("--json", type=Path, default=None, dest="json_path")
    ben.add_argument("--env", action="store_true", help="benchmark the RL environments and PPO instead")
    ben.add_argument("--ppo-steps", type=_count(1), default=16_384, help="timed PPO steps per run (with --env)")
    ben.add_argument(
        "--no-tune", action="store_true", help="leave glibc's allocator untuned (see redgraf_env.allocator)"
    )

    gra = sub.add_parser("graph", help="a scenario's graph: degrees, certified robustness, each algorithm's needs")
    _scenario(gra)
    gra.add_argument("--seed", type=_count(0), default=44, help="scenario seed")
    gra.add_argument("--time-limit", type=_positive, default=120.0, help="seconds for the robustness MILP")
    gra.add_argument("--json", type=Path, default=None, dest="json_path")
    gra.add_argument("--plot", type=Path, default=None, help="PNG file for a render of the network")
    _instance(gra)

    cer = sub.add_parser("certify", help="a certified bound on what any Byzantine behaviour can do, per filter")
    cer.add_argument(
        "--algorithms", type=_names, default=None, help="filters, comma-separated (default cwtm,sdmmfd,sdfd,rvo)"
    )
    _scenario(cer)
    cer.add_argument("--seed", type=_count(0), default=44, help="scenario seed")
    cer.add_argument(
        "--weights", choices=["random", "uniform"], default="random", help="averaging weights the bound holds for"
    )
    cer.add_argument("--json", type=Path, default=None, dest="json_path")
    cer.add_argument("--plot", type=Path, default=None, help="PNG file for the boxes that hold every state")
    _instance(cer)
    _allow_weak_graph(cer)

    att = sub.add_parser("attack", help="evaluate attacks on one filter: steady-state table, curves, JSON")
    att.add_argument("--algorithm", default="cwtm", type=_algorithm, help=ALGORITHM_HELP)
    att.add_argument(
        "--attack",
        default="all",
        help="comma-separated attack names; 'all' = every attack but 'whitebox' (e.g. all,whitebox)",
    )
    _scenario(att)
    att.add_argument("--episodes", type=_count(1), default=16, help="evaluation episodes")
    att.add_argument("--steps", type=_count(1), default=300, help="steps per episode")
    att.add_argument("--seed", type=_count(0), default=44, help="instance and evaluation seed")
    att.add_argument("--json", type=Path, default=None, dest="json_path")
    att.add_argument("--plot", type=Path, default=None, help="folder for attacks_<algorithm>.png")
    _instance(att)
    _allow_weak_graph(att)

    cmp = sub.add_parser("compare", help="every algorithm x the attack library on one instance: the most robust first")
    cmp.add_argument("--algorithms", type=_names, default=None, help="default: every algorithm")
    cmp.add_argument("--attack", default="all", help="comma-separated attack names, or 'all'")
    _scenario(cmp)
    cmp.add_argument("--episodes", type=_count(1), default=16)
    cmp.add_argument("--steps", type=_count(1), default=300)
    cmp.add_argument("--seed", type=_count(0), default=44, help="instance and evaluation seed")
    cmp.add_argument("--learned", type=_count(0), default=0, help="also train a PPO attacker of N steps per algorithm")
    cmp.add_argument("--out", type=Path, default=Path("runs/compare"), help="folder of the learned attackers' runs")
    cmp.add_argument("--json", type=Path, default=None, dest="json_path")
    cmp.add_argument("--plot", type=Path, default=None, help="folder for compare.png")
    _instance(cmp)
    _allow_weak_graph(cmp)

    tun = sub.add_parser("tune", help="Optuna search over an SB3 algorithm's hyperparameters on one benchmark task")
    tun.add_argument("--task", required=True, type=_task_names, help="a task id or name")
    tun.add_argument("--algo", default="ppo", choices=["ppo", "sac", "td3"])
    tun.add_argument("--trials", type=_count(1), default=20, help="trials this worker runs")
    tun.add_argument("--timesteps", type=_count(1), default=50_000, help="training steps per trial")
    tun.add_argument("--storage", default=None, help="an Optuna storage URL shared by workers, e.g. sqlite:///tune.db")
    tun.add_argument("--study-name", default=None, help="default: <task>-<algo>")
    tun.add_argument("--seed", type=_count(0), default=0, help="sampler and training seed")
    tun.add_argument("--out", type=Path, default=Path("runs/tune"), help="folder of the trials' runs")
    tun.add_argument("--write", type=Path, default=None, help="the tuned YAML (default OUT/tuned.yaml)")
    tun.add_argument("--pruner", choices=["median", "none"], default="median", help="none: every trial runs to its end")

    tas = sub.add_parser("tasks", help="the benchmark's registered tasks: sizes, horizon, reference figures")
    tas.add_argument("--json", type=Path, default=None, dest="json_path")
    tas.add_argument("--markdown", action="store_true", help="print the table as markdown (the README's)")

    bmk = sub.add_parser("benchmark", help="train SB3 algorithms on benchmark tasks over seeds; normalised scores")
    bmk.add_argument(
        "--tasks", type=_task_names, default=None, help="task ids, names or globs (default: all; --quick: two)"
    )
    bmk.add_argument(
        "--algos", type=_algos, default=None, help="SB3 algorithms (default ppo,sac,td3; --quick: ppo,td3)"
    )
    bmk.add_argument("--seeds", type=_seeds, default=None, help="training seeds (default 0-4; --quick: 0-2)")
    bmk.add_argument("--timesteps", type=_count(1), default=None, help="steps per run (default 200,000; --quick 4,096)")
    bmk.add_argument("--quick", action="store_true", help="a smoke preset that finishes in minutes")
    bmk.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    bmk.add_argument("--json", type=Path, default=None, dest="json_path")
    bmk.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds another benchmark")
    bmk.add_argument(
        "--calibrate", action="store_true", help="recompute the tasks' reference figures (package data) instead"
    )
    bmk.add_argument("--engine", choices=["local", "ray"], default="local", help="ray: the runs as Ray Tune trials")
    bmk.add_argument("--address", default=None, help="with --engine ray: a Ray cluster to join (default: a local Ray)")
    bmk.add_argument(
        "--concurrent", type=_count(1), default=None, help="runs trained at a time (default 1; --engine ray: 2 trials)"
    )
    bmk.add_argument("--tuned", action="store_true", help="use train/configs/tuned/<task>-<algo>.yaml where it exists")
    bmk.add_argument("--no-whitebox", action="store_true", help="with --calibrate: leave the white-box attack out")
    bmk.add_argument("--reference-out", type=Path, default=None, help="with --calibrate: the file to write")

    tra = sub.add_parser("train", help="train an SB3 attacker against one filter (resumable)")
    tra.add_argument("--algorithm", type=_algorithm, help=f"{ALGORITHM_HELP} (default cwtm)")
    tra.add_argument("--algo", choices=["ppo", "sac", "td3"], help="the SB3 algorithm (default ppo)")
    tra.add_argument("--scenario", help="a named scenario (default paper)")
    tra.add_argument("--instance-seed", type=_count(0), help="seed of the scenario instance (default 44)")
    tra.add_argument(
        "--timesteps",
        type=_count(1),
        default=None,
        help="total training steps, a target counted from 0",
    )
    tra.add_argument("--n-envs", type=_count(1), default=None, help="networks per batch (default: the config's)")
    tra.add_argument("--mode", choices=["joint", "shared"], default=None)
    tra.add_argument(
        "--task",
        default=None,
        help="a benchmark task id (redgraf tasks): replaces --algorithm, --scenario, the instance",
    )
    tra.add_argument("--seed", type=_count(0), help="training seed (default 0)")
    tra.add_argument("--out", type=Path, default=Path("runs/train"))
    tra.add_argument("--config", type=Path, default=None, help="YAML merged over the algorithm's defaults")
    tra.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override, e.g. hyperparams.n_steps=64"
    )
    tra.add_argument(
        "--engine", choices=["sb3", "rllib"], default="sb3", help="rllib: RLlib multi-agent PPO on --task (ray extra)"
    )
    tra.add_argument("--iterations", type=_count(1), default=2, help="with --engine rllib: PPO iterations")
    tra.add_argument("--wandb", action="store_true", help="also log to Weights & Biases, offline (needs wandb)")
    tra.add_argument("--resume", action="store_true", help="continue from OUT/checkpoints/latest")
    tra.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a run")
    tra.add_argument("--no-progress", action="store_true", help="no progress bar")
    _instance(tra)
    _allow_weak_graph(tra)

    st = sub.add_parser("stress", help="stress-test each filter's R* bound with every attack and a learned one")
    st.add_argument("--algorithms", type=_names, default=["cwtm", "sdfd", "sdmmfd", "rvo"])
    st.add_argument(
        "--scenario",
        type=_scenario_names,
        default=["paper", "tight"],
        help="named scenarios, comma-separated",
    )
    _scenario_options(st)
    st.add_argument("--budget", choices=["quick", "standard", "full"], default="quick")
    st.add_argument(
        "--weights",
        choices=["random", "uniform"],
        default="random",
        help="averaging weights of every run (the certified bound is the one for these weights)",
    )
    st.add_argument("--seed", type=_count(0), default=44, help="instance seed, also of the evaluation")
    st.add_argument("--seeds", type=_seeds, default=[0], help="training seeds of the learned attacker, e.g. 0,1,2,3,4")
    st.add_argument("--out", type=Path, default=Path("runs/stress"))
    st.add_argument("--json", type=Path, default=None, dest="json_path")
    st.add_argument("--whitebox", action="store_true", help="also run the white-box attack (minutes per filter)")
    st.add_argument(
        "--warm-start",
        action="store_true",
        help="clone the white-box attack into the learned attackers before RL (runs it, as --whitebox)",
    )
    st.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override of the learned attackers' training configuration, applied last, e.g. env.action_mode=rank",
    )
    st.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a stress run")
    _instance(st)
    _allow_weak_graph(st)

    wc = sub.add_parser(
        "worstcase", help="the exact worst case on a small network (a MILP) and every attack scored against it"
    )
    wc.add_argument("--algorithm", default="cwtm", choices=["cwtm", "rvo"], help="the filter (modelled exactly)")
    _scenario(wc)
    wc.set_defaults(scenario="small")
    wc.add_argument("--seed", type=_count(0), default=0, help="instance and x[0] seed")
    wc.add_argument("--horizon", type=_count(1), default=4, help="steps T of the attack")
    wc.add_argument("--objective", choices=["x_star", "x_c"], default="x_star", help="max_i |x_i[T] - x*| or - x_c")
    wc.add_argument("--weights", choices=["uniform"], default="uniform")
    wc.add_argument("--time-limit", type=_positive, default=600.0, help="seconds for the MILP")
    wc.add_argument("--attack", default="all", help="attacks to score: comma-separated names, or 'all'")
    wc.add_argument("--out", type=Path, default=Path("runs/worstcase"))
    wc.add_argument("--json", type=Path, default=None, dest="json_path")
    wc.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a worst-case run")
    _allow_weak_graph(wc)

    fr = sub.add_parser(
        "frontier", help="sweep the conditioning and step size: where is R* tight, where do attacks act?"
    )
    fr.add_argument("--kappa", type=_floats, default=[1.2, 2.0, 5.0, 20.0, 143.0], help="eigenvalue ranges [1, kappa]")
    fr.add_argument("--alpha-fraction", type=_floats, default=[0.1, 1.0], help="step sizes as fractions of 1/L~")
    fr.add_argument(
        "--algorithms", type=_names, default=["cwtm", "sdfd", "sdmmfd", "rvo"], help="filters, comma-separated"
    )
    fr.add_argument(
        "--budget", choices=["quick", "standard", "full"], default="quick", help="episodes x steps per attack"
    )
    fr.add_argument("--learned", action="store_true", help="also train a PPO attacker at every point (slow)")
    fr.add_argument("--weights", choices=["random", "uniform"], default="random", help="averaging weights of every run")
    fr.add_argument("--seed", type=_count(0), default=44, help="instance seed")
    fr.add_argument("--out", type=Path, default=Path("runs/frontier"), help="a fresh folder for the run")
    fr.add_argument("--json", type=Path, default=None, dest="json_path", help="also write the JSON payload here")
    fr.add_argument("--overwrite", action="store_true", help="delete OUT first if it holds a frontier run")
    _allow_weak_graph(fr)
    for command in sub.choices.values():  # every option's default in --help
        command.formatter_class = argparse.ArgumentDefaultsHelpFormatter
        for action in command._actions:
            if action.help is None and action.option_strings:
                action.help = OPTION_HELP.get(action.dest, action.dest.replace("_", " "))
    return parser


USAGE, FAILED = 2, 1
"""Exit statuses: a configuration or usage error (nothing was computed), and a run that failed."""


class CommandError(SystemExit):
    """A one-line error on stderr and the exit status ``code`` (``--debug`` raises the original instead)."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(code)
        self.message = message
        print(message, file=sys.stderr)

    def __str__(self) -> str:
        return self.message


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        argv = _plugins(argv)
    except ConfigurationError as err:
        raise CommandError(f"redgraf: configuration error: {err}", USAGE) from None
    args = build_parser().parse_args(argv)
    if not getattr(args, "no_tune", False):
        from redgraf_env.allocator import tune_allocator

        tune_allocator()
    try:
        _check_outputs(args)
        if args.command == "reproduce":
            from redgraf_env.train.reproduce import reproduce

            reproduce(
                args.alpha,
                seed=args.seed,
                rounds=args.rounds,
                steps=args.steps,
                algorithms=args.algorithms,
                weights=args.weights,
                scenario=args.scenario,
                out=args.out,
                json_path=args.json_path,
                trace=args.trace,
                robustness_check=args.robustness_check,
                instance=args.instance,
                fresh_init=args.fresh_init,
                scenario_options=dict(args.scenario_options),
            )
        elif args.command == "bench":
            from redgraf_env.train.bench import bench, bench_env

            if args.env:
                bench_env(args.algorithms[0], args.batch, ppo_steps=args.ppo_steps, json_path=args.json_path)
            else:
                bench(args.algorithms, args.batch, weights=args.weights, repeats=args.repeats, json_path=args.json_path)
        elif args.command == "graph":
            from redgraf_env.train.graph import graph_report

            graph_report(
                args.scenario,
                args.seed,
                args.time_limit,
                json_path=args.json_path,
                plot=args.plot,
                instance=args.instance,
                **dict(args.scenario_options),
            )
        elif args.command == "certify":
            from redgraf_env.train.certify import certify_command

            certify_command(
                args.algorithms,
                args.scenario,
                args.seed,
                args.weights,
                json_path=args.json_path,
                plot=args.plot,
                instance=args.instance,
                robustness_check=args.robustness_check,
                **dict(args.scenario_options),
            )
        elif args.command == "attack":
            from redgraf_env.train.attack import attack_command

            attack_command(
                args.algorithm,
                args.attack,
                args.scenario,
                args.episodes,
                args.steps,
                args.seed,
                json_path=args.json_path,
                plot=args.plot,
                robustness_check=args.robustness_check,
                instance=args.instance,
                scenario_options=dict(args.scenario_options),
            )
        elif args.command == "compare":
            from redgraf_env.train.compare import compare

            compare(
                args.algorithms,
                args.attack,
                args.scenario,
                args.episodes,
                args.steps,
                args.seed,
                json_path=args.json_path,
                plot=args.plot,
                learned=args.learned,
                out=args.out,
                robustness_check=args.robustness_check,
                instance=args.instance,
                scenario_options=dict(args.scenario_options),
            )
        elif args.command == "tune":
            from redgraf_env.train.tune import tune

            if len(args.task) != 1:
                raise ConfigurationError(f"--task names one task, got {args.task}")
            tune(
                args.task[0],
                args.algo,
                args.trials,
                args.timesteps,
                args.out,
                args.storage,
                args.study_name,
                args.seed,
                args.write,
                pruner=args.pruner,
            )
        elif args.command == "tasks":
            from redgraf_env.train.benchmark import tasks_table

            tasks_table(json_path=args.json_path, markdown=args.markdown)
        elif args.command == "benchmark":
            from redgraf_env.tasks import latest
            from redgraf_env.train.benchmark import PACKAGE_REFERENCE, benchmark_command, calibrate

            if args.calibrate:
                tasks = latest() if args.tasks is None else args.tasks
                calibrate(tasks, args.reference_out or PACKAGE_REFERENCE, whitebox=not args.no_whitebox)
            else:
                benchmark_command(args)
        elif args.command == "train" and args.engine == "rllib":
            from redgraf_env.train.ray_engine import rllib_train

            if args.task is None:
                raise ConfigurationError("--engine rllib trains on a benchmark task: give --task (redgraf tasks)")
            rllib_train(args.task, args.iterations, args.seed, args.out)
        elif args.command == "train":
            from redgraf_env.train.train import train

            train(
                args.algorithm,
                args.algo,
                args.scenario,
                args.timesteps,
                args.n_envs,
                args.mode,
                args.seed,
                args.out,
                args.config,
                args.set,
                args.resume,
                args.instance_seed,
                progress_bar=not args.no_progress,
                instance=args.instance,
                robustness_check=args.robustness_check,
                overwrite=args.overwrite,
                task=args.task,
                wandb=args.wandb,
            )
        elif args.command == "stress":
            from redgraf_env.train.stress import stress

            stress(
                args.algorithms,
                args.scenario,
                args.budget,
                args.seed,
                args.out,
                args.json_path,
                args.robustness_check,
                instance=args.instance,
                whitebox=args.whitebox,
                overwrite=args.overwrite,
                seeds=args.seeds,
                scenario_options=dict(args.scenario_options),
                warm_start=args.warm_start,
                training=args.set,
                weights=args.weights,
            )
        elif args.command == "worstcase":
            from redgraf_env.agents import FOUND, LESSONS
            from redgraf_env.train.attack import attack_names
            from redgraf_env.train.worstcase import worstcase

            names = attack_names(args.attack) + ([*FOUND, *LESSONS] if args.attack == "all" else [])
            worstcase(
                args.algorithm,
                args.scenario,
                args.seed,
                args.horizon,
                args.objective,
                args.weights,
                args.out,
                args.json_path,
                args.time_limit,
                names,
                args.overwrite,
                dict(args.scenario_options),
                args.robustness_check,
            )
        elif args.command == "frontier":
            from redgraf_env.train.frontier import frontier

            frontier(
                args.kappa,
                args.alpha_fraction,
                args.algorithms,
                args.budget,
                args.seed,
                args.out,
                args.json_path,
                learned=args.learned,
                robustness_check=args.robustness_check,
                overwrite=args.overwrite,
                weights=args.weights,
            )
    except ConfigurationError as err:
        if args.debug:
            raise
        raise CommandError(f"redgraf: configuration error: {err}", USAGE) from None
    except (RunFailedError, MemoryError, OSError) as err:
        if args.debug:
            raise
        what = "ran out of memory (a smaller --batch or --episodes?)" if isinstance(err, MemoryError) else str(err)
        raise CommandError(f"redgraf {args.command} failed: {what}", FAILED) from None
    except KeyboardInterrupt:
        hint = f"; continue with: redgraf train ... --out {args.out} --resume" if args.command == "train" else ""
        print(f"redgraf: interrupted{hint}", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
