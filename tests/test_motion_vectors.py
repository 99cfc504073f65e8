"""The same answers from both builds (issue 12): the motor unit's IK, unit conversions and gait
planner, built with gcc for the host (the simulator's libmotor.so) and with avr-gcc for the
ATmega1284P (16-bit int, 32-bit double), answer every vector of schemas/vectors/motion.txt with
the same text, and that text is the file's expected column. The host runner is
build/hil/motion_vectors; the AVR image build/firmware/motion_vectors.elf (the motor unit's own
avr-gcc objects) runs under simavr through build/hil/motion_vectors_sim."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
VECTORS = ROOT / "schemas" / "vectors" / "motion.txt"
HOST = ROOT / "build" / "hil" / "motion_vectors"
SIM = ROOT / "build" / "hil" / "motion_vectors_sim"
ELF = ROOT / "build" / "firmware" / "motion_vectors.elf"


def vectors() -> list[tuple[str, str, str]]:
    """(name, kind, expected) of every vector line, in file order"""
    out = []
    for line in VECTORS.read_text().splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        col = [c.strip() for c in line.split("|")]
        out.append((col[0], col[1], col[3] if len(col) > 3 else ""))
    return out


def answers(cmd: list[str]) -> tuple[list[tuple[str, str]], subprocess.CompletedProcess]:
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    if run.returncode not in (0, 1):
        pytest.fail(f"{cmd[0]} failed ({run.returncode}): {run.stderr}")
    got = []
    for line in run.stdout.splitlines():
        name, _, answer = line.partition(" | ")
        got.append((name.strip(), answer.strip()))
    return got, run


@pytest.fixture(scope="module")
def runs():
    subprocess.run(["make", "-s", str(HOST.relative_to(ROOT)), str(SIM.relative_to(ROOT)), str(ELF.relative_to(ROOT))],
                   cwd=ROOT, check=True, capture_output=True)
    host, _ = answers([str(HOST), str(VECTORS)])
    avr, avr_run = answers([str(SIM), str(ELF), str(VECTORS)])
    return host, avr, avr_run


def first_mismatch(a: list[tuple[str, str]], b: list[tuple[str, str]]):
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return i, x, y
    if len(a) != len(b):
        return min(len(a), len(b)), None, None
    return None


def test_the_file_covers_every_kind_and_its_edges():
    v = vectors()
    kinds = {k for _, k, _ in v}
    assert kinds == {"rad_to_units", "units_to_rad", "unit_byte", "sqrt", "request", "ik", "gait", "gait_then",
                     "obstacle_gait"}
    assert len({n for n, _, _ in v}) == len(v), "vector names are unique"
    assert {f"byte_{b}" for b in range(256)} <= {n for n, _, _ in v}
    expected = {n: e for n, _, e in v}
    assert all(expected.values()), "every vector has its expected answer (make motion-vectors-write)"
    statuses = {e.split()[0] for n, k, e in v if k == "ik"}
    assert statuses == {"ok", "not_finite", "too_far", "too_close", "joint_limit"}
    assert expected["rad_nan"] == "511" and expected["rad_inf"] == "511"
    assert expected["byte_127"].split()[0] == "0" and expected["byte_0"].split()[0] == "-100"
    gaits = [e for n, k, e in v if k.startswith("gait")]
    assert {e.split()[0] for e in gaits} == {"step", "reposition", "blocked"}
    assert any(" next " in e for e in gaits)
    obstacle = [e for n, k, e in v if k == "obstacle_gait"]
    assert any(" next " in e for e in obstacle) and all("=" not in e for e in obstacle), "the box step is reachable"


def test_the_host_build_gives_the_expected_column(runs):
    host, _, _ = runs
    want = [(n, e) for n, _, e in vectors()]
    m = first_mismatch(want, host)
    assert m is None, f"vector {m[1] and m[1][0]}: expected '{m[1] and m[1][1]}', host build '{m[2] and m[2][1]}'"


def test_the_avr_build_gives_the_host_builds_answers(runs):
    host, avr, avr_run = runs
    assert len(host) == len(vectors())
    m = first_mismatch(host, avr)
    if m is not None:
        i, h, a = m
        bad = sum(1 for x, y in zip(host, avr) if x != y)
        pytest.fail(f"{bad} of {len(host)} vectors differ; the first, line {i + 1} of the answers, "
                    f"vector {h and h[0]}: host build '{h and h[1]}', AVR build '{a and a[1]}'")
    assert avr_run.returncode == 0, avr_run.stderr
