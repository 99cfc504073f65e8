"""The command line's habits, for every subcommand: a description in each --help, a metavar on
every option that takes a value (one style: FILE, DIR, N, S, HZ, ID, ...), the subcommand's own
usage on a bad flag, and `--json` meaning standard output holds exactly one JSON document."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from hexwire.cli import COMMANDS, build_parser
from hexwire.maze import MAZES_DIR

HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
RECORDINGS = Path(__file__).resolve().parent.parent / "recordings"


def parsers():
    def walk(parser, path):
        yield " ".join(path), parser
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield from walk(sub, path + [name])
    return list(walk(build_parser(list(COMMANDS)), ["hexwire"]))


@pytest.mark.parametrize("path, parser", parsers(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_help_has_a_description_and_every_value_a_metavar(path, parser):
    assert parser.description, f"{path} --help has no description"
    for action in parser._actions:
        if action.option_strings and action.nargs != 0 and action.choices is None and not isinstance(
                action, (argparse._HelpAction, argparse._VersionAction)):
            assert action.metavar, f"{path} {action.option_strings[0]}: no metavar (argparse would print " \
                                   f"{action.dest.upper()})"
            for m in action.metavar if isinstance(action.metavar, tuple) else (action.metavar,):
                stem = m.split(".")[0]  # FILE.rrd names the file's kind
                assert stem == stem.upper(), f"{path} {action.option_strings[0]}: {m}"


@pytest.mark.parametrize("argv, usage", [
    (["run", "--bogus"], "usage: hexwire run "),
    (["tune", "analyse", "--bogus"], "usage: hexwire tune analyse "),
    (["frame", "encode", "walk", "--bogus"], "usage: hexwire frame encode "),
    (["scenario", str(MAZES_DIR / "corridor.maze"), "--bogus"], "usage: hexwire scenario "),
])
def test_a_bad_flag_prints_the_subcommands_usage(argv, usage):
    proc = subprocess.run(HEXWIRE + argv, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.startswith(usage), proc.stderr
    assert "unrecognized arguments: --bogus" in proc.stderr and proc.stdout == ""


@pytest.mark.parametrize("argv", [
    ["tune", "analyse", "--json"],
    ["scenario", str(MAZES_DIR / "corridor.maze"), "--json", "--timeout", "2"],
    ["frame", "decode", "00", "87", "04", "FF", "7F", "81", "01"],
    ["replay", str(RECORDINGS / "corridor.mcap"), "--json", "--check"],
])
def test_json_output_is_one_document(argv):
    proc = subprocess.run(HEXWIRE + argv, capture_output=True, text=True, timeout=120)
    assert proc.returncode in (0, 1), proc.stderr
    json.loads(proc.stdout)  # one document, nothing before or after it
