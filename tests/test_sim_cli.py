"""``vicopt simulate``: outputs, and bad input (exit 2, one line, no partial output)."""

import json
from pathlib import Path

import pytest


from vicopt.cli import main

ROOT = Path(__file__).resolve().parents[1]
NEEDLE = str(ROOT / "problems" / "needle_insertion.yaml")
INJECTION = str(ROOT / "problems" / "energy_injection.yaml")
REQUIRED = ("control_rate_hz", "real_time_factor", "storage", "storage_balance_min", "storage_max",
            "max_tracking_error_m", "max_force_n", "torque_saturation_count")
PLOTS = ("depth.png", "force.png", "stiffness.png", "storage_balance.png")


def test_default_run_writes_report_and_plots(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", NEEDLE, "-o", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())
    for key in REQUIRED:
        assert key in rep
    assert rep["method"] == "v4-smooth" and rep["trigger"] == "depth" and rep["storage"] == "v4"
    assert rep["control_rate_hz"] == 500
    assert rep["storage_balance_min"] >= -1e-4 * rep["storage_max"]
    for name in PLOTS:
        assert (out / name).stat().st_size > 1000
    assert "v4-smooth" in capsys.readouterr().out


def test_method_all_compares_in_one_table(tmp_path):
    out = tmp_path / "all"
    assert main(["simulate", INJECTION, "--method", "all", "-o", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())
    methods = rep["methods"]
    assert {"raw", "v2", "v4", "v4-smooth"} <= set(methods)
    assert rep["default_method"] == "v4-smooth"
    for key in REQUIRED:
        assert rep[key] == methods["v4-smooth"][key]
    assert methods["raw"]["storage_balance_min"] < 0 <= methods["v4-smooth"]["storage_balance_min"] + 1e-12
    assert len(rep["table"]) == len(methods) + 1


def test_profile_csv_is_simulated(tmp_path):
    csv = tmp_path / "p.csv"
    assert main(["filter", INJECTION, "--method", "v4-smooth", "-o", str(csv)]) == 0
    out = tmp_path / "csv"
    assert main(["simulate", INJECTION, "--profile", str(csv), "-o", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["method"] == "csv" and rep["trigger"] == "time"


def _bad(tmp_path, capsys, argv, field):
    out = tmp_path / "bad"
    with pytest.raises(SystemExit) as exc:
        code = main(argv + ["-o", str(out)])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err and "Traceback" not in err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".bad")]


def test_missing_problem_file(tmp_path, capsys):
    _bad(tmp_path, capsys, ["simulate", str(tmp_path / "nope.yaml")], "problem file")


def test_unknown_key_in_simulation_section(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text(Path(INJECTION).read_text().replace("  substeps: 2", "  substeps: 2\n  integrator: rk4"))
    _bad(tmp_path, capsys, ["simulate", str(p)], "simulation.integrator")


def test_bad_environment_value(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text(Path(NEEDLE).read_text().replace("puncture_force_n: 3.0", "puncture_force_n: -3.0"))
    _bad(tmp_path, capsys, ["simulate", str(p)], "puncture_force_n")


def test_depth_trigger_needs_a_needle(tmp_path, capsys):
    _bad(tmp_path, capsys, ["simulate", INJECTION, "--trigger", "depth"], "--trigger")


def test_bad_substeps(tmp_path, capsys):
    _bad(tmp_path, capsys, ["simulate", INJECTION, "--substeps", "0"], "--substeps")


def test_problem_without_translation_axes(tmp_path, capsys):
    _bad(tmp_path, capsys, ["simulate", str(ROOT / "problems" / "paper_1d.yaml")], "axes")


def test_profile_on_the_wrong_grid(tmp_path, capsys):
    csv = tmp_path / "p.csv"
    csv.write_text("t,k_x,d_x,k_y,d_y,k_z,d_z\n0,1,1,1,1,1,1\n0.002,1,1,1,1,1,1\n")
    _bad(tmp_path, capsys, ["simulate", INJECTION, "--profile", str(csv)], "profile")


def test_unreachable_start(tmp_path, capsys):
    p = tmp_path / "p.yaml"
    p.write_text(Path(INJECTION).read_text().replace("surface_point_m: [0.55, 0.0, 0.25]",
                                                      "surface_point_m: [2.5, 0.0, 0.25]"))
    _bad(tmp_path, capsys, ["simulate", str(p)], "trajectory")


def test_profile_and_method_are_exclusive(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", INJECTION, "--profile", "x.csv", "--method", "raw", "-o", str(tmp_path / "o")])
    assert exc.value.code == 2
