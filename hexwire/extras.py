"""Which extra of hexwire's install brings a package a command lacks, said in one line instead of a
traceback. pyproject.toml is the source: the installed distribution's requirements
(importlib.metadata) say which extra lists each package (`edge`: what the Pi runs; `laptop`: the
laptop's tools and the simulator; `view`: rerun)."""

from __future__ import annotations

import re
from importlib import metadata

DISTRIBUTION = "hexwire"
# import name -> distribution, where they differ
DISTRIBUTION_OF = {"zenoh": "eclipse-zenoh", "foxglove": "foxglove-sdk", "rerun": "rerun-sdk",
                   "jsonschema_rs": "jsonschema-rs"}
_NAME = re.compile(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)")
_EXTRA = re.compile(r"""extra\s*==\s*["']([^"']+)["']""")


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def requirements() -> list[tuple[str, str | None]]:
    """(distribution, extra or None for a dependency of every install) of the installed hexwire;
    empty when hexwire is not installed (a bare checkout on sys.path)."""
    try:
        reqs = metadata.requires(DISTRIBUTION) or []
    except metadata.PackageNotFoundError:
        return []
    out = []
    for req in reqs:
        name, extra = _NAME.match(req), _EXTRA.search(req)
        if name:
            out.append((_canonical(name.group(1)), extra.group(1) if extra else None))
    return out


def missing_package_message(exc: ModuleNotFoundError) -> str | None:
    """What to install for the package `exc` says is missing, or None when it is not one of
    hexwire's dependencies (then it is a fault to show as it is)."""
    module = (exc.name or "").split(".")[0]
    if not module or module == DISTRIBUTION:
        return None
    dist = _canonical(DISTRIBUTION_OF.get(module, module))
    reqs = requirements()
    direct = [extra for name, extra in reqs if name == dist and extra != "test"]
    if not direct:
        return None if reqs else f"needs the package {dist} ({module}), which is not installed"
    if None in direct:
        return (f"needs {dist} ({module}), a dependency of every hexwire install, which is missing: "
                f"reinstall hexwire (pip install --force-reinstall hexwire)")
    extra = direct[0]
    return (f"needs {dist} ({module}), which this install lacks: it comes with the extra '{extra}' "
            f"(pip install 'hexwire[{extra}]')")
