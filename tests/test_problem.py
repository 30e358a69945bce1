"""Problem files: validation, sampling of the desired profile on the controller grid."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import PROBLEMS
from vicopt.errors import InputError
from vicopt.problem import load_problem, problem_from_dict


def base():
    return {"name": "p", "rate_hz": 500, "duration_s": 10, "beta": 10,
            "axes": {"x": {"mass": 10, "stiffness": [[0, 2], [5.001, 22]], "damping_ratio": 0.1}}}


def test_paper_problem_grid_and_levels():
    p = load_problem(PROBLEMS / "paper_1d.yaml")
    t = p.times()
    assert len(t) == 30001 and t[-1] == pytest.approx(60.0)
    des = p.desired_axis("x")
    # 5.001 s falls between samples 2500 (5.000 s) and 2501 (5.002 s): the switch is at 2501
    assert des.k[2500] == 2 and des.k[2501] == 22
    assert des.k[20000] == 22 and des.k[20001] == 2  # 40.001 s
    np.testing.assert_allclose(des.d[0], 2 * 0.1 * np.sqrt(2 * 10))
    np.testing.assert_allclose(des.d[2501], 2 * 0.1 * np.sqrt(22 * 10))
    assert p.alpha() == pytest.approx(2 * 0.1 * np.sqrt(20) / 10)


def test_breakpoint_exactly_on_a_sample_switches_there():
    d = base()
    d["axes"]["x"]["stiffness"] = [[0, 1], [0.1, 5]]
    p = problem_from_dict(d)
    k = p.desired_axis("x").k
    assert k[49] == 1 and k[50] == 5  # 0.1 s * 500 Hz = sample 50


def test_explicit_damping_and_three_axes():
    p = load_problem(PROBLEMS / "three_axis.yaml")
    assert p.axis_names == ["x", "y", "z"]
    z = p.desired_axis("z")
    assert z.d[0] == 60 and z.d[p.times().searchsorted(4.0)] == 200


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.update(rate_hz=0), "rate_hz"),
    (lambda d: d.update(rate_hz=-5), "rate_hz"),
    (lambda d: d.update(duration_s=float("nan")), "duration_s"),
    (lambda d: d.update(beta=float("inf")), "beta"),
    (lambda d: d.update(extra_key=1), "extra_key"),
    (lambda d: d["axes"].update(q={"mass": 1, "stiffness": [[0, 1]], "damping_ratio": 1}), "axes"),
    (lambda d: d["axes"]["x"].update(mass=0), "axes.x.mass"),
    (lambda d: d["axes"]["x"].update(mass=-1), "axes.x.mass"),
    (lambda d: d["axes"]["x"].update(damping_ratio=-0.1), "axes.x.damping_ratio"),
    (lambda d: d["axes"]["x"].update(stiffness=[[0, -2]]), "axes.x.stiffness"),
    (lambda d: d["axes"]["x"].update(stiffness=[[0, 2], [3, 5], [2, 7]]), "axes.x.stiffness"),
    (lambda d: d["axes"]["x"].update(stiffness=[[1, 2]]), "axes.x.stiffness"),
    (lambda d: d["axes"]["x"].update(stiffness=[[0, 2], [11, 3]]), "axes.x.stiffness"),
    (lambda d: d["axes"]["x"].update(damping=[[0, 1]]), "axes.x"),
    (lambda d: d.update(beta=1000), "beta"),
])
def test_bad_problems_name_the_field(mutate, field):
    d = base()
    mutate(d)
    with pytest.raises(InputError) as exc:
        problem_from_dict(d)
    assert field in str(exc.value)
    assert "\n" not in str(exc.value)


def test_problem_model_does_not_import_the_simulation():
    # the problem model is the foundation: importing it must not pull in vicopt.sim (nor the
    # designer, the filters or the CLI)
    import subprocess
    import sys
    code = ("import sys, vicopt.problem; "
            "bad = sorted(m for m in sys.modules if m.startswith(('vicopt.sim.', 'vicopt.designer', "
            "'vicopt.filters', 'vicopt.cli')) or m == 'vicopt.sim'); print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
