"""``vicopt solve`` and ``vicopt compare``: outputs, certificates, exit codes, no partial output."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import yaml

from vicopt.cli import main
from vicopt.conditions import check
from vicopt.problem import load_problem
from vicopt.profile_io import read_profile_csv

STEP = {"name": "step", "rate_hz": 200, "duration_s": 5, "beta": 10,
        "axes": {"x": {"mass": 10, "stiffness": [[0, 2], [1.5, 22], [3.5, 2]], "damping_ratio": 0.1}}}


def _write(tmp_path: Path, data: dict, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_solve_writes_csv_and_json_that_pass_the_check(tmp_path, capsys):
    prob = _write(tmp_path, STEP)
    out = tmp_path / "o.csv"
    assert main(["solve", str(prob), "--storage", "v4", "-o", str(out), "--quiet"]) == 0
    rep = json.loads((tmp_path / "o.json").read_text())
    assert rep["storage"] == "v4" and rep["success"] and rep["certificate"]["holds"]
    assert rep["ise"] > 0 and rep["iterations"] > 0 and rep["solver"] == "ipm"
    assert set(rep["certificate"]["min_relative"]) == {"(29)", "(30)"}
    assert rep["axes"]["x"]["lead_s"][0] > 0  # non-causal: starts before the switch
    problem = load_problem(prob)
    assert check(read_profile_csv(out, problem), "v4").holds
    assert main(["check", str(prob), str(out), "--storage", "v4"]) == 0


def test_solve_v3_exports_b_used_by_the_checker(tmp_path):
    prob = _write(tmp_path, STEP)
    out = tmp_path / "v3.csv"
    assert main(["solve", str(prob), "--storage", "v3", "-o", str(out), "--quiet"]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert "b_x" in header
    prof = read_profile_csv(out, load_problem(prob))
    cert = check(prof, "v3")
    assert cert.holds and all(m.note == "b from profile" for m in cert.margins)
    # the held verdict of the design's own b (docs/sampled.md, "A V3 profile's own b"), as written
    # to the CSV: the design imposes the held conditions on its b, so it holds
    from vicopt.sampled import check_sampled
    rep = json.loads((tmp_path / "v3.json").read_text())
    held = check_sampled(prof, "v3")
    assert held.holds and rep["sampled"]["storage"] == "v3" and rep["sampled"]["holds"]
    assert main(["check", str(prob), str(out), "--storage", "v3", "--sampled"]) == 0
    assert rep["sampled"]["min_margin"] == held.min_margin
    assert rep["sampled"]["violations"] == sum(a.n_violations for a in held.axes)


def test_solve_v3_says_in_one_line_where_no_held_plan_exists(tmp_path, capsys):
    """omega dt = 0.71 at the stiffest level (2 (omega dt)^2 = 1 > 1/2): no held plan, the V3
    design does not impose the held conditions there and solve says so, on the axis, in the
    JSON too; where a plan exists, no such line."""
    slow = {"name": "slow", "rate_hz": 100, "duration_s": 3, "beta": 10,
            "axes": {"x": {"mass": 1.0, "stiffness": [[0, 1000], [1.0, 5000], [2.0, 1000]], "damping_ratio": 0.5},
                     "y": {"mass": 10.0, "stiffness": [[0, 2], [1.0, 22]], "damping_ratio": 0.5}}}
    prob = _write(tmp_path, slow)
    out = tmp_path / "s.csv"
    assert main(["solve", str(prob), "--storage", "v3", "-o", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    lines = [x for x in text.splitlines() if "no held plan" in x]
    assert len(lines) == 1 and lines[0].strip().startswith("x: no held plan: 2 (omega dt)^2 = 1 > 0.5"), text
    assert "does not impose the held conditions" in lines[0]
    rep = json.loads((tmp_path / "s.json").read_text())
    assert len(rep["sampled"]["notes"]) == 1 and rep["sampled"]["notes"][0].startswith("x: no held plan")
    from vicopt.sampled import check_sampled
    held = {a.axis: a for a in check_sampled(read_profile_csv(out, load_problem(prob)), "v3").axes}
    assert held["y"].holds  # where the plan exists the design holds the held check with its own b


def test_problem_file_options_and_cli_override(tmp_path):
    data = dict(STEP, design={"causal": True})
    prob = _write(tmp_path, data)
    assert main(["solve", str(prob), "-o", str(tmp_path / "c.csv"), "--quiet"]) == 0
    assert json.loads((tmp_path / "c.json").read_text())["options"]["causal"] is True
    assert main(["solve", str(prob), "-o", str(tmp_path / "n.csv"), "--no-causal", "--quiet"]) == 0
    assert json.loads((tmp_path / "n.json").read_text())["options"]["causal"] is False


def test_bad_input_exit_2_no_output(tmp_path, capsys):
    prob = _write(tmp_path, dict(STEP, design={"damping": "sometimes"}))
    out = tmp_path / "bad.csv"
    assert main(["solve", str(prob), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "design.damping" in err and len(err.strip().splitlines()) == 1
    good = _write(tmp_path, STEP, "good.yaml")
    assert main(["solve", str(good), "-o", str(out), "--d-min", "-1"]) == 2
    assert main(["solve", str(good), "-o", str(out), "--objective", "min-time"]) == 2  # two switches
    assert not out.exists() and not (tmp_path / "bad.json").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_rise_just_before_the_end_is_solved_with_a_free_end(tmp_path, capsys):
    # causal rise two samples before the end: the level cannot be reached; the end is free
    data = {"name": "late", "rate_hz": 100, "duration_s": 2, "beta": 10,
            "axes": {"x": {"mass": 10, "stiffness": [[0, 2], [1.97, 22]], "damping_ratio": 0.1}}}
    prob = _write(tmp_path, data)
    out = tmp_path / "late.csv"
    assert main(["solve", str(prob), "--causal", "-o", str(out), "--quiet"]) == 0
    rep = json.loads(out.with_suffix(".json").read_text())
    assert rep["success"] and rep["certificate"]["holds"]
    assert rep["status"] in ("converged", "acceptable", "fallback", "filter")
    assert "status " + rep["status"] in capsys.readouterr().out
    assert main(["check", str(prob), str(out), "--storage", "v4"]) == 0


JUMP = {"name": "jump", "rate_hz": 100, "duration_s": 3, "beta": 10,
        "axes": {"x": {"mass": 10, "stiffness": [[0, 22], [1.0, 2]], "damping_ratio": 0.5}}}


def test_infeasible_exit_1_no_output(tmp_path, capsys):
    # causal and never above the desired stiffness: the fall must be a jump, which (30) forbids
    # with coupled damping (d jumps with k: a d-double-dot impulse); the filter's output is no
    # fallback (it lags above the level). IPOPT solves the coupled problem as asked and fails.
    prob = _write(tmp_path, JUMP)
    out = tmp_path / "jump.csv"
    assert main(["solve", str(prob), "--causal", "--never-above-desired", "--solver", "ipopt",
                 "-o", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "status failed" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "jump.json").exists()


def test_infeasible_coupled_window_is_solved_with_free_damping(tmp_path, capsys):
    # the same request with the interior point: it finds no feasible point from the coupled
    # start, and the window is solved with free damping (d constant through the jump of k),
    # certified; the report says why the damping is free there
    prob = _write(tmp_path, JUMP)
    out = tmp_path / "jump.csv"
    assert main(["solve", str(prob), "--causal", "--never-above-desired", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "certificate v4: HOLDS" in text and "v3-held: HOLDS" in text
    rep = json.loads(out.with_suffix(".json").read_text())
    assert "coupled start" in json.dumps(rep), "the report says why the damping is free"
    prof = read_profile_csv(out, load_problem(prob))
    assert check(prof, "v4").holds
    assert np.max(prof.axes["x"].k - np.interp(prof.t, [0, 1 - 1e-9, 1, 3], [22, 22, 2, 2])) <= 1e-9


def test_compare_table_and_plots(tmp_path, capsys):
    prob = _write(tmp_path, STEP)
    out = tmp_path / "cmp"
    assert main(["compare", str(prob), "-o", str(out), "--no-v3"]) == 0
    for name in ("compare.md", "compare.csv", "stiffness.png", "margins.png", "offline_v4.csv"):
        assert (out / name).stat().st_size > 0
    rows = {r["method"]: r for r in csv.DictReader((out / "compare.csv").open())}
    assert set(rows) == {"desired (raw)", "filter (19) V2", "filter (36) V4", "smooth V4 filter", "offline V4",
                         "energy tank"}
    off, f36 = rows["offline V4"], rows["filter (36) V4"]
    # the tank row's figures are checked against their definitions in tests/test_compare.py
    assert rows["energy tank"]["tank_blocked_fraction"] != ""
    # certified profiles keep V4 from rising in the 1-D closed loop (up to ZOH error), raw does not
    assert float(rows["desired (raw)"]["cl_v4_drawdown_J"]) > 100 * float(rows["smooth V4 filter"]["cl_v4_drawdown_J"])
    assert float(off["ise_s"]) < float(f36["ise_s"])
    assert off["holds_v4"] == "True" and rows["desired (raw)"]["holds_v4"] == "False"
    assert "offline V4" in capsys.readouterr().out


def test_status_is_reported_and_failed_design_is_refused(tmp_path, monkeypatch, capsys):
    """The JSON and the summary line carry the status and KKT error; a design whose status is
    'failed' exits 1 and writes nothing; a 'filter' result is written and labelled by compare."""
    import dataclasses

    import vicopt.designer as designer
    from vicopt.designer import SolveStatus

    real = designer.design
    forced = {}

    def patched(problem, opts, **kw):
        res = real(problem, opts, **kw)
        assert res.success and res.certificate.holds
        st = forced["status"]
        return dataclasses.replace(res, success=st is not SolveStatus.FAILED, status=st, detail="forced")

    monkeypatch.setattr(designer, "design", patched)
    prob = _write(tmp_path, STEP)
    out = tmp_path / "o" / "v4.csv"
    forced["status"] = SolveStatus.FAILED
    assert main(["solve", str(prob), "--quiet", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "status failed" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not out.with_suffix(".json").exists()
    for st in (SolveStatus.ACCEPTABLE, SolveStatus.FALLBACK, SolveStatus.FILTER):
        forced["status"] = st
        assert main(["solve", str(prob), "--quiet", "-o", str(out)]) == 0
        line = capsys.readouterr().out.splitlines()[0]
        assert f"status {st.value} ({st.describe})" in line and "KKT error" in line
        assert "status converged" not in line
        rep = json.loads(out.with_suffix(".json").read_text())
        assert rep["status"] == st.value and "kkt_error" in rep and rep["status_detail"] == "forced"
    assert main(["compare", str(prob), "-o", str(tmp_path / "cmp"), "--no-v3"]) == 0
    rows = {r["method"] for r in csv.DictReader((tmp_path / "cmp" / "compare.csv").open())}
    assert "offline V4 (filter output)" in rows
