"""The layering of the parts (issue 13): every import of a hexwire module sits at the top of its file
and goes to the importer's own part or to a lower layer, never sideways or up.

The files are found through pyproject.toml's package-dir (the folder of each package), read with
ast: nothing is imported, so a cycle or a heavy import cannot hide a violation."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# Lowest first. A module belongs to the longest part name that prefixes it; a hexwire module in
# no part is ground (schemas, payload, frame, zsession, vbus, ...). Parts in one layer are
# independent of each other.
LAYERS = [
    ("ground", ["hexwire"]),
    ("recording", ["hexwire.record"]),
    ("parts", ["hexwire.sim", "hexwire.brain", "hexwire.edge", "hexwire.keys"]),
    ("harness", ["hexwire.sim.scenario"]),
    # hexwire.record.cli: `hexwire record` finds the maze's walls with hexwire.maze
    ("laptop tools", ["hexwire.ops.replay", "hexwire.ops.view", "hexwire.ops.console", "hexwire.ops.foxglove",
                      "hexwire.record.cli"]),
    ("tuning", ["hexwire.ops.tune"]),
    ("supervisor", ["hexwire.ops.run"]),
    ("front door", ["hexwire.cli"]),
]
LAYER_OF = {part: k for k, (_, parts) in enumerate(LAYERS) for part in parts}


def part_of(module: str) -> str:
    best = "hexwire"
    for part in LAYER_OF:
        if (module == part or module.startswith(part + ".")) and len(part) > len(best):
            best = part
    return best


def package_dirs() -> dict[str, Path]:
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    dirs = {pkg: REPO / folder for pkg, folder in config["package-dir"].items()}
    return {pkg: dirs.get(pkg) or _nested(pkg, dirs) for pkg in config["packages"]}


def _nested(pkg: str, dirs: dict[str, Path]) -> Path:
    parent, _, leaf = pkg.rpartition(".")
    return (dirs.get(parent) or _nested(parent, dirs)) / leaf


def modules() -> dict[str, Path]:
    """module name -> file, every .py of every package"""
    found = {}
    for pkg, folder in package_dirs().items():
        for f in folder.glob("*.py"):
            found[pkg if f.stem == "__init__" else f"{pkg}.{f.stem}"] = f
    return found


def imports(module: str, path: Path) -> list[tuple[int, str, bool]]:
    """(line, imported hexwire module, at the top level?) for every import in the file"""
    tree = ast.parse(path.read_text(), str(path))
    top = set(tree.body)
    for node in tree.body:  # `if TYPE_CHECKING:` and try/except at the top count as top
        if isinstance(node, (ast.If, ast.Try)):
            top.update(ast.walk(node))
    package = module if path.stem == "__init__" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = ".".join(base[:len(base) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            names = [base] + [f"{base}.{a.name}" for a in node.names]  # `from x import submodule`
        else:
            continue
        for name in names:
            if name == "hexwire" or name.startswith("hexwire."):
                out.append((node.lineno, name, node in top))
    return out


MODULES = modules()


def test_the_packages_are_found():
    assert {"hexwire.schemas", "hexwire.record.recorder", "hexwire.sim.simulator", "hexwire.sim.scenario.harness",
            "hexwire.brain.core", "hexwire.edge.core", "hexwire.ops.console.server", "hexwire.ops.run.supervisor",
            "hexwire.cli"} <= set(MODULES)


def test_part_of():
    assert part_of("hexwire.sim.scenario.cli") == "hexwire.sim.scenario"
    assert part_of("hexwire.sim.bars") == "hexwire.sim"
    assert part_of("hexwire.maze") == "hexwire"
    assert part_of("hexwire.simx") == "hexwire"
    assert part_of("hexwire.frame.codec") == "hexwire"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down_and_sit_at_the_top(module):
    mine = part_of(module)
    wrong = []
    for line, name, at_top in imports(module, MODULES[module]):
        if name not in MODULES and name.rpartition(".")[0] in MODULES:
            continue  # `from pkg import function`: the package itself is listed as well
        theirs = part_of(name)
        where = f"{MODULES[module].relative_to(REPO)}:{line}: {name}"
        if not at_top:
            wrong.append(f"{where}: imported inside a function or class; move it to the top of the file")
        if theirs != mine and LAYER_OF[theirs] >= LAYER_OF[mine]:
            how = "sideways" if LAYER_OF[theirs] == LAYER_OF[mine] else "upward"
            wrong.append(f"{where}: {how} import, {mine} ({LAYERS[LAYER_OF[mine]][0]}) -> "
                         f"{theirs} ({LAYERS[LAYER_OF[theirs]][0]})")
    assert not wrong, "\n".join(wrong)


def test_a_violation_is_seen(tmp_path):
    """The check itself: an upward import inside a function, in a file shaped like the edge's."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from hexwire.ops.console import server\n")
    found = imports("hexwire.edge.bad", bad)
    assert (2, "hexwire.ops.console.server", False) in found
    assert LAYER_OF[part_of("hexwire.ops.console.server")] > LAYER_OF[part_of("hexwire.edge.bad")]
