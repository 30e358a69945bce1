"""A termination signal during ``vicopt solve`` ends the run without output, even when the
solver library swallows the exception the signal handler raised.

CasADi runs Python callbacks during IPOPT and turns an exception raised there into its own
error ("KeyboardInterruptException"); the designer then carries on with the filter's profile.
The CLI records the signal besides raising, every output commit refuses once a signal is
recorded, and the exit status is 128 + signum whatever happened to the exception.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vicopt import errors
from vicopt.atomic import OutputSet, atomic_path

ROOT = Path(__file__).resolve().parents[1]

#: A problem whose design with ``--solver ipopt`` takes well over ten seconds (two 1 kHz windows
#: of several thousand samples, about 28 s), so that SIGTERM reliably arrives inside IPOPT.
SLOW = ("name: slow\nrate_hz: 1000\nduration_s: 20\nbeta: 10\naxes:\n  x:\n    mass: 10\n"
        "    stiffness: [[0, 2], [5, 22], [12, 2]]\n    damping_ratio: 0.1\n")


def _listing(d: Path):
    return sorted(os.listdir(d))


def test_commit_refused_after_a_recorded_signal(tmp_path):
    """The staging layer itself: with a signal recorded, neither an OutputSet nor a single
    atomic file is renamed into place, the previous file stays, no temporary is left."""
    (tmp_path / "a.csv").write_text("previous\n")
    errors.note_signal(signal.SIGTERM)
    try:
        with pytest.raises(errors.Terminated) as info:
            with OutputSet() as out:
                out.write_text(tmp_path / "a.csv", "new\n")
                out.write_text(tmp_path / "a.json", "{}\n")
        assert info.value.signum == signal.SIGTERM
        with pytest.raises(errors.Terminated):
            with atomic_path(tmp_path / "b.csv") as tmp:
                tmp.write_text("new\n")
    finally:
        errors.clear_signal()
    assert (tmp_path / "a.csv").read_text() == "previous\n"
    assert _listing(tmp_path) == ["a.csv"]
    errors.note_signal(signal.SIGINT)
    try:
        with pytest.raises(KeyboardInterrupt):
            with OutputSet() as out:
                out.write_text(tmp_path / "a.csv", "new\n")
    finally:
        errors.clear_signal()
    assert _listing(tmp_path) == ["a.csv"]
    with OutputSet() as out:  # no signal: the commit goes through
        out.write_text(tmp_path / "a.csv", "new\n")
    assert (tmp_path / "a.csv").read_text() == "new\n"


def _in_ipopt(pid: int) -> bool:
    try:
        return "ipopt" in Path(f"/proc/{pid}/maps").read_text().lower()
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc to see the solver start")
def test_sigterm_during_ipopt_writes_nothing(tmp_path):
    (tmp_path / "z.yaml").write_text(SLOW)
    previous = b"t,previous\n0,1\n"
    (tmp_path / "off.csv").write_bytes(previous)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "vicopt", "solve", "z.yaml", "--storage", "v4", "--solver", "ipopt", "-o", "off.csv"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not _in_ipopt(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None, "the solve ended before the signal: the test problem is no longer slow"
        assert _in_ipopt(proc.pid), "IPOPT was not loaded within 60 s"
        time.sleep(1.5)  # inside the IPOPT iterations
        assert proc.poll() is None, "the solve ended before the signal: the test problem is no longer slow"
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 128 + signal.SIGTERM, err
    last = [ln for ln in err.splitlines() if ln.startswith("vicopt ")]
    assert last == ["vicopt solve: terminated: signal SIGTERM; no partial output left"], err
    assert "Traceback" not in err
    assert (tmp_path / "off.csv").read_bytes() == previous
    assert _listing(tmp_path) == ["off.csv", "z.yaml"]  # no off.json, no temporaries


def test_sampled_nan_margin_never_passes():
    """A non-finite per-period or storage margin counts as a violation (was: 'HOLDS, worst nan')."""
    import numpy as np

    from vicopt.sampled import SampledAxis

    t = np.arange(3) * 0.01
    ok = SampledAxis("x", "v4", "f", t, np.array([0.1, 0.2, 0.3]), 1e-9, t, np.ones(3), 1e-9)
    assert ok.holds
    bad = SampledAxis("x", "v4", "f", t, np.array([0.1, np.nan, 0.3]), 1e-9, t, np.ones(3), 1e-9)
    assert not bad.holds and bad.n_violations == 1
    bad_s = SampledAxis("x", "v4", "f", t, np.ones(3), 1e-9, t, np.array([1.0, np.inf, np.nan]), 1e-9)
    assert not bad_s.holds and bad_s.n_storage_violations == 2


@pytest.mark.parametrize("solver_name", ["ipopt", "fatrop"])
def test_casadi_solver_unwinds_on_a_recorded_signal(solver_name):
    """A CasADi solver that returned after a signal (CasADi turns the handler's exception into an
    error status) raises Terminated at once, instead of letting the designer carry on with the
    next window until the output commit refuses: the CLI then exits promptly."""
    import casadi as ca

    from vicopt.designer import fatrop, ipopt
    from vicopt.designer.nlp import from_stage_functions, stage_pair

    n = 20
    z = ca.SX.sym("z", 3)
    P = ca.SX.sym("P", 2)
    stage, deriv = stage_pair(z, P, P[1] * (z[1] - P[0]) ** 2, ca.vertcat(P[1] * z[1] + (1 - P[1])))
    params = np.vstack([np.r_[0.0, np.linspace(0.1, 1.0, n), 0.0], np.r_[0.0, np.ones(n), 0.0]])
    nlp = from_stage_functions(stage, deriv, np.zeros(2), np.zeros(2), params, np.zeros(n), np.full(n, 2.0))
    solve = {"ipopt": ipopt.solve, "fatrop": fatrop.solve}[solver_name]
    assert solve(nlp, np.full(n, 0.5)).success  # no signal: an ordinary solve
    errors.note_signal(signal.SIGTERM)
    try:
        with pytest.raises(errors.Terminated) as info:
            solve(nlp, np.full(n, 0.5))
        assert info.value.signum == signal.SIGTERM
    finally:
        errors.clear_signal()
