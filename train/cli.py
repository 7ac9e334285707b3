"""The ``redgraf`` command line."""

from __future__ import annotations

import argparse
import sys

from redgraf_env.errors import ConfigurationError, RunFailedError
from redgraf_env.train.commands import COMMANDS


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

    for command in COMMANDS:
        command.add_parser(sub)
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
        next(c for c in COMMANDS if args.command == c.NAME).run(args)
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
