"""A Pi install with the Pi's needs only (issue 26): the `edge` extra alone (what the Pi runs: the
edge, the recorder, the brain) in a fresh virtual environment, its dependencies from PyPI (pip's
cache makes a second run quick), and hexwire's bare install beside it; a command whose extra is
missing says which one to install instead of a traceback. And `hexwire edge` imports only what it
uses (in this venv, where everything is installed, so an import too many would succeed unseen).

The wheel is built once from this checkout with this venv's setuptools (as tests/test_wheel.py
does); about 30 s with pip's cache warm, a minute or two cold."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from zenoh_helpers import free_port

REPO = Path(__file__).resolve().parents[1]
LAPTOP_ONLY = ("numpy", "control", "matplotlib", "tqdm", "rerun", "scipy")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation",
                        "--no-index", "-q", "-w", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    (found,) = out.glob("hexwire-*.whl")
    return found


def fresh_venv(path: Path, requirement: str) -> Path:
    """A venv at path with `requirement` installed from PyPI by this venv's pip; its python."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--clear", str(path)], check=True, timeout=120)
    python = path / "bin" / "python"
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q",
                        "--disable-pip-version-check", requirement], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"pip install {requirement} (from PyPI):\n{r.stdout}\n{r.stderr}"
    return python


@pytest.fixture(scope="module")
def edge_venv(wheel, tmp_path_factory) -> Path:
    return fresh_venv(tmp_path_factory.mktemp("venv-edge"), f"{wheel}[edge]")


@pytest.fixture(scope="module")
def bare_venv(wheel, tmp_path_factory) -> Path:
    return fresh_venv(tmp_path_factory.mktemp("venv-bare"), str(wheel))


def hexwire(python: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("HEXWIRE_") and k != "PYTHONPATH"}
    return subprocess.run([str(python.parent / "hexwire"), *args], capture_output=True, text=True, timeout=120,
                          cwd=cwd, env=dict(env, PYTHONNOUSERSITE="1", HEXWIRE_ZENOH_PORT=str(free_port())))


def installed(python: Path, modules) -> list[str]:
    code = f"import importlib.util as u; print(' '.join(m for m in {tuple(modules)!r} if u.find_spec(m)))"
    return subprocess.run([str(python), "-c", code], capture_output=True, text=True, check=True).stdout.split()


def test_the_edge_extra_alone_runs_the_edge(edge_venv, tmp_path):
    r = hexwire(edge_venv, "edge", "--help", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.startswith("usage: hexwire edge"), r.stderr
    for command in ("brain", "record", "stop", "button", "frame"):
        r = hexwire(edge_venv, command, "--help", cwd=tmp_path)
        assert r.returncode == 0 and f"usage: hexwire {command}" in r.stdout, (command, r.stderr)


def test_the_edge_extra_installs_no_laptop_package(edge_venv):
    assert installed(edge_venv, LAPTOP_ONLY) == []
    assert installed(edge_venv, ("zenoh", "mcap", "zstandard", "foxglove", "jsonschema_rs")) == \
        ["zenoh", "mcap", "zstandard", "foxglove", "jsonschema_rs"]


@pytest.mark.parametrize("command, extra", [(["sim", "--maze", "mazes/l-turn.maze"], "laptop"),
                                            (["tune", "--help"], "laptop"),
                                            (["scenario", "x.maze", "--json"], "laptop"),
                                            (["replay", "--help"], "laptop")])
def test_a_laptop_command_says_which_extra_to_install(edge_venv, tmp_path, command, extra):
    r = hexwire(edge_venv, *command, cwd=tmp_path)
    assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith(f"hexwire {command[0]}: needs ") and f"pip install 'hexwire[{extra}]'" in r.stderr, r.stderr


def test_the_command_list_shows_what_is_not_installed(edge_venv, tmp_path):
    r = hexwire(edge_venv, "--help", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "edge" in r.stdout and "not installed" in r.stdout and "hexwire[laptop]" in r.stdout, r.stdout


def test_the_bare_install_names_the_edge_extra_for_recording(bare_venv, tmp_path):
    assert installed(bare_venv, ("mcap", "foxglove", *LAPTOP_ONLY)) == []
    assert hexwire(bare_venv, "edge", "--help", cwd=tmp_path).returncode == 0
    r = hexwire(bare_venv, "edge", "--bus", "sim", "--spi-dir", str(tmp_path), "--record", str(tmp_path), cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert "pip install 'hexwire[edge]'" in r.stderr, r.stderr
    r = hexwire(bare_venv, "record", "--out", f"{tmp_path}/", cwd=tmp_path)
    assert r.returncode == 1 and "pip install 'hexwire[edge]'" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_hexwire_edge_imports_only_what_it_uses():
    """The modules `hexwire edge` loads (its parser and every module its run imports at the top),
    in this venv where the recorder, numpy and jsonschema are all installed."""
    code = ("import sys; from hexwire import cli; cli.build_parser(['edge']); "
            "print(' '.join(sorted(sys.modules)))")
    loaded = set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                cwd=REPO).stdout.split())
    assert "hexwire.edge.node" in loaded and "zenoh" in loaded  # what it does use
    unused = {m for m in loaded if m.split(".")[0] in ("mcap", "foxglove", "zstandard", "lz4", "numpy", "jsonschema",
                                                       "control", "matplotlib", "tqdm")
              or m.startswith(("hexwire.record", "hexwire.sim", "hexwire.ops"))}
    assert not unused, f"hexwire edge imports what it does not use: {sorted(unused)}"


def test_the_extras_nest_so_the_tests_install_everything():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    assert "hexwire[laptop,view]" in extras["test"] and "hexwire[edge]" in extras["laptop"]
    names = {e: {d.split(">")[0].split("<")[0].split("[")[0].strip() for d in deps} for e, deps in extras.items()}
    base = {d.split(">")[0].strip() for d in project["dependencies"]}
    assert not (names["edge"] | base) & {"numpy", "control", "matplotlib", "tqdm", "rerun-sdk"}, (names["edge"], base)
