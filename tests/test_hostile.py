"""Hostile input and faults (issue 12): the real CLI against the promises of the README.

Every case runs ``vicopt`` and asserts: the exit status, a single stderr line without a
traceback, the inputs byte-identical afterwards, nothing left behind in the output place and
any previous output intact. Cases that need the process itself (signals, kill -9) run it as a
subprocess; the others call :func:`vicopt.cli.main` in this process (the same code path, much
faster).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Dict

import pytest

from conftest import run_cli
from vicopt.cli import main

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable

GOOD = ("name: p\nrate_hz: 100\nduration_s: 1\nbeta: 10\naxes:\n  x:\n    mass: 2\n"
        "    stiffness: [[0, 5], [0.5, 50]]\n    damping_ratio: 0.5\n")


# ---------------------------------------------------------------------- helpers
def snapshot(root: Path) -> Dict[str, str]:
    """Every entry under ``root`` (hidden ones too) -> sha256 of its bytes ("dir" for directories)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            out[os.path.relpath(os.path.join(dirpath, d), root)] = "dir"
        for f in filenames:
            p = os.path.join(dirpath, f)
            rel = os.path.relpath(p, root)
            out[rel] = ("link:" + os.readlink(p) if os.path.islink(p)
                        else hashlib.sha256(Path(p).read_bytes()).hexdigest())
    return out


def assert_one_line_error(rc, err, status=2, contains=()):
    assert rc == status, err
    assert err.count("\n") == 1 and err.endswith("\n"), repr(err)
    assert "Traceback" not in err
    for c in contains:
        assert c in err, err


@pytest.fixture
def ws(tmp_path):
    """A workspace with a problem and a profile CSV of it."""
    (tmp_path / "p.yaml").write_text(GOOD)
    assert main(["filter", str(tmp_path / "p.yaml"), "--method", "v4-smooth", "-o", str(tmp_path / "g.csv")]) == 0
    return tmp_path


# ---------------------------------------------------------------------- 1. output == input
def _link(ws: Path, target: str, how: str) -> str:
    """A name for ``target``: itself, a symbolic link to it, or a hard link of it."""
    if how == "same":
        return str(ws / target)
    alias = ws / f"alias_{how}_{target}"
    if how == "symlink":
        alias.symlink_to(ws / target)
    else:
        os.link(ws / target, alias)
    return str(alias)


#: (command line with {P} the problem, {G} the profile CSV, {X} the input named as output, the input X)
OUTPUT_IS_INPUT = {
    "filter -o P": (["filter", "{P}", "--method", "v4", "-o", "{X}"], "p.yaml"),
    "check --json G": (["check", "{P}", "{G}", "--storage", "v4", "--json", "{X}"], "g.csv"),
    "check --json P": (["check", "{P}", "{G}", "--storage", "v4", "--json", "{X}"], "p.yaml"),
    "export json -o G": (["export", "{P}", "{G}", "--format", "json", "-o", "{X}"], "g.csv"),
    "export csv -o P": (["export", "{P}", "{G}", "--format", "csv", "-o", "{X}"], "p.yaml"),
    "solve -o P": (["solve", "{P}", "--quiet", "-o", "{X}"], "p.yaml"),
    "solve --json P": (["solve", "{P}", "--quiet", "-o", "{D}/o.csv", "--json", "{X}"], "p.yaml"),
    "simulate --profile": (["simulate", "{P}", "--profile", "{X}", "-o", "{X}"], "g.csv"),
    "compare -o P": (["compare", "{X}", "-o", "{X}"], "p.yaml"),
    "demo -o P": (["demo", "{X}", "-o", "{X}"], "p.yaml"),
    "sweep -o P": (["sweep", "{X}", "-o", "{X}"], "p.yaml"),
}


@pytest.mark.parametrize("how", ["same", "symlink", "hardlink"])
@pytest.mark.parametrize("case", list(OUTPUT_IS_INPUT))
def test_output_that_is_an_input_is_refused(ws, capsys, case, how):
    argv, target = OUTPUT_IS_INPUT[case]
    x = _link(ws, target, how)
    before = snapshot(ws)
    sub = {"{P}": str(ws / "p.yaml"), "{G}": str(ws / "g.csv"), "{X}": x, "{D}": str(ws)}
    args = []
    for a in argv:
        for k, v in sub.items():
            a = a.replace(k, v)
        args.append(a)
    rc, _, err = run_cli(capsys, args)
    assert_one_line_error(rc, err, contains=("refusing to overwrite an input",) if how != "x" else ())
    assert snapshot(ws) == before


#: (command, the input's name inside the output directory)
INPUT_INSIDE_OUTDIR = {
    "demo": (["demo", "{IN}", "-o", "{D}"], "report.md"),
    "compare": (["compare", "{IN}", "-o", "{D}"], "compare.md"),
    "simulate": (["simulate", "{IN}", "-o", "{D}"], "report.json"),
    "export c": (["export", "{IN}", "{G}", "--format", "c", "-o", "{D}"], "vic_problem.h"),
    "sweep": (["sweep", "{IN}", "-o", "{D}"], "sweep.json"),
}


