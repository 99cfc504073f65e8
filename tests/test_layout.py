"""The house a newcomer reads (issue 13): every part folder has its README, every relative link in
a README leads somewhere, and nothing the product runs or tests reads outside the repository."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from test_import_direction import LAYER_OF, package_dirs

REPO = Path(__file__).resolve().parents[1]
OTHER_PART_FOLDERS = ["firmware", "schemas", "mazes", "recordings", "bench", "deploy", "tests"]
LINK = re.compile(r"\]\(([^)\s]+)\)")
CLIMBING = re.compile(r"(?:\.\./)+[\w.-]+")  # a relative path that goes up, and where to


def part_folders() -> list[Path]:
    dirs = package_dirs()
    parts = {dirs[p] for p in LAYER_OF if p in dirs}  # hexwire.cli is a module of the ground folder
    return sorted(parts | {REPO / f for f in OTHER_PART_FOLDERS})


@pytest.mark.parametrize("folder", part_folders(), ids=lambda p: str(p.relative_to(REPO)))
def test_every_part_folder_has_a_readme(folder):
    readme = folder / "README.md"
    assert readme.is_file(), f"{folder.relative_to(REPO)}/ has no README.md"
    first = next(line for line in readme.read_text().splitlines() if line.strip() and not line.startswith("#"))
    assert len(first) > 20, f"{readme.relative_to(REPO)}: starts with no sentence saying what the part is"


def readmes() -> list[Path]:
    tracked = subprocess.run(["git", "ls-files", "*README.md", "DESIGN.md"], cwd=REPO, capture_output=True,
                             text=True, check=True).stdout.split()
    return [REPO / p for p in tracked]


@pytest.mark.parametrize("readme", readmes(), ids=lambda p: str(p.relative_to(REPO)))
def test_links_lead_somewhere(readme):
    broken = []
    for target in LINK.findall(readme.read_text()):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = target.split("#", 1)[0]
        if not (readme.parent / path).exists():
            broken.append(target)
    assert not broken, f"{readme.relative_to(REPO)}: links to nothing: {broken}"


def test_the_front_door_is_short_and_starts_with_the_two_commands():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 140
    first_block = text.split("```", 2)[1]
    assert "make run" in first_block and "make test" in first_block


def test_no_code_reaches_outside_the_repository():
    """Nothing hexwire runs, installs or tests reads beside the repository: no code, Makefile or
    config holds a relative path that climbs out of it, read from its own folder or from the
    repository's root (where make and the tests run)."""
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    found = []
    for name in tracked:
        if not name.endswith((".py", ".c", ".h", ".mk", ".toml", ".json", ".json5", ".service", ".sh")) \
                and name not in ("Makefile", ".ci/run"):
            continue
        text = (REPO / name).read_text(errors="replace")
        for line in text.splitlines():
            for rel in CLIMBING.findall(line):
                outside = [not (base / rel).resolve().is_relative_to(REPO) for base in ((REPO / name).parent, REPO)]
                if all(outside):
                    found.append(f"{name}: {line.strip()}")
    assert not found, "\n".join(found)


def test_the_climbing_check_sees_a_path_out():
    assert CLIMBING.findall('Path("../elsewhere/mazes")') == ["../elsewhere"]
    assert not (REPO / "../elsewhere").resolve().is_relative_to(REPO)
