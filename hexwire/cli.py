"""The `hexwire` command line tool. Each part registers its own subcommands.

A part is imported only when its command runs (or for --help), so `hexwire frame` on the Pi does
not pay for python-control, numpy or the simulator."""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .extras import missing_package_message
from .usage import fail

MISSING_PACKAGE = 1  # exit code of a command whose extra is not installed

# command -> the module whose register(subparsers) adds it
COMMANDS = {
    "run": "hexwire.ops.run.supervisor",
    "sim": "hexwire.sim.cli",
    "edge": "hexwire.edge.cli",
    "button": "hexwire.edge.cli",
    "stop": "hexwire.edge.cli",
    "brain": "hexwire.brain.cli",
    "scenario": "hexwire.sim.scenario.cli",
    "record": "hexwire.record.cli",
    "replay": "hexwire.ops.replay.cli",
    "console": "hexwire.ops.console.cli",
    "tune": "hexwire.ops.tune.cli",
    "view": "hexwire.ops.view.cli",
    "foxglove": "hexwire.ops.foxglove.cli",
    "frame": "hexwire.frame.cli",
    "keys": "hexwire.keys.cli",
}


def _command_of(argv: list[str]) -> str | None:
    for arg in argv:
        if not arg.startswith("-"):
            return arg
        if arg in ("-h", "--help", "--version"):
            return None
    return None


def build_parser(commands: list[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hexwire", description="Software of the hexwire six-legged maze robot.")
    parser.add_argument("--version", action="version", version=f"hexwire {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    done = set()
    for command in commands:
        module = COMMANDS[command]
        if module not in done:
            try:
                importlib.import_module(module).register(sub)
            except ModuleNotFoundError as exc:  # a package of an extra this install lacks
                why = missing_package_message(exc)
                if why is None:
                    raise
                for name in (c for c, m in COMMANDS.items() if m == module):
                    _register_missing(sub, name, why)
            done.add(module)
    return parser


def _missing(command: str, why: str) -> int:
    print(f"hexwire {command}: {why}", file=sys.stderr, flush=True)
    return MISSING_PACKAGE


def _register_missing(sub, command: str, why: str) -> None:
    """`command` in the list, and when run (with any arguments, --help too) one line saying what to install."""
    p = sub.add_parser(command, help=f"(not installed: {why})", add_help=False)
    p.set_defaults(run=lambda args: _missing(args.command, why), missing_package=why)


def _chosen(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """the (sub)command's own parser that args went through, deepest first"""
    for action in parser._actions:  # argparse keeps its subparsers only here
        if isinstance(action, argparse._SubParsersAction):
            name = getattr(args, action.dest, None)
            if name in action.choices:
                return _chosen(action.choices[name], args)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = _command_of(argv)
    parser = build_parser([command] if command in COMMANDS else list(COMMANDS))
    args, unknown = parser.parse_known_args(argv)
    if unknown and not getattr(args, "missing_package", None):  # the subcommand's usage, not the top level's
        _chosen(parser, args).error(f"unrecognized arguments: {' '.join(unknown)}")
    if getattr(args, "zenoh_config", None):  # its TLS files, checked before any command starts
        tls = importlib.import_module("hexwire.tlsconfig")  # zenoh and cryptography: only when asked for
        try:
            tls.prepare(args.zenoh_config)
        except tls.TlsFileError as exc:
            return fail(args.command, str(exc))
        except ValueError:
            pass  # the command reports a config zenoh cannot read in its own words
    try:
        return args.run(args)
    except ModuleNotFoundError as exc:  # a package a command imports only when it needs it (--record, ...)
        why = missing_package_message(exc)
        if why is None:
            raise
        return _missing(args.command, why)


if __name__ == "__main__":
    sys.exit(main())