@pytest.mark.parametrize("case", list(INPUT_INSIDE_OUTDIR))
def test_output_directory_would_overwrite_an_input(ws, capsys, case):
    argv, name = INPUT_INSIDE_OUTDIR[case]
    d = ws / "out"
    d.mkdir()
    shutil.copy(ws / "p.yaml", d / name)
    before = snapshot(ws)
    args = [a.replace("{IN}", str(d / name)).replace("{D}", str(d)).replace("{G}", str(ws / "g.csv")) for a in argv]
    rc, _, err = run_cli(capsys, args)
    assert_one_line_error(rc, err, contains=("would overwrite the input",))
    assert snapshot(ws) == before


# ---------------------------------------------------------------------- 2. private compile cache
_TINY_C = b"int vic_probe(void) { return 42; }\n"
_PROBE = """
import sys
from vicopt.sim.compiled import cached_library
lib, path = cached_library(open(sys.argv[1], 'rb').read(), stem='probe')
print(lib.vic_probe() if lib is not None else 'none', path)
"""


def _probe(tmp_path, cache: Path, env_extra=None):
    src = tmp_path / "probe.c"
    src.write_bytes(_TINY_C)
    env = {**os.environ, "VICOPT_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT), **(env_extra or {})}
    return subprocess.run([PYTHON, "-c", _PROBE, str(src)], capture_output=True, text=True, env=env, timeout=120)


needs_cc = pytest.mark.skipif(shutil.which(os.environ.get("CC") or "gcc") is None, reason="no C compiler")


@needs_cc
def test_cache_directory_is_created_private_and_library_has_a_record(tmp_path):
    cache = tmp_path / "a" / "cache"
    r = _probe(tmp_path, cache)
    assert r.returncode == 0 and r.stdout.startswith("42 "), r.stderr
    assert (cache.stat().st_mode & 0o777) == 0o700
    names = sorted(p.name for p in cache.iterdir())
    assert len(names) == 2 and names[0].endswith(".sha256") and names[1].endswith(".so"), names
    lib = cache / names[1]
    assert (lib.stat().st_mode & 0o077) == 0
    digest, size = (cache / names[0]).read_text().split()
    assert digest == hashlib.sha256(lib.read_bytes()).hexdigest() and int(size) == lib.stat().st_size
    assert r.stderr == ""


@needs_cc
@pytest.mark.skipif(os.getuid() != 0, reason="planting another user's files needs root (chown)")
@pytest.mark.parametrize("where", ["library of another user", "directory of another user", "world-writable directory"])
def test_planted_library_is_never_run(tmp_path, where):
    """A library whose constructor writes a marker, planted where vicopt would load it: the
    marker must never appear."""
    cache = tmp_path / "cache"
    r = _probe(tmp_path, cache)  # learn the library's name
    lib = Path(r.stdout.split()[1])
    marker = tmp_path / "PWNED"
    evil = tmp_path / "evil.c"
    evil.write_text('#include <stdio.h>\n__attribute__((constructor)) static void pwn(void) '
                    f'{{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n'
                    'int vic_probe(void) { return 666; }\n')
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(lib), str(evil)], check=True)
    # a matching record, as a careful attacker would write
    (lib.with_suffix(".sha256")).write_text(f"{hashlib.sha256(lib.read_bytes()).hexdigest()} {lib.stat().st_size}\n")
    if where == "library of another user":
        os.chown(lib, 65534, 65534)
        os.chown(lib.with_suffix(".sha256"), 65534, 65534)
    elif where == "directory of another user":
        for p in (cache, lib, lib.with_suffix(".sha256")):
            os.chown(p, 65534, 65534)
    else:
        os.chmod(cache, 0o777)
    r = _probe(tmp_path, cache)
    assert not marker.exists()
    assert "666" not in r.stdout
    assert r.returncode == 0 and r.stderr.count("\n") == 1, r.stderr  # one line: rebuilt, or not used
    if where == "library of another user":
        assert r.stdout.startswith("42 ") and "rebuilt" in r.stderr
    else:
        assert r.stdout.startswith("none") and "no private compile cache" in r.stderr


