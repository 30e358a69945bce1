"""The energy-tank baseline: energy bookkeeping, passivity of robot + tank, blocking."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_problem

from vicopt.errors import InputError
from vicopt.sim.loop1d import paper_reference, simulate_1d
from vicopt.baselines.tank import TankParams, TankVIC, make_tank


def _problem(k_levels, d=0.05, m=1.0, duration=30.0):
    return make_problem({"name": "tank", "rate_hz": 500, "duration_s": duration, "beta": 10,
                         "axes": {"x": {"mass": m, "stiffness": k_levels, "damping": [[0, d]]}}})


class RawPump:
    """A raw state-dependent profile that pumps energy in (parametric excitation): stiff while
    the error returns towards zero, soft while it grows."""

    state_dependent = True

    def __init__(self, k_lo, k_hi):
        self.k_lo, self.k_hi = k_lo, k_hi

    def step(self, k_des, d_des, e, edot):
        return (self.k_hi if e * edot < 0 else self.k_lo), d_des


class TankedPump(RawPump):
    """The same desired profile, passed through a tank (exposes the tank's storage and energy)."""

    def __init__(self, k_lo, k_hi, tank):
        super().__init__(k_lo, k_hi)
        self.tank = tank
        self.storage, self.storage_name = tank.storage, tank.storage_name

    @property
    def energy(self):
        return self.tank.energy

    def step(self, k_des, d_des, e, edot):
        k, _ = super().step(k_des, d_des, e, edot)
        return self.tank.step(k, d_des, e, edot)


def test_tank_makes_an_energy_pump_passive():
    pb = _problem([[0, 1.0]])
    raw = simulate_1d(pb, stepper=RawPump(1.0, 4.0), p0=-1.0)
    # the raw profile injects energy: V1 grows by orders of magnitude, its balance goes negative
    assert raw.storages["v1"].value[-1] > 1e3 * raw.storages["v1"].value[0]
    assert raw.storages["v1"].min_balance < -1.0

    params = TankParams(initial_energy=0.5, threshold=1e-3, max_energy=5.0)
    tank = TankVIC(1.0, pb.dt, 1.0, params)
    r = simulate_1d(pb, stepper=TankedPump(1.0, 4.0, tank), p0=-1.0)
    s = r.storages["tank"]
    h0 = s.value[0]  # H(0) + T(0)
    assert h0 == pytest.approx(0.5 * 1.0 * 1.0**2 + 0.5)  # k_min e(0)^2 / 2 + T(0), e(0) = 1 m
    # robot + tank is passive: its storage never exceeds the initial one
    assert s.min_balance >= -1e-8 * h0
    assert s.max_drawdown <= 1e-8 * h0
    # and V1 stays bounded: H <= H(0) + T(0) gives e^2 <= 2 (H0 + T0) / k_min, so
    # V1 <= (k_max / k_min) (H0 + T0)
    assert np.max(r.storages["v1"].value) <= 4.0 * h0 * (1 + 1e-9)
    assert np.all(r.extra["tank_energy"] >= 0.0) and tank.min_energy >= 0.0
    assert tank.blocked_steps > 0 and tank.block_events > 0


def test_tank_energy_never_negative_on_paper_case(paper_problem):
    for t0 in (0.0, 1.0, 20.0):
        tank = make_tank(paper_problem, "x", TankParams(t0, 0.01, 100.0))
        r = simulate_1d(paper_problem, stepper=tank, reference=paper_reference())
        assert np.all(r.extra["tank_energy"] >= 0.0)
        assert tank.min_energy >= 0.0
        s = r.storages["tank"]
        assert s.max_drawdown <= 1e-7 * s.value[0]
        # the damping follows the desired one; the stiffness is the desired one or k_min
        np.testing.assert_array_equal(r.d, r.d_des)
        assert np.all((r.k == r.k_des) | (r.k == 2.0))


def test_empty_tank_blocks_and_full_tank_does_not():
    """No damping, so nothing refills the tank: an empty one blocks the whole step, a large one
    passes the desired profile unchanged and conserves H + T exactly."""
    pb = _problem([[0, 1.0], [1.0, 5.0]], d=0.0, duration=4.0)
    n_after = int(np.sum(pb.times() >= 1.0))

    empty = make_tank(pb, "x", TankParams(0.0, 1e-3))
    r = simulate_1d(pb, stepper=empty, p0=-0.5)
    assert np.all(r.k == 1.0)
    assert empty.blocked_steps == n_after
    assert empty.block_events == 1 and empty.longest_block == n_after
    c = empty.counters()
    assert c["tank_blocked_time_s"] == pytest.approx(n_after * pb.dt)
    assert c["tank_energy_final_J"] == 0.0

    full = make_tank(pb, "x", TankParams(100.0, 1e-3))
    r = simulate_1d(pb, stepper=full, p0=-0.5)
    np.testing.assert_array_equal(r.k, r.k_des)
    assert full.blocked_steps == 0
    s = r.storages["tank"]
    # d = 0, f_ext = 0: H + T is conserved; the spring exchange is booked exactly
    np.testing.assert_allclose(s.value, s.value[0], rtol=1e-9)
    assert 100.0 - np.min(r.extra["tank_energy"]) > 0.1  # the variable spring did draw on the tank


def test_max_energy_stops_storing():
    pb = _problem([[0, 1.0]], d=0.5, duration=5.0)
    tank = make_tank(pb, "x", TankParams(0.0, 1e-3, max_energy=0.01))
    simulate_1d(pb, stepper=tank, p0=-1.0)
    assert tank.saturated_steps > 0
    # at most one period of dissipation above the bound
    assert tank.energy <= 0.01 + 0.5 * 0.5 * 4.0 * pb.dt


def test_hard_cap_keeps_the_tank_at_or_below_its_maximum():
    """No damping, so H + T is conserved exactly (d/dt (H + T) = e' f_ext = 0). The stiffness
    step at t = 1 s lends the variable spring energy that it gives back into the tank while |e|
    grows past its value at the step. Without the cap that pushes T above T_max (T_max only stops
    the storing of dissipated energy); with it T stays <= T_max and H + T falls by exactly the
    discarded energy."""
    pb = _problem([[0, 1.0], [1.0, 5.0]], d=0.0, duration=4.0)
    runs = {}
    for cap in (False, True):
        tank = make_tank(pb, "x", TankParams(1.0, 1e-3, max_energy=1.0, hard_cap=cap))
        runs[cap] = (tank, simulate_1d(pb, stepper=tank, p0=-0.5))
    soft, hard = runs[False], runs[True]
    assert soft[1].extra["tank_energy"].max() > 1.05  # exceeds T_max = 1 J by the spring's return
    assert soft[0].clipped == 0.0
    np.testing.assert_allclose(soft[1].storages["tank"].value, soft[1].storages["tank"].value[0], rtol=1e-9)
    tank, r = hard
    assert r.extra["tank_energy"].max() <= 1.0
    assert tank.clipped > 0.05
    W = r.storages["tank"].value
    # H + T only loses what the cap discarded: W(end) = W(0) - clipped, and never rises
    assert W[-1] == pytest.approx(W[0] - tank.clipped, rel=1e-9)
    assert r.storages["tank"].max_drawdown <= 1e-9 * W[0] and np.all(np.diff(W) <= 1e-12)
    c = tank.counters()
    assert c["tank_energy_final_J"] == pytest.approx(1.0 + c["tank_stored_J"] - c["tank_spent_J"] - c["tank_clipped_J"],
                                                     abs=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    ({"initial_energy": -1.0, "threshold": 0.1}, "tank.initial_energy"),
    ({"initial_energy": 1.0, "threshold": 0.0}, "tank.threshold"),
    ({"initial_energy": 1.0, "threshold": 0.1, "max_energy": 0.05}, "tank.max_energy"),
    ({"initial_energy": float("nan"), "threshold": 0.1}, "tank.initial_energy"),
    ({"initial_energy": 1.0, "threshold": 0.1, "hard_cap": True}, "tank.max_energy"),
    ({"initial_energy": 2.0, "threshold": 0.1, "max_energy": 1.0, "hard_cap": True}, "tank.initial_energy"),
    ({"initial_energy": 1.0, "threshold": 0.1, "hard_cap": 1}, "tank.hard_cap"),
])
def test_params_validation(kwargs, field):
    with pytest.raises(InputError) as exc:
        TankParams(**kwargs)
    assert exc.value.field == field


def test_make_tank_bad_axis(paper_problem):
    with pytest.raises(InputError, match="axis"):
        make_tank(paper_problem, "y", TankParams(1.0, 0.1))
