"""Frozen-time LTI models: natural frequency, damping ratio, passivity per port."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vicopt.analysis import lti



def test_paper_levels(paper_problem):
    models = lti.level_models(paper_problem)
    assert [(m.k, m.t_start) for m in models] == [(2.0, 0.0), (22.0, pytest.approx(5.002))]
    for m in models:
        assert m.omega_n == pytest.approx(math.sqrt(m.k / 10.0))
        assert m.zeta == pytest.approx(0.1)
        assert m.d == pytest.approx(2 * 0.1 * math.sqrt(m.k * 10.0))
        assert all(m.passive.values())
        # the frozen model's poles are those of m s^2 + d s + k
        poles = np.sort_complex(control.poles(m.system()))
        wd = m.omega_n * math.sqrt(1 - m.zeta**2)
        np.testing.assert_allclose(poles, np.sort_complex([-m.zeta * m.omega_n - 1j * wd,
                                                           -m.zeta * m.omega_n + 1j * wd]), rtol=1e-9)
    # the first level's row, its numbers from the closed forms: k = 2 N/m, m = 10 kg, zeta = 0.1
    text = lti.levels_report(paper_problem)
    row = next(line for line in text.splitlines() if line.startswith("| x | 0 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    k, m, zeta = 2.0, 10.0, 0.1
    got = [float(c) for c in cells[2:6]]  # k :g, d and omega_n to 4 digits, zeta to 3
    assert got == [k, pytest.approx(2 * zeta * math.sqrt(k * m), rel=5e-4),
                   pytest.approx(math.sqrt(k / m), rel=5e-4), pytest.approx(zeta, rel=5e-3)]
    assert cells[6:] == ["yes", "yes", "yes"]  # d >= b at every port: frozen-time passive


@given(m=st.floats(0.1, 50), k=st.floats(0.0, 5000), d=st.floats(0.0, 500), frac=st.floats(0.0, 3.0))
def test_positive_real_matches_closed_form(m, k, d, frac):
    """Re Y_b(jw) = (b k / m + (d - b) w^2) / |D(jw)|^2: passive iff d >= b (b, k >= 0)."""
    b = frac * d
    if abs(d - b) <= 1e-6 * max(d, 1.0):
        return  # on the boundary, rounding decides
    got = lti.is_positive_real([1.0, b / m], [m, d, k])
    assert got == (d >= b)


def test_positive_real_known_cases():
    assert lti.is_positive_real([1.0], [1.0, 0.0])            # integrator 1/s
    assert not lti.is_positive_real([-1.0], [1.0, 0.0])       # negative residue
    assert not lti.is_positive_real([1.0], [1.0, 0.0, 0.0])   # double pole at 0
    assert not lti.is_positive_real([1.0, 0.0], [1.0, -0.1, 2.0])  # unstable
    assert lti.is_positive_real([1.0, 0.0], [1.0, 0.0, 2.0])  # lossless s/(s^2 + 2)
    assert not lti.is_positive_real([1.0], [1.0, 1.0, 1.0])   # relative degree 2
    assert lti.is_positive_real([1.0, 2.0], [1.0, 1.0])       # (s + 2)/(s + 1)


@pytest.mark.parametrize("m, d, k, b", [(10, 0.894, 2, 0), (10, 0.894, 2, 0.894), (10, 2.97, 22, 2.97),
                                        (10, 2.97, 22, 4.4), (5, 100, 3000, 50), (5, 100, 3000, 150),
                                        (1, 0.0, 4, 0.0)])
def test_ispassive_agrees_with_positive_real(m, d, k, b):
    import cvxopt  # noqa: F401  (a test dependency, control.ispassive needs it: missing fails, not skips)

    sys = lti.admittance(m, d, k, b)
    assert control.ispassive(sys) == lti.is_positive_real([1.0, b / m], [m, d, k])
    assert lti.passivity(sys) == (d >= b, "control.ispassive")


def test_fallback_without_cvxopt(monkeypatch):
    def missing(_sys):
        raise ModuleNotFoundError("cvxopt required for passivity module")

    monkeypatch.setattr(lti.control, "ispassive", missing)
    assert lti.passivity(lti.admittance(10, 0.9, 2, 0.0)) == (True, "positive-real test")
    assert lti.passivity(lti.admittance(10, 0.9, 2, 1.5)) == (False, "positive-real test")


def test_three_axis_levels():
    from conftest import PROBLEMS

    from vicopt.problem import load_problem

    pb = load_problem(PROBLEMS / "three_axis.yaml")
    models = lti.level_models(pb)
    assert len(models) == 9
    z = [m for m in models if m.axis == "z"]
    assert [m.d for m in z] == [60.0, 200.0, 90.0]
    assert z[0].zeta == pytest.approx(60 / (2 * math.sqrt(500 * 8)))
