"""CSV and JSON exports: exact round trips, schema, provenance and the checker's margins."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from conftest import PROBLEMS
from vicopt import __version__
from vicopt.conditions import check
from vicopt.errors import SolveError
from vicopt.export import export
from vicopt.export.tables import export_dict, json_schema
from vicopt.filters import filter_problem
from vicopt.problem import load_problem
from vicopt.profile_io import read_profile_csv, write_profile_csv


@pytest.fixture(scope="module")
def three_axis(tmp_path_factory):
    path = PROBLEMS / "three_axis.yaml"
    problem = load_problem(path)
    d = tmp_path_factory.mktemp("tables")
    csv = d / "profile.csv"
    write_profile_csv(filter_problem(problem, "v4-smooth"), csv)
    return path, problem, csv, read_profile_csv(csv, problem)


def _strict_json(text):
    def no_constants(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=no_constants)


def test_csv_export_reads_back_exactly(tmp_path, three_axis):
    path, problem, csv, profile = three_axis
    out = tmp_path / "out.csv"
    export("csv", out, profile, problem, path)
    back = read_profile_csv(out, problem)
    for axis in problem.axes:
        assert np.array_equal(back.axes[axis].k, profile.axes[axis].k)
        assert np.array_equal(back.axes[axis].d, profile.axes[axis].d)


def test_json_export_schema_arrays_and_provenance(tmp_path, three_axis):
    import jsonschema

    path, problem, csv, profile = three_axis
    out = tmp_path / "out.json"
    export("json", out, profile, problem, path, profile_path=csv, storage="v4")
    data = _strict_json(out.read_text())
    jsonschema.validate(data, json_schema())
    assert data["vicopt_version"] == __version__ and data["storage"] == "v4"
    assert data["problem"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert data["profile_file"]["sha256"] == hashlib.sha256(csv.read_bytes()).hexdigest()
    assert data["problem"]["name"] == "three-axis" and data["problem"]["rate_hz"] == 500.0
    assert data["problem"]["n_samples"] == profile.n_samples == len(data["t"])
    assert np.array_equal(np.array(data["t"]), profile.t)
    assert data["axis_order"] == ["x", "y", "z"]
    for axis in problem.axes:
        ax = data["axes"][axis]
        assert ax["mass"] == problem.axes[axis].mass
        assert np.array_equal(np.array(ax["k"]), profile.axes[axis].k)
        assert np.array_equal(np.array(ax["d"]), profile.axes[axis].d)
        assert np.array_equal(np.array(ax["gamma"]), profile.axes[axis].extra["gamma"])
    cert = check(profile, "v4")
    assert data["certificate"]["holds"] is True and cert.holds
    assert data["certificate"]["margins"] == json.loads(json.dumps(cert.rows()))
    assert set(data["certificate"]["min_relative"]) == {"(29)", "(30)"}


def test_json_records_v2_alpha(tmp_path, three_axis):
    path, problem, csv, profile = three_axis
    data = export_dict(profile, problem, check(profile, "v2"), path)
    assert data["certificate"]["alpha"] == pytest.approx(min(float(np.min(a.d)) for a in profile.axes.values()) / 8.0)
    assert data["profile_file"] is None


def test_failing_certificate_refuses_unless_allowed(tmp_path, paper_problem):
    path = PROBLEMS / "paper_1d.yaml"
    profile = filter_problem(paper_problem, "v4")  # (36) fails (30) on the decrease at 40 s
    out = tmp_path / "out.json"
    with pytest.raises(SolveError, match=r"\(30\).*t = 40"):
        export("json", out, profile, paper_problem, path)
    assert list(tmp_path.iterdir()) == []
    export("json", out, profile, paper_problem, path, allow_failing=True)
    data = _strict_json(out.read_text())
    assert data["certificate"]["holds"] is False
    bad = [r for r in data["certificate"]["margins"] if not r["holds"]]
    assert [r["condition"] for r in bad] == ["(30)"] and bad[0]["violations"] > 0
