"""Imports point one way: foundation <- methods <- closed loops <- outputs <- CLI.

Every ``import`` and ``from ... import`` statement of the package (also those inside functions:
a lazy import is still a dependency) is read from the source with :mod:`ast`, resolved to the
vicopt module it names, and both ends are mapped to a layer. An import of a higher layer fails;
so does an import between two rooms of the same layer (e.g. export <-> sweep) unless it is listed
in ``SIDEWAYS`` with its reason. The layers are the README's layout table.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "vicopt"

#: Layer of each room (the first component below ``vicopt``). Top-level modules are the
#: foundation, with the packages of FOUNDATION_PACKAGES; every other package must be listed.
LAYERS = {
    "foundation": 0,
    "filters": 1, "designer": 1, "baselines": 1, "analysis": 1,
    "sim": 2,
    "export": 3, "reports": 3, "sweep": 3, "audit": 3,
    "cli": 4,
}
#: Packages that are part of the foundation room (they and the top-level modules import each other).
FOUNDATION_PACKAGES = {"sampled"}
LAYER_NAMES = ["foundation", "methods", "closed loops", "outputs", "CLI"]

#: Allowed imports between rooms of one layer, with the reason.
SIDEWAYS = {
    ("designer", "filters"): "the designer starts its solver from a filter's output (initial guess)",
    ("audit", "export"): "the audit reads the messages the exporter defines (msgs.py types, cdr.py bulk decoding)",
}


def _room(module: str) -> str:
    parts = module.split(".")
    assert parts[0] == "vicopt"
    if len(parts) == 1:
        return "foundation"
    sub = parts[1]
    if sub in FOUNDATION_PACKAGES:
        return "foundation"
    if (PKG / sub).is_dir():
        return sub
    return "cli" if sub == "__main__" else "foundation"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(name: str, is_package: bool, source: str):
    """(line, imported vicopt module) of every import statement of one module's source."""
    package = name if is_package else name.rsplit(".", 1)[0]
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "vicopt":
                    yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "vicopt":
                continue
            # "from . import session" names a submodule: judge the submodule
            for a in node.names:
                sub = f"{target}.{a.name}"
                sub_path = PKG.parent / Path(*sub.split("."))
                yield node.lineno, sub if (sub_path.is_dir() or sub_path.with_suffix(".py").is_file()) else target


def _violations(modules):
    """Messages for the wrong imports of ``modules``: (name, is_package, source, label) tuples."""
    bad = []
    for src, is_package, source, label in modules:
        src_room = _room(src)
        for line, target in _imports(src, is_package, source):
            dst_room = _room(target)
            if dst_room == src_room:
                continue
            ls, ld = LAYERS[src_room], LAYERS[dst_room]
            if ld > ls:
                bad.append(f"{label}:{line}: {src} ({LAYER_NAMES[ls]}) imports "
                           f"{target} ({LAYER_NAMES[ld]}): points up")
            elif ld == ls and (src_room, dst_room) not in SIDEWAYS:
                bad.append(f"{label}:{line}: {src} imports {target}: sideways "
                           f"within {LAYER_NAMES[ls]}")
    return bad


def test_every_package_has_a_layer():
    rooms = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    known = set(LAYERS) | FOUNDATION_PACKAGES
    assert rooms <= known, f"packages without a layer (add them here and to the README): {rooms - known}"


def test_no_import_points_up_or_sideways():
    files = sorted(PKG.rglob("*.py"))
    assert len(files) > 40
    bad = _violations((_module_name(f), f.name == "__init__.py", f.read_text(), str(f.relative_to(PKG.parent)))
                      for f in files)
    assert not bad, "\n".join(bad)


def test_the_check_sees_a_wrong_import():
    # the checker itself must be able to fail: a foundation module importing the CLI lazily,
    # a closed loop importing the plots, and a sideways import between two outputs
    source = (PKG / "profile.py").read_text() + "\n\ndef _f():\n    from .cli import main\n"
    bad = _violations([("vicopt.profile", False, source, "profile.py")])
    assert len(bad) == 1 and "points up" in bad[0] and "vicopt.cli" in bad[0]
    bad = _violations([("vicopt.sim.run", False, "from ..reports.plots import save_figure\n", "run.py")])
    assert len(bad) == 1 and "vicopt.reports.plots" in bad[0]
    bad = _violations([("vicopt.export.tables", False, "import vicopt.sweep.runner\n", "tables.py")])
    assert len(bad) == 1 and "sideways" in bad[0]
    assert not _violations([("vicopt.cli.check", False, "from ..conditions import check\n", "check.py")])
    # a foundation package is the foundation: it may import a top-level module, not a method
    assert not _violations([("vicopt.sampled.held", False, "from ..conditions import held_rate\n", "held.py")])
    bad = _violations([("vicopt.sampled.held", False, "from ..designer import axis\n", "held.py")])
    assert len(bad) == 1 and "points up" in bad[0]


@pytest.mark.parametrize("module, heavy", [
    ("vicopt.problem", ("vicopt.sim.", "vicopt.designer", "vicopt.filters", "vicopt.cli", "pinocchio", "casadi")),
    ("vicopt.conditions", ("vicopt.sim.", "vicopt.designer", "pinocchio", "casadi", "matplotlib")),
    ("vicopt.export", ("vicopt.sim.", "pinocchio", "casadi")),
])
def test_importing_a_layer_loads_nothing_above_it(module, heavy):
    import subprocess
    import sys

    code = (f"import sys, {module}; "
            f"bad = sorted(m for m in sys.modules if m.startswith({heavy!r})); print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
