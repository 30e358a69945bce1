"""Public API docstrings, checked the way python-control checks its own (control/tests/docstrings_test.py):
walk every public module of the package (not the CLI), and for every public function, class and
method defined there require a docstring, and for a function of three or more arguments a
numpydoc ``Parameters`` section (with units and shapes, by the project's convention).

There is no list of known gaps: every public definition is documented, and a new one without
its docstring fails.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from typing import Optional

import vicopt

SKIP = ("vicopt.cli", "vicopt.__main__")


def _public_definitions():
    for info in pkgutil.walk_packages(vicopt.__path__, "vicopt."):
        name = info.name
        if name.startswith(SKIP) or any(p.startswith("_") for p in name.split(".")[1:]):
            continue
        mod = importlib.import_module(name)
        yield name, mod
        for attr, obj in vars(mod).items():
            if attr.startswith("_") or getattr(obj, "__module__", None) != name:
                continue
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            yield f"{name}.{attr}", obj
            if inspect.isclass(obj):
                for m, f in vars(obj).items():
                    if not m.startswith("_") and inspect.isfunction(f):
                        yield f"{name}.{attr}.{m}", f


def _problem(obj) -> Optional[str]:
    """What the docstring of a module, class or function lacks (None: nothing)."""
    doc = obj.__doc__ if (inspect.isclass(obj) or inspect.ismodule(obj)) else inspect.getdoc(obj)
    if not doc or not doc.strip():
        return "no docstring"
    if inspect.isfunction(obj):
        params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
        if len(params) >= 3 and "Parameters\n" not in inspect.cleandoc(doc):
            return f"{len(params)} arguments and no Parameters section"
    return None


def test_public_api_is_documented():
    problems = {q: why for q, obj in _public_definitions() if (why := _problem(obj))}
    assert not problems, "\n".join(f"{q}: {why}" for q, why in sorted(problems.items()))


def test_the_check_sees_what_is_missing():
    def bare(a):
        pass

    def three(a, b, c):
        """Only a summary."""

    def documented(self, a, b, c):
        """A summary.

        Parameters
        ----------
        a, b, c : float
            Values [m].
        """

    def two(self, a, b):
        """Two arguments need no section."""

    assert _problem(bare) == "no docstring"
    assert _problem(three) == "3 arguments and no Parameters section"
    assert _problem(documented) is None and _problem(two) is None
    # the walk reaches methods of public classes, and the check holds them to it
    names = {q for q, _ in _public_definitions()}
    assert {"vicopt.storage.v4", "vicopt.profile.Profile.gamma", "vicopt.sampled"} <= names
    assert not any(q.startswith("vicopt.cli") for q in names)
