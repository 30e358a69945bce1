"""Explicit damping: every window of an axis free where one window has no coupling
(``coupling.explicit_free_reason``).

With explicit damping a window gets d affine in k between its levels (the paper's (15)-(16)) where
its desired (k, d) pairs are collinear, free damping where they are not (a damping change at a
constant stiffness). On the random suite's explicit-damping problems the free windows grew and
merged with the coupled ones, and the merged free window tracked far better: r53-096 (seed 53)
ISE 0.0390 s with its coupled windows apart, 0.0171 s with every window free.
"""

from __future__ import annotations

import numpy as np
import pytest

from vicopt.conditions import check
from vicopt.designer import axis as designer_axis
from vicopt.designer import coupling
from vicopt.designer import design, resolve
from vicopt.designer.windows import Window
from vicopt.filters import filter_problem
from vicopt.metrics import ise
from vicopt.problem import DesignOptions, problem_from_dict
from suite_util import by_id


def test_explicit_free_reason():
    N = 1000
    kbar = np.full(N + 1, 10.0)
    kbar[600:] = 30.0
    dbar = np.full(N + 1, 2.0)
    dbar[200:] = 4.0  # a damping-only switch at sample 200
    dbar[600:] = 8.0  # (10, 4) -> (30, 8): collinear on its own window
    coupled, damping_only = Window(550, 700, (600,)), Window(150, 300, (200,))
    opts = DesignOptions()
    assert coupling.explicit_free_reason(None, opts, kbar, dbar, [coupled]) is None
    why = coupling.explicit_free_reason(None, opts, kbar, dbar, [damping_only, coupled])
    assert why is not None and "no coupling" in why
    # a damping ratio, or free damping everywhere already: no reason
    assert coupling.explicit_free_reason(0.3, opts, kbar, dbar, [damping_only, coupled]) is None
    free = DesignOptions(damping="free")
    assert coupling.explicit_free_reason(None, free, kbar, dbar, [damping_only, coupled]) is None


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    return problem_from_dict(by_id(tmp_path_factory.mktemp("suite_csv"), 200, ("r53-096",), seed=53)["r53-096"])


def test_r53_096_every_window_free(problem, monkeypatch):
    new = design(problem, resolve(problem, {"storage": "v4"}))
    monkeypatch.setattr(designer_axis, "explicit_free_reason", lambda *a: None)
    old = design(problem, resolve(problem, {"storage": "v4"}))
    monkeypatch.undo()
    floor = ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    for res in (new, old):
        assert res.success
        assert check(res.profile, "v4").holds
        assert res.ise <= floor
    assert new.ise < 0.6 * old.ise, (new.ise, old.ise)
    freed = [a for a in new.axes.values() if "explicit damping, and a window of this axis has no coupling" in a.damping]
    assert freed and all("coupled" not in a.damping for a in freed)
    assert any("coupled" in a.damping for a in old.axes.values())
