"""The round trip that tests the audit's conventions: ``vicopt simulate`` writes its run as the
controller's VicControllerState log (``--bag``), ``vicopt audit`` of that log reproduces
simulate's own ``storage_balance_min`` (same storage formulas, sign of the wrench, e = desired -
actual, rendered impedance) to 1e-6 relative, for the raw, filtered, offline and tank runs.

problems/needle_short.yaml is the shortest needle problem with every method (12 s, 6,001
samples); the full needle problem is in benchmarks/audit.py."""

from __future__ import annotations

import json

import pytest

from conftest import PROBLEMS
from vicopt.audit import run_audit
from vicopt.cli import main
from vicopt.export.vicstate import write_sim_bag
from vicopt.problem import load_problem
from vicopt.sim.session import simulate_problem


@pytest.fixture(scope="module")
def needle():
    problem = load_problem(PROBLEMS / "needle_short.yaml")
    return simulate_problem(problem, method="all")


@pytest.mark.parametrize("method", ["raw", "v2", "v4", "v4-smooth", "offline", "tank"])
def test_audit_of_simulated_bag_reproduces_simulate_balance(tmp_path, needle, method):
    if method not in needle.runs:
        pytest.skip(needle.skipped.get(method, "not run"))
    res = needle.runs[method]
    row = next(r for r in needle.rows if r["method"] == method)
    bag = tmp_path / "bag"
    assert write_sim_bag(bag, res, needle.scenario) == len(res.t)
    rep = run_audit(bag).report
    assert rep["log"]["topic"] == "/cartesian_vic_controller/status"
    assert rep["log"]["impedance_source"]["stiffness: rendered"] == len(res.t)
    assert rep["findings"] == [] and rep["quality"]["gaps"] == 0
    assert rep["log"]["nominal_period_s"] == pytest.approx(0.002, rel=1e-12)
    tot = rep["balance"]["v4"]["total"]
    # a log has only the samples: the audit's supply is the trapezoidal rule on them, which simulate
    # reports as storage_balance_samples_* next to its sub-step balance (docs/audit.md)
    ref = row["storage_balance_samples_min"]
    assert abs(tot["storage_balance_min"] - ref) <= 1e-6 * abs(ref), (tot["storage_balance_min"], ref)
    assert tot["storage_balance_min_t_s"] == pytest.approx(row["storage_balance_samples_min_t_s"], abs=1e-9)
    assert tot["storage_max"] == pytest.approx(row["storage_max"], rel=1e-9)
    assert tot["storage_balance_final"] == pytest.approx(row["storage_balance_samples_final"], rel=1e-6, abs=1e-12)
    # the two supplies differ by the samples' quadrature error only (largest at the skin puncture)
    assert abs(row["storage_balance_final"] - row["storage_balance_samples_final"]) <= 1e-2 * row["storage_max"]
    # the checker on the applied k, d of the log agrees with simulate's profile certificate
    assert rep["checker"]["by_storage"]["v4"]["holds"] == row["profile_certificate_holds"]


def test_simulate_bag_cli_then_audit_cli(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", str(PROBLEMS / "needle_short.yaml"), "--method", "raw", "--bag", "--bag-storage", "mcap",
                 "-o", str(out)]) == 0
    assert sorted(p.name for p in (out / "bags").iterdir()) == ["raw"]
    sim = json.loads((out / "report.json").read_text())
    code = main(["audit", str(out / "bags" / "raw"), "-o", str(tmp_path / "aud")])
    rep = json.loads((tmp_path / "aud" / "report.json").read_text())
    assert rep["log"]["storage_plugin"] == "mcap"
    got = rep["balance"]["v4"]["total"]["storage_balance_min"]
    assert abs(got - sim["storage_balance_samples_min"]) <= 1e-6 * abs(sim["storage_balance_samples_min"])
    # the raw profile injects energy at the skin puncture: not passive, exit status 1
    assert code == 1 and not rep["verdict"]["passive"]
    assert rep["balance"]["v4"]["total"]["intervals_count"] >= 1
