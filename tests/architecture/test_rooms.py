"""The package's rooms and what each may import (README, "Layout"), checked on the source
text with the standard library's ``ast``, so a forbidden import fails here even when it is
hidden inside a function.

Rooms: ``core`` (physics, numpy/scipy only), ``engine`` (the monolithic reference),
``fmu`` (the runtime the adapters use, the stamp, the build), ``cosim`` (SSP, parameters,
master, other hosts), ``experiments`` (studies built on the engines) and ``cli`` (commands
and plots: the only room that prints).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "src" / "dualcrane"
FMUS = ROOT / "fmus"

#: room -> the dualcrane modules (prefixes) it may import
ALLOWED = {
    "core": ("dualcrane.core",),
    "engine": ("dualcrane.core", "dualcrane.engine"),
    "fmu": ("dualcrane.core", "dualcrane.fmu"),
    "cosim": ("dualcrane.core", "dualcrane.cosim", "dualcrane.fmu.stamp", "dualcrane.fmu.interface"),
    "experiments": ("dualcrane.core", "dualcrane.engine", "dualcrane.cosim", "dualcrane.fmu",
                    "dualcrane.experiments"),
    "cli": ("dualcrane",),
}
#: third-party packages the physics core may use (everything else outside the standard library is refused)
CORE_THIRD_PARTY = {"numpy", "scipy"}
#: what an FMU's Python adapter may import of dualcrane: what the FMU vendors and runs
ADAPTER_ALLOWED = ("dualcrane.core", "dualcrane.fmu.runtime", "dualcrane.fmu.interface", "dualcrane.fmu.stamp",
                   "dualcrane.fmu.controller")


def _imports(path: Path, package: str | None) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path``; relative imports resolved
    against ``package``; ``from dualcrane import x`` counts as ``dualcrane.x``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = (package or "").split(".")
                parts = parts[:len(parts) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            if base.split(".")[0] == "dualcrane":  # from dualcrane.x import module_or_name
                for a in node.names:
                    sub = PKG.parent.joinpath(*base.split("."), a.name)
                    is_module = sub.with_suffix(".py").is_file() or (sub / "__init__.py").is_file()
                    out.append((node.lineno, f"{base}.{a.name}" if is_module else base))
            else:
                out.append((node.lineno, base))
    return out


def _modules():
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield path, ".".join(parts)


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ALLOWED else None


def test_every_module_lives_in_a_room():
    loose = [m for p, m in _modules() if m != "dualcrane" and _room(m) is None]
    assert not loose, f"modules outside the rooms {sorted(ALLOWED)}: {loose}"


@pytest.mark.parametrize("room", sorted(ALLOWED))
def test_room_imports_only_what_it_may(room):
    bad = []
    for path, module in _modules():
        if _room(module) != room:
            continue
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        for line, name in _imports(path, package):
            if name.split(".")[0] != "dualcrane" or name == "dualcrane":
                continue
            if not any(name == a or name.startswith(a + ".") for a in ALLOWED[room]):
                bad.append(f"{path.relative_to(ROOT)}:{line}: imports {name}")
    assert not bad, "\n".join(bad)


def test_core_uses_numpy_and_scipy_only():
    stdlib = set(sys.stdlib_module_names) - {"xml", "tkinter", "turtle"}
    bad = []
    for path, module in _modules():
        if _room(module) != "core":
            continue
        for line, name in _imports(path, module.rpartition(".")[0]):
            top = name.split(".")[0]
            if top == "dualcrane" or top in CORE_THIRD_PARTY or top in stdlib or top == "__future__":
                continue
            bad.append(f"{path.relative_to(ROOT)}:{line}: imports {name}")
    assert not bad, "the physics core imports what it must not (FMI, XML, plots, ...):\n" + "\n".join(bad)


def test_the_master_never_imports_the_build():
    for path in (PKG / "cosim").rglob("*.py"):
        names = [n for _, n in _imports(path, "dualcrane.cosim")]
        assert not any(n.startswith("dualcrane.fmu.build") for n in names), path


def test_adapters_import_only_the_core_and_the_fmu_runtime():
    adapters = [p for p in FMUS.glob("*/*.py") if not p.parent.name.startswith("_")]
    assert len(adapters) >= 6
    bad = []
    for path in adapters:
        for line, name in _imports(path, None):
            if name.split(".")[0] == "dualcrane" and not any(
                    name == a or name.startswith(a + ".") for a in ADAPTER_ALLOWED):
                bad.append(f"{path.relative_to(ROOT)}:{line}: imports {name}")
    assert not bad, "\n".join(bad)


def test_only_the_cli_prints():
    bad = []
    for path, module in _modules():
        if _room(module) == "cli":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not bad, "print() outside the CLI room: " + ", ".join(bad)


def test_the_checker_sees_a_forbidden_import(tmp_path):
    """The AST walk finds an import hidden in a function (so the contracts above can fail)."""
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from dualcrane.cosim import master\n    import matplotlib.pyplot\n")
    assert _imports(f, "dualcrane.core") == [(2, "dualcrane.cosim.master"), (3, "matplotlib.pyplot")]
