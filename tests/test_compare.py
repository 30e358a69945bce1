"""The rows of ``vicopt compare`` (vicopt.reports.compare) against their definitions: the tank's
blocked fraction is the share of samples where it applied k_min instead of a higher desired
stiffness, its ISE is the integral of the normalised squared error of what it applied, and a tank
that can pay for everything applies the desired profile exactly."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_problem

from vicopt.baselines.tank import TankParams
from vicopt.reports.compare import closed_loop, table_row

STEP = {"name": "step", "rate_hz": 200, "duration_s": 5, "beta": 10,
        "axes": {"x": {"mass": 10, "stiffness": [[0, 2], [1.5, 22], [3.5, 2]], "damping_ratio": 0.1}}}


def _ise_by_hand(k, kbar, t):
    span = kbar.max() - kbar.min()
    f = ((kbar - k) / span) ** 2
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


@pytest.mark.parametrize("t0", [0.0, 0.05])
def test_small_tank_blocks_and_its_row_says_how_much(t0):
    problem = make_problem(STEP)
    desired = problem.desired_profile()
    applied, figures = closed_loop(problem, tank_params=TankParams(initial_energy=t0, threshold=0.01))
    k, kbar = applied.axes["x"].k, desired.axes["x"].k
    blocked = (k == 2.0) & (kbar > 2.0)  # k_min = 2 N/m, the lowest desired level
    assert np.all((k == kbar) | blocked)  # the tank applies the desired level or k_min, nothing else
    assert blocked.sum() > 0
    assert figures["tank_blocked_fraction"] == pytest.approx(blocked.sum() / len(k), abs=1e-12)
    row = table_row("energy tank", applied, desired, 0.0)
    assert row["ise_s"] == pytest.approx(_ise_by_hand(k, kbar, desired.t), rel=1e-12)
    # robot + tank is passive: H + T never rises, up to the integration error (its start value is
    # m e'(0)^2 / 2 = 5 J: the paper's reference 10 sin(0.1 t) from rest gives e'(0) = 1 m/s)
    assert figures["cl_tank_storage_drawdown_J"] <= 1e-7 * 5.0


def test_large_tank_applies_the_desired_profile():
    problem = make_problem(STEP)
    desired = problem.desired_profile()
    applied, figures = closed_loop(problem, tank_params=TankParams(initial_energy=1e3, threshold=0.01))
    assert applied.axes["x"].k.tolist() == desired.axes["x"].k.tolist()
    assert figures["tank_blocked_fraction"] == 0.0
    assert table_row("energy tank", applied, desired, 0.0)["ise_s"] == 0.0
