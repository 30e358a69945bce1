"""One vocabulary for every command (vicopt/cli/_vocabulary.py): the problem first, --method for
what makes a profile, -o of one kind per command refused clearly when it is the other kind, and
the old spellings accepted with one deprecation note."""

from __future__ import annotations

from pathlib import Path

import pytest

from vicopt.cli import build_parser, main
from vicopt.profile_io import read_profile_csv
from vicopt.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "problems" / "paper_1d.yaml")


def _run(capsys, argv):
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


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
                assert set(a.choices) <= {"v1", "v2", "v3", "v4", "all"}, name


def test_old_spellings_work_with_one_note(tmp_path, capsys):
    new, old = tmp_path / "new.csv", tmp_path / "old.csv"
    assert _run(capsys, ["filter", PAPER, "--method", "v4", "-o", new])[0] == 0
    rc, _, err = _run(capsys, ["filter", PAPER, "--storage", "v4", "-o", old])
    assert rc == 0 and err.count("deprecated") == 1 and "--method" in err
    problem = load_problem(PAPER)
    assert read_profile_csv(new, problem).axes["x"].k.tolist() == read_profile_csv(old, problem).axes["x"].k.tolist()
    rc, out_new, _ = _run(capsys, ["check", PAPER, new, "--storage", "v2"])
    rc_old, out_old, err = _run(capsys, ["check", old, "--problem", PAPER, "--storage", "v2"])
    assert (rc, out_new) == (rc_old, out_old) and "deprecated" in err and "PROBLEM PROFILE" in err
    rc, _, err = _run(capsys, ["demo", PAPER, "--outdir", tmp_path / "demo"])
    assert rc == 0 and "--outdir is deprecated" in err and (tmp_path / "demo" / "report.md").is_file()


@pytest.mark.parametrize("argv, says", [
    (["filter", PAPER, "--method", "v4", "-o", "{tmp}"], "is a directory"),
    (["compare", PAPER, "-o", "{tmp}/cmp.csv", "--no-v3"], "looks like a file name"),
    (["demo", PAPER, "-o", "{tmp}/a_file"], "is a file"),
    (["filter", PAPER, "-o", "{tmp}/x.csv"], "required: --method"),
    (["check", PAPER, "--storage", "v4"], "needs PROBLEM PROFILE"),
    (["check", PAPER, "{tmp}/a_file", "--problem", PAPER, "--storage", "v4"], "give the problem once"),
])
def test_wrong_forms_are_refused_in_one_line(tmp_path, capsys, argv, says):
    (tmp_path / "a_file").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    rc, _, err = _run(capsys, [a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert rc == 2 and says in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_argument_errors_keep_the_usage(capsys):
    rc, _, err = _run(capsys, ["filter", PAPER, "--method", "v7", "-o", "x.csv"])
    assert rc == 2 and "invalid choice" in err and "(usage: vicopt filter" in err
    assert len(err.strip().splitlines()) == 1


def test_solve_help_lists_every_solver(capsys):
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    assert "fatrop" in capsys.readouterr().out
