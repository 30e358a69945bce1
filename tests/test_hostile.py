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
from typing import Dict, List

import pytest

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


def run_cli(capsys, argv: List[str]):
    """``vicopt ARGV`` in this process: (exit status, stdout, stderr)."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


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
    assert main(["filter", str(tmp_path / "p.yaml"), "--storage", "v4-smooth", "-o", str(tmp_path / "g.csv")]) == 0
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
    "filter -o P": (["filter", "{P}", "--storage", "v4", "-o", "{X}"], "p.yaml"),
    "check --json G": (["check", "{G}", "--problem", "{P}", "--storage", "v4", "--json", "{X}"], "g.csv"),
    "check --json P": (["check", "{G}", "--problem", "{P}", "--storage", "v4", "--json", "{X}"], "p.yaml"),
    "export json -o G": (["export", "{G}", "--problem", "{P}", "--format", "json", "-o", "{X}"], "g.csv"),
    "export csv -o P": (["export", "{G}", "--problem", "{P}", "--format", "csv", "-o", "{X}"], "p.yaml"),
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
    "export c": (["export", "{G}", "--problem", "{IN}", "--format", "c", "-o", "{D}"], "vic_problem.h"),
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
    rc, _, err = run_cli(capsys, ["export", ws / "g.csv", "--problem", bad, "--format", "c", "-o", ws / "c"])
    assert rc == 0, err
    header = (ws / "c" / "vic_problem.h").read_text()
    comment = header[: header.index("*/") + 2]
    assert "injected" in comment and "int injected" not in header.replace(comment, "").split("VIC_PROBLEM_NAME", 1)[0]
    assert header.count("*/") == header.count("/*")
