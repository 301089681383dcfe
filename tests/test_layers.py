"""The layering rule, read from the sources: a lower layer or wing never imports a higher one.

Layers, low to high: robots, models, controller, safety_monitor. Inside safety_monitor, low to high:
the package root (its version) with pretrained and runtime, then data, learning, scenarios, and the
top (cli, testing, __main__). Every import counts, function-local ones included.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robots", "models", "controller", "safety_monitor")
RANK = {
    "robots": 0,
    "models": 1,
    "controller": 2,
    "safety_monitor": 3,  # the package root: __init__ (loaded with any wing)
    "safety_monitor.pretrained": 3,
    "safety_monitor.runtime": 3,
    "safety_monitor.data": 4,
    "safety_monitor.learning": 5,
    "safety_monitor.scenarios": 6,
    "safety_monitor.top": 7,
}
TOP = ("cli", "testing", "__main__")


def layer(module: str) -> str | None:
    """The layer or wing of a dotted module name, None for third-party modules."""
    parts = module.split(".")
    if parts[0] not in PACKAGES:
        return None
    if parts[0] == "safety_monitor" and len(parts) > 1:
        if parts[1] in TOP:
            return "safety_monitor.top"
        if f"safety_monitor.{parts[1]}" in RANK:
            return f"safety_monitor.{parts[1]}"
    return parts[0]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path: Path) -> list[str]:
    """Every module ``path`` imports, relative imports resolved against its package."""
    return imports_in(path.read_text(), module_name(path), path.name == "__init__.py", str(path))


def imports_in(source: str, module: str, is_package: bool = False, filename: str = "<source>") -> list[str]:
    """Every module the source of ``module`` imports (``from . import x`` as the package itself)."""
    found = []
    package = module.split(".")
    if not is_package:
        package.pop()
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                resolved = node.module or ""
            else:
                base = package[: len(package) - (node.level - 1)]
                resolved = ".".join([*base, node.module] if node.module else base)
            found.append(resolved)
            found += [f"{resolved}.{alias.name}" for alias in node.names]  # from pkg import wing
    return found


SOURCES = sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py"))


def test_every_package_is_seen() -> None:
    layers = {layer(module_name(p)) for p in SOURCES}
    assert layers == set(RANK)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_import_reaches_up(path: Path) -> None:
    own = layer(module_name(path))
    assert own is not None
    upward = []
    for name in imports(path):
        target = layer(name)
        if target is not None and RANK[target] > RANK[own]:
            upward.append(name)
    assert upward == [], f"{own} must not import {upward}"


def test_the_runtime_wing_imports_no_torch() -> None:
    """Statically, beside the clean-interpreter test in tests/safety_monitor/runtime: the runtime
    wing, the layers under it and the package root's modules it may import (all but the top)."""
    wings = ("safety_monitor.runtime", "safety_monitor.pretrained", "safety_monitor", "robots", "models", "controller")
    runtime = [p for p in SOURCES if layer(module_name(p)) in wings]
    assert {"safety_monitor.atomic_write", "safety_monitor.runtime.monitor"} <= {module_name(p) for p in runtime}
    for path in runtime:
        assert not [n for n in imports(path) if n.split(".")[0] == "torch"], path


def test_relative_imports_are_resolved() -> None:
    source = "from . import monitor\nfrom ..data import dataset\nfrom .verdict import Verdict\nimport torch\n"
    found = set(imports_in(source, "safety_monitor.runtime.probe"))
    assert {"safety_monitor.runtime.monitor", "safety_monitor.data", "safety_monitor.runtime.verdict", "torch"} <= found
    assert layer("safety_monitor.data") == "safety_monitor.data"  # an upward import from the runtime, seen
    assert "safety_monitor.x" in imports_in("from .. import x\n", "safety_monitor.runtime", is_package=True)
