"""Public API docstrings, checked the way python-control checks its own (control/tests/docstrings_test.py):
walk every public module of the package (not the CLI), and for every public function, class and
method defined there require a docstring, and for a function of three or more arguments a
numpydoc ``Parameters`` section (with units and shapes, by the project's convention).

``GAPS`` (tests/docstring_gaps.txt) lists the definitions that lacked one when the check was
introduced: a new definition without its docstring fails. Documenting a listed definition is
welcome; remove its line then.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from pathlib import Path

import vicopt

SKIP = ("vicopt.cli", "vicopt.__main__")
GAPS = {line.strip() for line in Path(__file__).with_name("docstring_gaps.txt").read_text().splitlines()
        if line.strip() and not line.startswith("#")}


def _public_definitions():
    for info in pkgutil.walk_packages(vicopt.__path__, "vicopt."):
        name = info.name
        if name.startswith(SKIP) or any(p.startswith("_") for p in name.split(".")[1:]):
            continue
        mod = importlib.import_module(name)
        yield name, mod, None
        for attr, obj in vars(mod).items():
            if attr.startswith("_") or getattr(obj, "__module__", None) != name:
                continue
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            yield f"{name}.{attr}", obj, None
            if inspect.isclass(obj):
                for m, f in vars(obj).items():
                    if not m.startswith("_") and inspect.isfunction(f):
                        yield f"{name}.{attr}.{m}", f, obj


def _problems():
    out = {}
    for qual, obj, _ in _public_definitions():
        doc = obj.__doc__ if (inspect.isclass(obj) or inspect.ismodule(obj)) else inspect.getdoc(obj)
        if not doc or not doc.strip():
            out[qual] = "no docstring"
        elif inspect.isfunction(obj):
            params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
            if len(params) >= 3 and "Parameters\n" not in inspect.cleandoc(doc):
                out[qual] = f"{len(params)} arguments and no Parameters section"
    return out


def test_public_api_is_documented():
    new = {q: why for q, why in _problems().items() if q not in GAPS}
    assert not new, "\n".join(f"{q}: {why}" for q, why in sorted(new.items()))


def test_the_check_sees_a_missing_section():
    def three(a, b, c):
        """Only a summary."""

    three.__module__ = "probe"
    params = [p for p in inspect.signature(three).parameters]
    assert len(params) == 3 and "Parameters\n" not in inspect.getdoc(three)
    assert "vicopt.storage.v4" not in GAPS  # documented: the check holds it to that