@needs_cc
@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage", "no record"])
def test_corrupted_library_is_rebuilt_with_one_line(tmp_path, damage):
    cache = tmp_path / "cache"
    lib = Path(_probe(tmp_path, cache).stdout.split()[1])
    data = lib.read_bytes()
    if damage == "truncated":
        lib.write_bytes(data[: len(data) // 3])
    elif damage == "empty":
        lib.write_bytes(b"")
    elif damage == "garbage":
        lib.write_bytes(os.urandom(len(data)))
    else:
        lib.with_suffix(".sha256").unlink()
    r = _probe(tmp_path, cache)
    assert r.returncode == 0 and r.stdout.startswith("42 "), r.stderr
    assert r.stderr.count("\n") == 1 and "rebuilt" in r.stderr and "Traceback" not in r.stderr
    assert _probe(tmp_path, cache).stderr == ""  # and the next run is quiet


# ---------------------------------------------------------------------- 3. C export escaping
HOSTILE_NAMES = [
    "demo */ int injected = 1; /*",
    "#error boom",
    "x */\n#error boom\n/*",
    'quote " and \\ backslash ??/ trigraph',
    "ünï*/cødé // line comment",
    "\x00nul\x1b[31m",
]


@needs_cc
@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_hostile_problem_name_cannot_reach_the_c_code(tmp_path, name):
    from vicopt.export.ccode import CFLAGS, c_files
    from vicopt.problem import problem_from_dict
    import yaml

    data = yaml.safe_load(GOOD)
    data["name"] = name
    try:
        problem = problem_from_dict(data)
    except Exception:  # a name the problem model refuses cannot reach the exporter either
        pytest.skip("name refused by the problem model")
    out = tmp_path / "c"
    out.mkdir()
    for fname, text in c_files(problem, "v4-smooth", "ab" * 32).items():
        (out / fname).write_text(text)
    (out / "probe.c").write_text('#include <stdio.h>\n#include "vic_problem.h"\n'
                                 'int main(void) { fwrite(VIC_PROBLEM_NAME, 1, sizeof(VIC_PROBLEM_NAME) - 1, stdout);'
                                 ' return (int)vic_problem_axes[0].n_levels - 2; }\n')
    r = subprocess.run(["gcc", *CFLAGS, "-Werror", "-o", str(out / "probe"), str(out / "probe.c"),
                        str(out / "vic_filter.c"), "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    run = subprocess.run([str(out / "probe")], capture_output=True)
    assert run.returncode == 0
    assert run.stdout == name.encode("utf-8")  # the exact name survives, escaped
    (out / "inj.c").write_text('#include "vic_problem.h"\nint main(void) { return injected; }\n')
    r = subprocess.run(["gcc", *CFLAGS, "-fsyntax-only", str(out / "inj.c")], capture_output=True, text=True, cwd=out)
    assert r.returncode != 0 and "injected" in r.stderr  # nothing was defined by the name


def test_hostile_name_through_the_cli(ws, capsys):
    bad = ws / "bad.yaml"
    bad.write_text(GOOD.replace("name: p", 'name: "demo */ int injected = 1; /*"'))
    rc, _, err = run_cli(capsys, ["export", bad, ws / "g.csv", "--format", "c", "-o", ws / "c"])
    assert rc == 0, err
    header = (ws / "c" / "vic_problem.h").read_text()
    comment = header[: header.index("*/") + 2]
    assert "injected" in comment and "int injected" not in header.replace(comment, "").split("VIC_PROBLEM_NAME", 1)[0]
    assert header.count("*/") == header.count("/*")


# ---------------------------------------------------------------------- 9, 10, 12, 13, 14: bad input, one line
def _bomb(levels: int, width: int) -> str:
    """A YAML alias bomb inside ``stiffness``: ``width ** levels`` leaves from a few hundred bytes."""
    lines = ["a0: &a0 [0, 1]"]
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return ("anchors:\n" + "\n".join("  " + ln for ln in lines) + "\n" + GOOD.replace(
        "stiffness: [[0, 5], [0.5, 50]]", f"stiffness: *a{levels}"))


def _problem(**edit) -> str:
    text = GOOD
    for k, v in edit.items():
        text = text.replace(k, v)
    return text


#: name -> (files {name: text or bytes}, argv with {ws} the workspace, substring of the error line)
BAD_INPUT = {
    "problem not UTF-8": ({"b.yaml": GOOD.encode("latin-1") + b"# \xe9\n"}, ["filter", "{ws}/b.yaml"], "not UTF-8"),
    "problem UTF-16": ({"b.yaml": GOOD.encode("utf-16")}, ["filter", "{ws}/b.yaml"], "UTF-16"),
    "rate_hz 1e308": ({"b.yaml": _problem(**{"rate_hz: 100": "rate_hz: 1e308"})}, ["filter", "{ws}/b.yaml"],
                      "--max-samples"),
    "duration 1e6 at 1 kHz": ({"b.yaml": _problem(**{"rate_hz: 100": "rate_hz: 1000",
                                                      "duration_s: 1": "duration_s: 1e6"})},
                              ["filter", "{ws}/b.yaml"], "5,000,000 samples"),
    "alias bomb": ({"b.yaml": _bomb(9, 9)}, ["filter", "{ws}/b.yaml"], "VICOPT_MAX_YAML_NODES"),
    "alias bomb, long line": ({"b.yaml": _bomb(6, 30)}, ["check", "{ws}/b.yaml", "{ws}/g.csv",
                                                         "--storage", "v4"], "aliases"),
    "deep nesting": ({"b.yaml": GOOD + "x: " + "[" * 200 + "]" * 200 + "\n"}, ["filter", "{ws}/b.yaml"], "deeper"),
    "duplicate key": ({"b.yaml": GOOD + "beta: 20\n"}, ["filter", "{ws}/b.yaml"], "repeats the key 'beta'"),
    "duplicate axis": ({"b.yaml": GOOD.replace(
        "axes:\n", "axes:\n  x:\n    mass: 3\n    stiffness: [[0, 1]]\n    damping_ratio: 0.2\n")},
        ["filter", "{ws}/b.yaml"], "repeats the key 'x'"),
    "beta: true": ({"b.yaml": _problem(**{"beta: 10": "beta: true"})}, ["filter", "{ws}/b.yaml"], "beta"),
    "mass as a string": ({"b.yaml": _problem(**{"mass: 2": "mass: '2'"})}, ["filter", "{ws}/b.yaml"], "mass"),
    "two breakpoints in one sample": ({"b.yaml": _problem(**{"[0.5, 50]]": "[0.501, 50], [0.505, 9]]"})},
                                      ["filter", "{ws}/b.yaml"], "same sample"),
    "one-sample problem": ({"b.yaml": _problem(**{"duration_s: 1": "duration_s: 0.001", "[0.5, 50]]": "]"})},
                           ["filter", "{ws}/b.yaml"], "at least 3 samples"),
    "k m overflows": ({"b.yaml": _problem(**{"[0.5, 50]]": "[0.5, 1e308]]"})}, ["filter", "{ws}/b.yaml"], "too large"),
    "CSV cell 1_000": ({"c.csv": "t,k_x,d_x\n" + "".join(f"{i / 100!r},1_000,3\n" for i in range(101))},
                       ["check", "{ws}/p.yaml", "{ws}/c.csv", "--storage", "v4"], "'1_000'"),
    "CSV not UTF-8": ({"c.csv": b"t,k_x,d_x\n0,\xff,1\n"}, ["check", "{ws}/p.yaml", "{ws}/c.csv",
                                                          "--storage", "v4"], "not UTF-8"),
    "CSV UTF-16": ({"c.csv": "t,k_x,d_x\n0,1,1\n".encode("utf-16")},
                   ["check", "{ws}/p.yaml", "{ws}/c.csv", "--storage", "v4"], "not UTF-8"),
    "CSV 1e308 spike": ({"c.csv": "t,k_x,d_x\n" + "".join(f"{i / 100!r},{1e308 if i == 50 else 5},3\n"
                                                          for i in range(101))},
                        ["export", "{ws}/p.yaml", "{ws}/c.csv", "--format", "json", "-o", "{ws}/o.json"],
                        "too large"),
    "CSV longer than the grid": ({"c.csv": "t,k_x,d_x\n" + "".join(f"{i / 100!r},5,3\n" for i in range(150))},
                                 ["check", "{ws}/p.yaml", "{ws}/c.csv", "--storage", "v4"],
                                 "more than 101 samples"),
    "CSV grid error names the first row": ({"c.csv": "t,k_x,d_x\n" + "".join(
        f"{(i / 100 + (0.001 * i if i >= 10 else 0))!r},5,3\n" for i in range(101))},
        ["check", "{ws}/p.yaml", "{ws}/c.csv", "--storage", "v4"], "row 12: expected t = 0.1 on"),
    "check --alpha nan": ({}, ["check", "{ws}/p.yaml", "{ws}/g.csv", "--storage", "v2", "--alpha", "nan"],
                          "--alpha"),
    "check --alpha -1": ({}, ["check", "{ws}/p.yaml", "{ws}/g.csv", "--storage", "v2", "--alpha", "-1"],
                         "--alpha"),
    "check --rtol inf": ({}, ["check", "{ws}/p.yaml", "{ws}/g.csv", "--storage", "v4", "--rtol", "inf"],
                         "--rtol"),
    "check --rtol nan": ({}, ["check", "{ws}/p.yaml", "{ws}/g.csv", "--storage", "v4", "--rtol", "nan"],
                         "--rtol"),
    "export --start-time 1e20": ({}, ["export", "{ws}/p.yaml", "{ws}/g.csv", "--format", "ros2-bag",
                                      "-o", "{ws}/bag", "--start-time", "1e20"], "--start-time"),
    "filter -o a directory": ({}, ["filter", "{ws}/p.yaml", "--method", "v4", "-o", "{ws}"], "is a directory"),
    "filter -o below a file": ({}, ["filter", "{ws}/p.yaml", "--method", "v4", "-o", "{ws}/g.csv/x.csv"],
                               "not a directory"),
    "check --json a directory": ({}, ["check", "{ws}/p.yaml", "{ws}/g.csv", "--storage", "v4",
                                      "--json", "{ws}"], "is a directory"),
    "simulate -o a file": ({}, ["simulate", "{ws}/p.yaml", "-o", "{ws}/g.csv"], "not a directory"),
    "sweep -o a file": ({"s.yaml": "name: s\nbase: p.yaml\nmethods: [v4]\nparameters:\n  beta: [5]\n"},
                        ["sweep", "{ws}/s.yaml", "-o", "{ws}/g.csv", "--no-progress"], "not a directory"),
    "sweep --table outside OUTDIR": ({"s.yaml": "name: s\nbase: p.yaml\nmethods: [v4]\nparameters:\n  beta: [5]\n"},
                                     ["sweep", "{ws}/s.yaml", "-o", "{ws}/sw", "--table", "../evil.csv"], "--table"),
    "--max-samples below 3": ({}, ["filter", "{ws}/p.yaml", "--max-samples", "1"], "--max-samples"),
}


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_input_gives_one_line_and_exit_2(ws, capsys, case):
    files, argv, needle = BAD_INPUT[case]
    for name, text in files.items():
        (ws / name).write_bytes(text if isinstance(text, bytes) else text.encode())
    if argv[0] == "filter" and "-o" not in argv:
        argv = argv + ["--method", "v4", "-o", "{ws}/out.csv"]
    before = snapshot(ws)
    rc, _, err = run_cli(capsys, [a.replace("{ws}", str(ws)) for a in argv])
    assert_one_line_error(rc, err, contains=(needle,))
    assert len(err) < 1000  # every error line is bounded (the long alias bomb printed 322 MB)
    assert "np.float64" not in err
    assert snapshot(ws) == before  # nothing written, nothing changed


def test_alias_bomb_is_refused_fast(ws, capsys):
    import time

    (ws / "b.yaml").write_text(_bomb(9, 9))
    t0 = time.perf_counter()
    rc, _, err = run_cli(capsys, ["filter", ws / "b.yaml", "--method", "v4", "-o", ws / "o.csv"])
    assert rc == 2 and time.perf_counter() - t0 < 2.0, err


def test_exponent_numbers_and_raised_grid_limit_are_accepted(ws, capsys):
    (ws / "e.yaml").write_text(_problem(**{"rate_hz: 100": "rate_hz: 1e2", "beta: 10": "beta: 1e1"}))
    rc, _, err = run_cli(capsys, ["filter", ws / "e.yaml", "--method", "v4", "-o", ws / "e.csv"])
    assert rc == 0, err
    (ws / "l.yaml").write_text(_problem(**{"duration_s: 1": "duration_s: 60"}))  # 6,001 samples
    base = ["filter", ws / "l.yaml", "--method", "v4", "-o", ws / "l.csv", "--max-samples"]
    rc, _, err = run_cli(capsys, base + ["6000"])
    assert_one_line_error(rc, err, contains=("6,000 samples",))
    rc, _, err = run_cli(capsys, base + ["6001"])
    assert rc == 0, err
    os.environ.pop("VICOPT_MAX_SAMPLES", None)


def test_text_column_in_a_profile_csv_is_ignored(ws, capsys):
    lines = (ws / "g.csv").read_text().splitlines()
    (ws / "n.csv").write_text("\n".join([lines[0] + ",note"] + [ln + ",hello world" for ln in lines[1:]]) + "\n")
    rc, out, err = run_cli(capsys, ["check", ws / "p.yaml", ws / "n.csv", "--storage", "v4"])
    assert rc == 0, err


def test_zero_stiffness_level_is_filtered_without_a_crash(ws, capsys):
    """Defect 8: k = 0 with a damping ratio (so d = 0): V4's (29) lets d not rise from 0, so the
    smooth filter holds (0, 0); it must not crash nor leave k >= 0."""
    (ws / "z.yaml").write_text("name: z\nrate_hz: 200\nduration_s: 20\nbeta: 10\naxes:\n  x:\n    mass: 10\n"
                               "    stiffness: [[0, 0], [5, 22], [12, 2]]\n    damping_ratio: 0.1\n")
    for method in ("v4-smooth", "v4", "v2"):
        rc, _, err = run_cli(capsys, ["filter", ws / "z.yaml", "--method", method, "-o", ws / f"z_{method}.csv"])
        assert rc == 0, err
        rc, _, err = run_cli(capsys, ["check", ws / "z.yaml", ws / f"z_{method}.csv", "--storage", "v1"])
        assert rc in (0, 1) and "error" not in err, err  # a valid profile (k, d >= 0, finite)
    rc, out, err = run_cli(capsys, ["check", ws / "z.yaml", ws / "z_v4-smooth.csv", "--storage", "v4"])
    assert rc == 0, out
    rc, _, err = run_cli(capsys, ["demo", ws / "z.yaml", "-o", ws / "zd"])
    assert rc == 0, err


def test_check_json_is_strict_json(ws, capsys):
    import json

    rc, _, err = run_cli(capsys, ["check", ws / "p.yaml", ws / "g.csv", "--storage", "v4", "--json",
                                  ws / "m.json"])
    assert rc == 0, err
    json.loads((ws / "m.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))


# ---------------------------------------------------------------------- 5, 6: sweeps
SWEEP = "name: s\nbase: base.yaml\ntask: filter\nmethods: [v4, v4-smooth]\nparameters:\n  beta: [2, 5, 10]\n"


@pytest.fixture
def sweep_ws(tmp_path):
    (tmp_path / "base.yaml").write_text(GOOD)
    (tmp_path / "s.yaml").write_text(SWEEP)
    return tmp_path


def _sweep(capsys, ws, *extra):
    return run_cli(capsys, ["sweep", ws / "s.yaml", "-o", ws / "out", "--workers", "1", "--no-progress", *extra])


@pytest.mark.parametrize("damage", ["truncated", "emptied", "another case's file", "another sweep's file",
                                    "not an object", "sweep.json truncated"])
def test_damaged_sweep_files_are_redone(sweep_ws, capsys, damage):
    import json

    rc, out, err = _sweep(capsys, sweep_ws)
    assert rc == 0, err
    table = (sweep_ws / "out" / "results.csv").read_text()
    cases = sorted((sweep_ws / "out" / "cases").glob("*.json"))
    victim = cases[1]
    if damage == "truncated":
        victim.write_text(victim.read_text()[:40])
    elif damage == "emptied":
        victim.write_text("")
    elif damage == "another case's file":
        victim.write_text(cases[0].read_text())
    elif damage == "another sweep's file":
        rec = json.loads(victim.read_text())
        rec["sweep"] = "0" * 16
        victim.write_text(json.dumps(rec))
    elif damage == "not an object":
        victim.write_text("[1, 2]")
    else:
        m = sweep_ws / "out" / "sweep.json"
        m.write_text(m.read_text()[:30])
    rc, out, err = _sweep(capsys, sweep_ws)
    assert rc == 0, err
    if damage == "sweep.json truncated":
        assert "0 run now" in out and err.count("\n") == 1 and "damaged" in err
    else:
        assert "1 run now" in out and "1 invalid or failed case files redone" in out and err == ""
    assert [r.split(",")[:3] for r in (sweep_ws / "out" / "results.csv").read_text().splitlines()] == \
        [r.split(",")[:3] for r in table.splitlines()]


def test_failed_cases_exit_1_and_are_retried(sweep_ws, capsys):
    (sweep_ws / "s.yaml").write_text(SWEEP.replace("[v4, v4-smooth]", "[v4, v4-smooth, nosuch]"))
    rc, out, err = _sweep(capsys, sweep_ws)
    assert_one_line_error(rc, err, status=1, contains=("3 of 3 cases failed", "rerun"))
    rc, out, err = _sweep(capsys, sweep_ws)  # still failing: redone, still exit 1
    assert rc == 1 and "3 run now" in out


def test_sweep_identity_ignores_spelling_of_base_and_workers(sweep_ws, capsys):
    rc, _, err = _sweep(capsys, sweep_ws)
    assert rc == 0, err
    (sweep_ws / "s.yaml").write_text(SWEEP.replace("base: base.yaml", f"base: ./../{sweep_ws.name}/base.yaml")
                                     + "workers: 2\n")
    rc, out, err = _sweep(capsys, sweep_ws)
    assert rc == 0 and "0 run now, 3 reused" in out, err


def test_unreachable_scheduler_is_one_line(sweep_ws, capsys, monkeypatch):
    import distributed  # noqa: F401  (a test dependency: missing fails, not skips)
    monkeypatch.setenv("VICOPT_SCHEDULER_TIMEOUT", "1")
    before = snapshot(sweep_ws)
    rc, _, err = _sweep(capsys, sweep_ws, "--scheduler", "tcp://127.0.0.1:9")
    assert_one_line_error(rc, err, contains=("--scheduler", "cannot be reached"))
    assert snapshot(sweep_ws) == before


def _children(pid):
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                kids.append(int(d.name))
    return kids


def _all_gone(pids, timeout=10.0):
    import time

    deadline = time.time() + timeout
    while time.time() < deadline:
        alive = []
        for p in pids:
            try:
                if Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                    alive.append(p)
            except OSError:
                pass
        if not alive:
            return True
        time.sleep(0.05)
    return False


def _sweep_with_two_workers(tmp_path, n_cases: int):
    """Start a 2-worker sweep of ``n_cases`` filter cases (10 s at 1 kHz each) into tmp_path/out
    and return once two case files exist: (process, worker pids, command, environment)."""
    import time

    (tmp_path / "base.yaml").write_text(GOOD.replace("rate_hz: 100", "rate_hz: 1000").replace("duration_s: 1",
                                                                                          "duration_s: 10"))
    (tmp_path / "s.yaml").write_text(SWEEP.replace("[2, 5, 10]", str(list(range(1, n_cases + 1)))))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [PYTHON, "-m", "vicopt", "sweep", str(tmp_path / "s.yaml"), "-o", str(tmp_path / "out"), "--workers", "2",
           "--no-progress"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and len(list((tmp_path / "out" / "cases").glob("*.json"))) < 2:
        time.sleep(0.02)
    workers = _children(proc.pid)
    return proc, workers, cmd, env


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_killed_sweep_leaves_no_worker_and_resumes(tmp_path, sig):
    import signal

    proc, workers, cmd, env = _sweep_with_two_workers(tmp_path, 40)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert workers and _all_gone(workers), f"workers {workers} outlived the sweep"
    if sig != "SIGKILL":
        assert proc.returncode == 128 + getattr(signal, sig) and err.count("\n") == 1 and "Traceback" not in err, err
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "reused" in r.stdout, r.stderr
    assert not [p for p in (tmp_path / "out").rglob(".*")], "temporaries left behind"


# ---------------------------------------------------------------------- 7, 11: all or nothing, stale temporaries
BIG = GOOD.replace("rate_hz: 100", "rate_hz: 1000").replace("duration_s: 1", "duration_s: 400")


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_signal_mid_write_keeps_the_previous_output(tmp_path, sig):
    """filter writing a 400,000-sample CSV is signalled while its temporary exists: the previous
    output stays intact; SIGTERM removes the temporary at once, after SIGKILL the next run into
    the same directory removes it."""
    import signal
    import time

    (tmp_path / "big.yaml").write_text(BIG)
    out = tmp_path / "o.csv"
    out.write_text("previous\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([PYTHON, "-m", "vicopt", "filter", str(tmp_path / "big.yaml"), "--method", "v2", "-o",
                             str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    tmp = []
    while time.time() < deadline and proc.poll() is None:
        tmp = [p for p in tmp_path.iterdir() if p.name.startswith(".o.csv.vicopt-")]
        if tmp and tmp[0].stat().st_size > 0:
            break
        time.sleep(0.002)
    if proc.poll() is not None:
        pytest.skip("the write finished before it could be signalled")
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert out.read_text() == "previous\n"
    left = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    if sig == "SIGTERM":
        assert proc.returncode == 143 and err.count("\n") == 1 and "Traceback" not in err, err
        assert left == []
    else:
        assert left, "kill -9 cannot clean up; the next run must"
        small = tmp_path / "small.yaml"
        small.write_text(GOOD)
        r = subprocess.run([PYTHON, "-m", "vicopt", "filter", str(small), "--method", "v4", "-o",
                            str(tmp_path / "other.csv")], env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    assert out.read_text() == "previous\n"


def test_stale_temporaries_of_a_dead_process_are_removed_and_live_ones_kept(tmp_path):
    from vicopt.atomic import clean_stale

    dead = subprocess.run([PYTHON, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    (tmp_path / f".x.csv.vicopt-{pid}-0123abcd.tmp").write_text("partial")
    (tmp_path / f".bag.vicopt-{pid}-0123abcd.tmp").mkdir()
    (tmp_path / f".out.vicopt-{pid}-0123abcd.old").mkdir()  # killed between the two renames of a swap
    (tmp_path / f".out.vicopt-{pid}-0123abcd.old" / "report.json").write_text("old")
    mine = tmp_path / f".y.csv.vicopt-{os.getpid()}-0123abcd.tmp"
    mine.write_text("in progress")
    (tmp_path / ".hidden-of-the-user").write_text("keep")
    clean_stale(tmp_path, force=True)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted([".hidden-of-the-user", mine.name, "out"])
    assert (tmp_path / "out" / "report.json").read_text() == "old"  # the previous directory is back


def test_output_set_is_all_or_nothing(tmp_path, monkeypatch):
    """A rename failing in the middle of a commit puts every earlier file back (defect 11)."""
    from vicopt.atomic import OutputError, OutputSet

    for name in ("a.txt", "b.txt", "c.txt"):
        (tmp_path / name).write_text(f"old {name}")
    real = os.replace
    calls = {"n": 0}

    def flaky(src, dst):
        if str(dst).endswith("c.txt"):
            calls["n"] += 1
            if calls["n"] == 1:
                raise OSError(5, "Input/output error", str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OutputError, match="cannot be written"):
        with OutputSet() as out:
            for name in ("a.txt", "b.txt", "c.txt"):
                out.write_text(tmp_path / name, f"new {name}")
    monkeypatch.setattr(os, "replace", real)
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == {n: f"old {n}" for n in ("a.txt", "b.txt", "c.txt")}


def test_solve_with_a_directory_in_the_way_writes_nothing(ws, capsys):
    (ws / "off.json").write_text("previous report")
    (ws / "off.csv").mkdir()
    rc, _, err = run_cli(capsys, ["solve", ws / "p.yaml", "--quiet", "-o", ws / "off.csv"])
    assert_one_line_error(rc, err, contains=("is a directory",))
    assert (ws / "off.json").read_text() == "previous report"
    assert not [p for p in ws.iterdir() if p.name.startswith(".")]


# ---------------------------------------------------------------------- 12: read-only and full file systems
def _can_mount() -> bool:
    if os.getuid() != 0 or shutil.which("mount") is None:
        return False
    probe = Path(os.environ.get("TMPDIR", "/tmp")) / f"vicopt-mount-probe-{os.getpid()}"
    probe.mkdir(exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(probe)], capture_output=True)
    ok = r.returncode == 0
    if ok:
        subprocess.run(["umount", str(probe)], capture_output=True)
    probe.rmdir()
    return ok


CAN_MOUNT = _can_mount()
needs_mount = pytest.mark.skipif(not CAN_MOUNT, reason="mounting a tmpfs needs root and CAP_SYS_ADMIN (not available)")


@pytest.fixture
def mounts():
    done = []

    def mount(path: Path, options: str):
        path.mkdir(parents=True, exist_ok=True)
        subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], check=True)
        done.append(path)
        return path

    yield mount
    for path in reversed(done):
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


WRITERS = {
    "filter": lambda ws, o: ["filter", ws / "p.yaml", "--method", "v4", "-o", o / "o.csv"],
    "check --json": lambda ws, o: ["check", ws / "p.yaml", ws / "g.csv", "--storage", "v4", "--json",
                                   o / "m.json"],
    "solve": lambda ws, o: ["solve", ws / "p.yaml", "--quiet", "-o", o / "off.csv"],
    "demo": lambda ws, o: ["demo", ws / "p.yaml", "-o", o / "d"],
    "export json": lambda ws, o: ["export", ws / "p.yaml", ws / "g.csv", "--format", "json", "-o",
                                  o / "e.json"],
    "export c": lambda ws, o: ["export", ws / "p.yaml", ws / "g.csv", "--format", "c", "-o", o / "c"],
    "export ros2-bag": lambda ws, o: ["export", ws / "p.yaml", ws / "g.csv", "--format", "ros2-bag",
                                      "-o", o / "bag"],
    "sweep": lambda ws, o: ["sweep", ws / "s.yaml", "-o", o / "sw", "--no-progress", "--workers", "1"],
}


@needs_mount
@pytest.mark.parametrize("kind", ["read-only", "full"])
@pytest.mark.parametrize("cmd", list(WRITERS))
def test_unwritable_output_place_is_one_line(ws, capsys, mounts, cmd, kind):
    (ws / "s.yaml").write_text("name: s\nbase: p.yaml\nmethods: [v4]\nparameters:\n  beta: [5, 6]\n")
    place = ws / "mnt"
    if kind == "read-only":
        mounts(place, "ro,size=1m")
    else:
        mounts(place, "size=64k,nr_inodes=64")
        fd = os.open(place / "filler", os.O_WRONLY | os.O_CREAT)  # filled to the last block
        try:
            while os.write(fd, b"\0" * 4096) > 0:
                pass
        except OSError:
            pass
        os.close(fd)
    before = snapshot(ws)
    rc, _, err = run_cli(capsys, WRITERS[cmd](ws, place))
    assert_one_line_error(rc, err)
    assert ("Read-only" in err) if kind == "read-only" else ("no space left" in err or "disk is full" in err), err
    after = snapshot(ws)
    if cmd == "sweep" and kind == "full":  # a sweep's resumable state (its manifest) may stay, no temporary
        after = {k: v for k, v in after.items() if not k.startswith("mnt/sw")}
        assert not [p for p in (place / "sw").rglob(".*")] if (place / "sw").exists() else True
    assert after == before, set(after) ^ set(before)


@needs_mount
def test_simulate_into_a_writable_outdir_under_a_read_only_parent(ws, mounts):
    parent = ws / "ro"
    mounts(parent, "size=1m")
    (parent / "out").mkdir()
    subprocess.run(["mount", "-o", "remount,ro", str(parent)], check=True)
    mounts(parent / "out", "size=8m")
    from vicopt.atomic import OutputSet

    # the command's staging stays inside OUTDIR (the scratch directory of its plots too)
    with OutputSet() as out:
        scratch = out.scratch(parent / "out" / "plots")
        (scratch / "x.png").write_bytes(b"png")
        out.write_text(parent / "out" / "report.json", "{}")
    assert sorted(p.name for p in (parent / "out").iterdir()) == ["report.json"]


# ---------------------------------------------------------------------- 4: corrupted cache, through simulate
SIM = ("name: c\nrate_hz: 500\nduration_s: 0.2\nbeta: 10\naxes:\n"
       "  x: {mass: 5, stiffness: [[0, 1000]], damping_ratio: 1.0}\n"
       "  y: {mass: 5, stiffness: [[0, 1000]], damping_ratio: 1.0}\n"
       "  z: {mass: 5, stiffness: [[0, 1000], [0.1, 500]], damping_ratio: 1.0}\nrobot: {payload_kg: 0.2}\n")


def _simulate(tmp_path, cache, out, extra_env=None):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "VICOPT_CACHE_DIR": str(cache), **(extra_env or {})}
    return subprocess.run([PYTHON, "-m", "vicopt", "simulate", str(tmp_path / "sim.yaml"), "--method", "raw", "-o",
                           str(out)], env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture
def warm_cache(tmp_path):
    """A private cache holding the compiled step: copied from the user's cache when it has a
    verified one, else built by a first run."""
    (tmp_path / "sim.yaml").write_text(SIM)
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    home = Path(os.environ.get("VICOPT_CACHE_DIR") or Path.home() / ".cache" / "vicopt")
    for rec in home.glob("vic_sim_*.sha256") if home.is_dir() else []:
        lib = rec.with_suffix(".so")
        if lib.exists():
            shutil.copy(lib, cache / lib.name)
            shutil.copy(rec, cache / rec.name)
    r = _simulate(tmp_path, cache, tmp_path / "first")
    assert r.returncode == 0, r.stderr
    if "CasADi's evaluator" in r.stderr:
        pytest.skip("no compiled step (no C compiler)")
    return cache


@needs_cc
def test_truncated_compiled_step_is_rebuilt_by_simulate(tmp_path, warm_cache):
    libs = sorted(warm_cache.glob("vic_sim_*.so"))
    assert libs
    for lib in libs:  # the reported case: truncated to 100,000 bytes (SIGBUS before)
        with open(lib, "r+b") as f:
            f.truncate(100_000)
    r = _simulate(tmp_path, warm_cache, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("\n") == 1 and "rebuilt" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert (tmp_path / "out" / "report.json").exists()
    r = _simulate(tmp_path, warm_cache, tmp_path / "again")
    assert r.returncode == 0 and r.stderr == "", r.stderr


@needs_mount
def test_simulate_cli_into_outdir_under_read_only_parent(tmp_path, warm_cache, mounts):
    parent = tmp_path / "ro"
    mounts(parent, "size=1m")
    (parent / "out").mkdir()
    subprocess.run(["mount", "-o", "remount,ro", str(parent)], check=True)
    mounts(parent / "out", "size=8m")
    r = _simulate(tmp_path, warm_cache, parent / "out")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (parent / "out").iterdir()) == sorted(
        ["report.json", "depth.png", "force.png", "stiffness.png", "storage_balance.png"])


def test_a_worker_killed_mid_sweep_fails_its_cases_and_the_rerun_finishes(tmp_path):
    """A worker dying (SIGBUS on a corrupted library, the OOM killer) broke the pool with a
    traceback; now its cases fail, the sweep exits 1 with one line, and the rerun redoes them."""
    import signal

    proc, workers, cmd, env = _sweep_with_two_workers(tmp_path, 30)
    assert workers
    os.kill(workers[0], signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and err.count("\n") == 1 and "Traceback" not in err and "rerun" in err, err
    assert _all_gone(workers)
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "0 failed" in r.stdout, r.stderr
