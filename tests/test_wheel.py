"""The product as a user installs it: a non-editable wheel of this checkout in a fresh virtual
environment, run from a folder far from the repository. `frame`, `scenario`, `replay`, `view` and
`run` find their schemas, mazes, web assets and firmware host libraries in the installed package.

The wheel is built with this venv's setuptools (no build isolation, so nothing is downloaded) and
installed without its dependencies, which the fresh venv takes from this venv through a .pth line:
a plain path entry, so this venv's editable hexwire is never activated there."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
import urllib.request
import zipfile
from pathlib import Path

import pytest

from zenoh_helpers import free_port

REPO = Path(__file__).resolve().parents[1]
URL = re.compile(r"http://127\.0\.0\.1:(\d+)/")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    # what the wheel carries of the firmware (make test has built it all; these are up to date)
    subprocess.run(["make", "-s", "host-libs", "build/hil/libhexwire_avr.so", "build/firmware/sensor.elf",
                    "build/firmware/motor.elf"], cwd=REPO, check=True, capture_output=True, timeout=300)
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation",
                        "--no-index", "-q", "-w", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    (found,) = out.glob("hexwire-*.whl")
    return found


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> dict:
    """A fresh venv with the wheel in it, a work folder outside the repository and the environment
    to run `hexwire` in (no HEXWIRE_* variable pointing anywhere)."""
    venv = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--clear", str(venv)], check=True, timeout=60)
    python = venv / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    deps = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (site / "hexwire_test_deps.pth").write_text("".join(f"{d}\n" for d in deps))
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
                        "-q", str(wheel)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    work = tmp_path_factory.mktemp("work")
    env = {k: v for k, v in os.environ.items() if not k.startswith("HEXWIRE_") and k != "PYTHONPATH"}
    env.update(PYTHONUNBUFFERED="1", PYTHONNOUSERSITE="1")
    return {"venv": venv, "python": python, "site": site, "tool": venv / "bin" / "hexwire", "work": work, "env": env}


def hexwire(inst: dict, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([str(inst["tool"]), *args], cwd=inst["work"], env=inst["env"], capture_output=True,
                          text=True, timeout=timeout)


def test_the_wheel_carries_schemas_mazes_web_assets_and_the_built_firmware(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {"hexwire/schema_files/messages.json", "hexwire/schema_files/keys.json",
                "hexwire/schema_files/robot.json", "hexwire/ops/console/web/index.html", "hexwire/brain/params.json",
                "hexwire/ops/foxglove/hexwire-layout.json"}
    expected |= {f"hexwire/schema_files/zenoh/{p.name}" for p in (REPO / "schemas" / "zenoh").glob("*.json")}
    expected |= {f"hexwire/mazes/{p.name}" for p in (REPO / "mazes").glob("*.maze")}
    expected |= {f"hexwire/ops/console/web/{p.name}" for p in (REPO / "ops-console" / "console" / "web").iterdir()}
    expected |= {f"hexwire/build/{p.relative_to(REPO / 'build')}" for p in (REPO / "build" / "host").glob("lib*.so")}
    expected |= {"hexwire/build/host/libmotor.so", "hexwire/build/host/libsensor.so", "hexwire/build/hil/libhexwire_avr.so",
                 "hexwire/build/firmware/sensor.elf", "hexwire/build/firmware/motor.elf"}
    assert expected <= names, sorted(expected - names)
    assert not [n for n in names if n.startswith(("hexwire/recordings", "hexwire/schema_files/vectors"))]
    assert "-py3-none-linux_" in wheel.name  # machine code inside: tagged for this platform


def test_the_installed_hexwire_reads_nothing_of_the_repository(installed):
    code = ("import json, sys, hexwire.cli, hexwire.sim.simulator, hexwire.ops.run.supervisor, hexwire.ops.view.cli\n"
            "from hexwire import schemas\nfrom hexwire.maze import MAZES_DIR\n"
            "from hexwire.sim.firmware import host_lib_dir\nfrom hexwire.ops.console.server import WEB_DIR\n"
            "schemas.robot(); schemas.key('cmd_walk'); schemas.load('zenoh/cmd_walk.schema.json')\n"
            "files = [m.__file__ for n, m in sys.modules.items() if n.startswith('hexwire') and getattr(m, '__file__', None)]\n"
            "print(json.dumps({'dirs': [str(schemas.schemas_dir()), str(MAZES_DIR), str(host_lib_dir()), str(WEB_DIR)],"
            " 'files': files}))")
    r = subprocess.run([str(installed["python"]), "-c", code], cwd=installed["work"], env=installed["env"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    found = json.loads(r.stdout)
    package = str((installed["site"] / "hexwire").resolve())
    for path in found["dirs"] + found["files"]:
        assert str(Path(path).resolve()).startswith(package + os.sep), path
    assert len(found["files"]) > 20


def test_installed_frame_scenario_replay_and_view_work_from_any_folder(installed):
    r = hexwire(installed, "frame", "encode", "walk", "x=1", "y=0", "rotation=0", "auto=1")
    assert r.returncode == 0 and r.stdout.strip() == "00 84 04 FF 7F 7F 01", r.stderr

    maze = installed["site"] / "hexwire" / "mazes" / "corridor.maze"
    r = hexwire(installed, "scenario", str(maze), "--json", "--timeout", "120", timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads(r.stdout)
    assert summary["exited"] and summary["collisions"] == 0 and summary["firmware"] == "host"

    # the AVR images under simavr, from the install too (a short run: the harness and both images load)
    r = hexwire(installed, "scenario", str(maze), "--firmware", "avr", "--json", "--timeout", "1", timeout=120)
    assert r.returncode in (0, 1), r.stdout + r.stderr
    summary = json.loads(r.stdout)
    assert summary["firmware"] == "avr" and {"sensor", "motor"} <= set(summary["avr"]) and summary["sim_time_s"] >= 1

    golden = installed["work"] / "corridor.mcap"
    shutil.copyfile(REPO / "recordings" / "corridor.mcap", golden)
    r = hexwire(installed, "replay", golden.name, "--check", timeout=120)
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr

    assert hexwire(installed, "view", "--help").returncode == 0
    r = hexwire(installed, "view", golden.name, "--out", "corridor.rrd", timeout=120)
    assert r.returncode == 0, r.stderr
    assert "not found" not in r.stdout + r.stderr  # the maze the recording names, from the installed mazes
    assert (installed["work"] / "corridor.rrd").stat().st_size > 0


def test_installed_run_serves_the_console_page_and_stops_on_sigint(installed):
    port = free_port()
    env = dict(installed["env"], HEXWIRE_ZENOH_PORT=str(free_port()))
    proc = subprocess.Popen([str(installed["tool"]), "run", "--port", str(port)], cwd=installed["work"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # the default maze, the installed firmware host libraries
        assert URL.search(line), f"no address on stdout: {line!r}\n{proc.stderr.read() if proc.poll() is not None else ''}"
        assert "training maze" in line
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as resp:
            assert resp.status == 200 and b"console.js" in resp.read()
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/console.js", timeout=5) as resp:
            assert resp.status == 200
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=40)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert list((installed["work"] / "recordings" / "live").glob("*.mcap")), err  # under the current folder
