"""One vocabulary for every command (vicopt/cli/_vocabulary.py): the problem first, --method for
what makes a profile, -o following one rule (a FILE where the command writes one file, with the
format's suffix; a DIR where it writes several) stated by `vicopt --help` and refused clearly in
the other kind, and the old spellings accepted with one deprecation note."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import run_cli
from vicopt.cli import build_parser, main
from vicopt.profile_io import read_profile_csv
from vicopt.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "problems" / "paper_1d.yaml")


def test_every_command_that_reads_a_problem_takes_it_first():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        positionals = [a.dest for a in p._actions if not a.option_strings]
        if "problem" in positionals:
            assert positionals[0] == "problem", name
        assert all(a.dest != "problem" for a in p._actions if a.option_strings and a.help != "==SUPPRESS=="), name


def test_storage_only_names_storage_functions():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        for a in p._actions:
            if "--storage" in a.option_strings and a.help != "==SUPPRESS==":
                assert set(a.choices) <= {"v1", "v2", "v3", "v4", "v3-held", "all"}, name  # v3-held: docs/sampled.md


def test_old_spellings_work_with_one_note(tmp_path, capsys):
    new, old = tmp_path / "new.csv", tmp_path / "old.csv"
    assert run_cli(capsys, ["filter", PAPER, "--method", "v4", "-o", new])[0] == 0
    rc, _, err = run_cli(capsys, ["filter", PAPER, "--storage", "v4", "-o", old])
    assert rc == 0 and err.count("deprecated") == 1 and "--method" in err
    problem = load_problem(PAPER)
    assert read_profile_csv(new, problem).axes["x"].k.tolist() == read_profile_csv(old, problem).axes["x"].k.tolist()
    rc, out_new, _ = run_cli(capsys, ["check", PAPER, new, "--storage", "v2"])
    rc_old, out_old, err = run_cli(capsys, ["check", old, "--problem", PAPER, "--storage", "v2"])
    assert (rc, out_new) == (rc_old, out_old) and "deprecated" in err and "PROBLEM PROFILE" in err
    rc, _, err = run_cli(capsys, ["demo", PAPER, "--outdir", tmp_path / "demo"])
    assert rc == 0 and "--outdir is deprecated" in err and (tmp_path / "demo" / "report.md").is_file()


@pytest.mark.parametrize("argv, says", [
    (["filter", PAPER, "--method", "v4", "-o", "{tmp}"], "is a directory"),
    (["filter", PAPER, "--method", "v4", "-o", "{tmp}/out"], "must be a file name ending in .csv"),
    (["compare", PAPER, "-o", "{tmp}/cmp.csv", "--no-v3"], "looks like a file name"),
    (["demo", PAPER, "-o", "{tmp}/a_file"], "is a file"),
    (["filter", PAPER, "-o", "{tmp}/x.csv"], "required: --method"),
    (["check", PAPER, "--storage", "v4"], "needs PROBLEM PROFILE"),
    (["check", PAPER, "{tmp}/a_file", "--problem", PAPER, "--storage", "v4"], "give the problem once"),
])
def test_wrong_forms_are_refused_in_one_line(tmp_path, capsys, argv, says):
    (tmp_path / "a_file").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    rc, _, err = run_cli(capsys, [a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert rc == 2 and says in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_argument_errors_keep_the_usage(capsys):
    rc, _, err = run_cli(capsys, ["filter", PAPER, "--method", "v7", "-o", "x.csv"])
    assert rc == 2 and "invalid choice" in err and "(usage: vicopt filter" in err
    assert len(err.strip().splitlines()) == 1


def test_solve_help_lists_every_solver(capsys):
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    assert "fatrop" in capsys.readouterr().out


# ------------------------------------------------------------------ what -o names, in every command
#: What -o names in each command (and each export format), written down here independently of
#: the parsers: FILE with its suffix, or DIR; check writes nothing with -o.
OUTPUT_KINDS = {"filter": ".csv", "solve": ".csv", "export csv": ".csv", "export json": ".json",
                "export ros2-bag": "DIR", "export c": "DIR", "audit": "DIR", "compare": "DIR",
                "demo": "DIR", "simulate": "DIR", "sweep": "DIR"}

#: A command line for each, with {O} the -o value (the refusals come before any input is read).
ARGV = {"filter": ["filter", PAPER, "--method", "v4", "-o", "{O}"],
        "solve": ["solve", PAPER, "--quiet", "-o", "{O}"],
        "export csv": ["export", PAPER, "{tmp}/p.csv", "--format", "csv", "-o", "{O}"],
        "export json": ["export", PAPER, "{tmp}/p.csv", "--format", "json", "-o", "{O}"],
        "export ros2-bag": ["export", PAPER, "{tmp}/p.csv", "--format", "ros2-bag", "-o", "{O}"],
        "export c": ["export", PAPER, "{tmp}/p.csv", "--format", "c", "-o", "{O}"],
        "audit": ["audit", "{tmp}/run.csv", "-o", "{O}"],
        "compare": ["compare", PAPER, "--no-v3", "-o", "{O}"],
        "demo": ["demo", PAPER, "-o", "{O}"],
        "simulate": ["simulate", str(ROOT / "problems" / "needle_short.yaml"), "-o", "{O}"],
        "sweep": ["sweep", str(ROOT / "sweeps" / "paper_beta_damping.yaml"), "-o", "{O}"]}


def _declared(p, fmt=None):
    """(kind, suffix) a sub-parser declares for -o (None when it has no -o)."""
    import argparse

    kind, suffix = p.get_default("_output_kind"), p.get_default("_output_suffix")
    ns = argparse.Namespace(format=fmt)
    kind = kind(ns) if callable(kind) else kind
    suffix = suffix(ns) if callable(suffix) else suffix
    return kind, suffix


def test_every_command_declares_what_its_output_is_and_help_states_the_rule(capsys):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    seen = {}
    for name, p in sub.choices.items():
        opts = [a for a in p._actions if "-o" in a.option_strings]
        if not opts:
            assert name not in OUTPUT_KINDS, name
            continue
        metavar = opts[0].metavar
        formats = ["csv", "json", "ros2-bag", "c"] if name == "export" else [None]
        for fmt in formats:
            key = f"{name} {fmt}" if fmt else name
            kind, suffix = _declared(p, fmt)
            seen[key] = suffix if kind == "file" else "DIR"
            assert kind in ("file", "directory"), key
            assert (kind == "file") == bool(suffix), key  # every FILE has its suffix, no DIR has one
            assert metavar == ("FILE|DIR" if name == "export" else {"file": "FILE", "directory": "DIR"}[kind]), key
    assert seen == OUTPUT_KINDS
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    rule = " ".join(__import__("vicopt.cli._vocabulary", fromlist=["x"]).OUTPUT_RULE.split())
    assert text.count(rule) == 1
    files = rule.split("a FILE where")[1].split("a DIR where")[0]
    dirs = rule.split("a DIR where")[1].split("The other kind")[0]
    for key, kind in OUTPUT_KINDS.items():  # the stated rule lists each command under its kind
        assert key.split()[0] in (files if kind != "DIR" else dirs), key
        assert kind == "DIR" or kind in files, key


def _wrong_outputs(kind):
    """-o values of the other kind, each with what the one-line refusal says."""
    if kind == "DIR":
        return [("{tmp}/a_file", "is a file"), ("{tmp}/new.csv", "looks like a file name"),
                ("{tmp}/new.json", "looks like a file name")]
    other = ".json" if kind == ".csv" else ".csv"
    return [("{tmp}", "is a directory"), ("{tmp}/sub/", "is a directory"),
            ("{tmp}/out", f"ending in {kind}"), (f"{{tmp}}/out{other}", f"ending in {kind}")]


@pytest.mark.parametrize("key, wrong, says", [(k, w, s) for k, kind in OUTPUT_KINDS.items()
                                              for w, s in _wrong_outputs(kind)])
def test_the_other_kind_of_output_is_refused_in_one_line(tmp_path, capsys, key, wrong, says):
    (tmp_path / "a_file").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    out = wrong.replace("{tmp}", str(tmp_path))
    argv = [a.replace("{O}", out).replace("{tmp}", str(tmp_path)) for a in ARGV[key]]
    rc, stdout, err = run_cli(capsys, argv)
    assert rc == 2 and stdout == "" and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"vicopt {key.split()[0]}: error: -o: ") and says in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("fmt, out", [("csv", "e.csv"), ("json", "e.JSON"), ("c", "c_files"),
                                      ("ros2-bag", "bag")])
def test_export_writes_where_its_rule_says(tmp_path, capsys, fmt, out):
    profile = tmp_path / "p.csv"
    assert run_cli(capsys, ["filter", PAPER, "--method", "v4-smooth", "-o", profile])[0] == 0
    rc, _, err = run_cli(capsys, ["export", PAPER, profile, "--format", fmt, "-o", tmp_path / out])
    assert rc == 0, err
    assert (tmp_path / out).is_dir() == (OUTPUT_KINDS[f"export {fmt}"] == "DIR")
    assert (tmp_path / out).exists()
