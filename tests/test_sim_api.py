"""The simulation as a library call (vicopt.sim.simulate_problem), the payload model error, the
next-sample outputs of the compiled step, the compile cache under concurrent processes, and a
small simulated sweep against direct calls."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


from vicopt.errors import InputError
from vicopt.problem import load_problem, problem_from_dict
from vicopt.sim import simulate_problem
from vicopt.sim.report import summarize
from vicopt.sim.run import Simulator
from vicopt.sim.scenario import build_scenario

ROOT = Path(__file__).resolve().parents[1]
INJECTION = ROOT / "problems" / "energy_injection.yaml"
SHORT = ROOT / "problems" / "needle_short.yaml"
# figures that do not depend on the wall clock
DETERMINISTIC = ("storage_balance_min", "storage_max", "max_tracking_error_m", "max_force_n",
                 "torque_saturation_count", "max_depth_m", "profile_certificate_holds")


def _free(duration=4.0, payload=0.0, k=1000.0):
    return problem_from_dict({
        "name": "free", "rate_hz": 500, "duration_s": duration, "beta": 10,
        "axes": {a: {"mass": 5, "stiffness": [[0, k]], "damping_ratio": 1.0} for a in "xyz"},
        "robot": {"payload_kg": payload}})


def test_simulate_problem_matches_the_runs_it_summarises():
    pb = load_problem(INJECTION)
    out = simulate_problem(pb, method="all")
    assert list(out.runs)[:5] == ["raw", "v2", "v4", "v4-smooth", "tank"]
    assert set(out.report["methods"]) == set(out.runs)
    assert out.report["default_method"] == "v4-smooth"
    assert len(out.report["table"]) == len(out.rows) + 1
    # one method alone, on a reused simulator, gives the same figures as inside "all"
    alone = simulate_problem(pb, method="raw", simulator=out.simulator)
    for key in DETERMINISTIC:
        assert alone.report[key] == out.report["methods"]["raw"][key]
    again = summarize(out.runs["v4-smooth"], out.scenario, "v4")
    for key in DETERMINISTIC:
        assert again[key] == out.report[key]
    assert out.report["storage_balance_min"] >= 0.0 > out.report["methods"]["raw"]["storage_balance_min"]


@pytest.mark.parametrize("kwargs, field", [({"method": "dance"}, "--method"), ({"trigger": "depth"}, "--trigger"),
                                           ({"storage": "v3"}, "--storage"), ({"substeps": 0}, "--substeps")])
def test_bad_options_name_the_field(kwargs, field):
    with pytest.raises(InputError) as exc:
        simulate_problem(load_problem(INJECTION), **kwargs)
    assert exc.value.field == field


def test_next_sample_outputs_equal_the_next_samples():
    """p_next, v_next of period n (from x_{n+1}) are what period n+1 reports at t_{n+1}."""
    sc = build_scenario(_free(duration=0.5, payload=0.3))
    r = Simulator(sc).run_profile(sc.problem.desired_profile(), "raw")
    assert np.abs(r.out("v")).max() > 1e-3  # it moves (the payload sags)
    np.testing.assert_allclose(r.out("p_next")[:-1], r.out("p")[1:], rtol=0, atol=1e-14)
    np.testing.assert_allclose(r.out("v_next")[:-1], r.out("v")[1:], rtol=0, atol=1e-14)


def test_unmodelled_payload_sags_as_the_task_space_statics_predict():
    """A point mass m_p at the tool, unknown to the controller, is an unmeasured force m_p g on
    the impedance. At rest the computed-torque law gives Lambda a* = W (W = (0, 0, m_p g, 0, 0, 0)
    the wrench that holds the payload, Lambda the model's task-space inertia), a* = M^-1 K e, so
    e = K^-1 M Lambda^-1 W: Lambda from Pinocchio at the final pose (independent of the
    generated code). With m_p = 0 the tool stays on the reference."""
    import pinocchio as pin

    mp, k = 0.5, 1000.0
    sc0 = build_scenario(_free(payload=0.0, k=k))
    r0 = Simulator(sc0).run_profile(sc0.problem.desired_profile(), "raw")
    assert np.abs(r0.p_ref - r0.out("p")).max() < 1e-9
    sc = build_scenario(_free(payload=mp, k=k))
    r = Simulator(sc).run_profile(sc.problem.desired_profile(), "raw")
    assert np.abs(r.X[-1, 7:14]).max() < 1e-5  # settled
    q = r.X[-1, 0:7]
    model, data = sc.robot.model, sc.robot.data
    J = pin.computeFrameJacobian(model, data, q, sc.robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    H = pin.crba(model, data, q)
    H = np.triu(H) + np.triu(H, 1).T
    lam_inv = J @ np.linalg.solve(H, J.T)
    W = np.array([0, 0, mp * 9.81, 0, 0, 0])
    ko, mo = sc.sim.rotation_stiffness_n_m_per_rad, sc.sim.rotation_inertia_kg_m2
    Minv_K = np.diag([k / 5.0] * 3 + [ko / mo] * 3)
    e_pred = np.linalg.solve(Minv_K, lam_inv @ W)
    e = r.p_ref[-1] - r.out("p")[-1]
    assert e[2] > 2e-3  # about 5 kg / Lambda_zz * m_p g / k: a sag of millimetres
    np.testing.assert_allclose(e, e_pred[:3], rtol=0, atol=1e-3 * abs(e_pred[2]))


def test_payload_is_a_runtime_parameter_one_library():
    a = Simulator(build_scenario(_free(duration=0.1, payload=0.0))).compiled(2)
    b = Simulator(build_scenario(_free(duration=0.1, payload=0.7))).compiled(2)
    assert a.backend == b.backend == "c" and a.library == b.library


_BUILD = """
import sys
from vicopt.problem import problem_from_dict
from vicopt.sim.scenario import build_scenario
from vicopt.sim.run import Simulator
pb = problem_from_dict({"name": "c", "rate_hz": 500, "duration_s": 0.2, "beta": 10,
    "axes": {a: {"mass": 5, "stiffness": [[0, 1000]], "damping_ratio": 1.0} for a in "xyz"},
    "robot": {"payload_kg": 0.2}})
sc = build_scenario(pb)
sim = Simulator(sc)
r = sim.run_profile(pb.desired_profile(), "raw", substeps=3)
print(sim.compiled(3).backend, repr(float(r.X[-1, 2])))
"""


def test_compile_cache_is_safe_under_concurrent_processes(tmp_path):
    """Two processes compiling the same step into an empty cache at once: both load a working
    library, one library and its build record remain, no temporary file is left behind, and a
    third process reuses it."""
    env = {**os.environ, "VICOPT_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-c", _BUILD], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-500:] for o in outs]
    lines = {o[0].strip() for o in outs}
    assert len(lines) == 1 and next(iter(lines)).startswith("c ")
    files = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert len(files) == 2 and files[1].startswith("vic_sim_") and files[1].endswith(".so"), files
    assert files[0] == files[1][:-3] + ".sha256", files  # the build record it is verified against
    third = subprocess.run([sys.executable, "-c", _BUILD], env=env, capture_output=True, text=True, timeout=300)
    assert third.stdout.strip() in lines
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == files


SWEEP = """name: sim-small
base: {base}
task: simulate
methods: [raw, v4-smooth]
mode: random
samples: 4
seed: 1
parameters:
  environment.layers.0.puncture_force_n: {{low: 1.5, high: 4.5}}
  robot.payload_kg: [0.0, 0.25]
  beta: [20, 80]
"""


def test_small_simulated_sweep_matches_direct_calls(tmp_path):
    import yaml

    from vicopt.sweep import load_sweep, run_sweep
    from vicopt.sweep.cases import expand

    s = tmp_path / "sweep.yaml"
    s.write_text(SWEEP.format(base=str(SHORT)))
    spec = load_sweep(s)
    res = run_sweep(spec, tmp_path / "out", workers=2, progress=False)
    assert res.n_cases == 4 and res.n_run == 4
    with open(res.table) as f:
        table = list(csv.DictReader(f))
    assert len(table) == 8 and all(r["error"] == "" for r in table)
    for key in ("storage_balance_min", "storage_max", "max_tracking_error_m", "max_force_n",
                "torque_saturation_count", "real_time_factor", "profile_certificate_holds", "storage_balance_ok"):
        assert key in table[0]
    case = expand(spec, yaml.safe_load(SHORT.read_text()))[2]
    direct = simulate_problem(problem_from_dict(case.problem), method="v4-smooth").report
    row = next(r for r in table if r["index"] == "2" and r["method"] == "v4-smooth")
    for key in ("storage_balance_min", "storage_max", "max_tracking_error_m", "max_force_n"):
        assert float(row[key]) == pytest.approx(direct[key], rel=1e-12, abs=1e-15)
    assert row["profile_certificate_holds"] == str(direct["profile_certificate_holds"]) == "True"
    # without model error the certified filter keeps the balance, the raw profile breaks it; the
    # unmodelled payload's weight is an unmeasured force that breaks it for both
    for payload, ok_smooth in (("0.0", "True"), ("0.25", "False")):
        idx = {r["index"] for r in table if r["robot.payload_kg"] == payload}
        assert idx, payload
        for i in idx:
            by = {r["method"]: r for r in table if r["index"] == i}
            assert by["v4-smooth"]["storage_balance_ok"] == ok_smooth
            assert by["raw"]["storage_balance_ok"] == "False"


def test_shipped_needle_sweep_expands_to_200_valid_cases():
    import yaml

    from vicopt.sweep import load_sweep
    from vicopt.sweep.cases import expand

    spec = load_sweep(ROOT / "sweeps" / "needle_200.yaml")
    assert spec.task == "simulate" and spec.base_path == SHORT.resolve()
    cases = expand(spec, yaml.safe_load(SHORT.read_text()))  # validates every case's problem
    assert len(cases) == 200 and len({c.case_id for c in cases}) == 200
    assert {c.values["robot.payload_kg"] for c in cases} == {0.0, 0.02, 0.05, 0.1, 0.2}
